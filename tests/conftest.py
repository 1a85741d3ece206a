import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"


def pytest_configure(config):
    """In the controller (not in xdist workers): compile the event kernels once, in the
    background (tests/_prewarm.py), so that on a fresh machine the workers load them from
    numba's cache instead of each compiling the same kernels at once. EBVS_NO_PREWARM=1 skips it."""
    if hasattr(config, "workerinput") or os.environ.get("EBVS_NO_PREWARM"):
        return
    config._ebvs_prewarm = subprocess.Popen([sys.executable, str(ROOT / "tests" / "_prewarm.py")],
                                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def pytest_unconfigure(config):
    proc = getattr(config, "_ebvs_prewarm", None)
    if proc is not None and proc.poll() is None:
        proc.terminate()
        proc.wait(timeout=30)


@pytest.fixture(scope="session")
def paper():
    from ebvs_cert.setup import paper_setup

    return paper_setup()


def _random_trig_system(rng, n):
    """A(theta) = A0 + A1c cos theta + A1s sin theta, shifted to mix stable and unstable."""
    from ebvs_cert.certify.ltv import PeriodicSystem

    A0 = rng.normal(size=(n, n))
    A0 -= (np.max(np.linalg.eigvals(A0).real) + rng.uniform(-0.6, 0.9)) * np.eye(n)
    A1c = rng.normal(scale=rng.uniform(0.2, 1.5), size=(n, n))
    A1s = rng.normal(scale=rng.uniform(0.2, 1.5), size=(n, n))
    return PeriodicSystem.from_fourier(A0, [A1c], [A1s], period=rng.uniform(0.5, 4.0))


@pytest.fixture(scope="session")
def random_trig_system():
    return _random_trig_system


#: Length of the recorded closed-loop run [s].
RECORDING_SECONDS = 6.0


@pytest.fixture(scope="session")
def recording(paper):
    """6 s of the paper's loop with events in it, every event kept (runtime and CLI tests)."""
    from ebvs_cert.sim.closed_loop import SimConfig, simulate

    return simulate(paper, SimConfig(duration=RECORDING_SECONDS, store_events=True))
