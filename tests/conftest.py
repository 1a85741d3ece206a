import os
from pathlib import Path

# pytest-xdist runs one worker per core; a BLAS or OpenMP pool per worker on top of that
# oversubscribes the cores (OpenBLAS threads spin while they wait), which slowed
# everything else, the numba compiles most of all. One thread per worker. Set before
# numpy is imported here; the workers import it first through this file.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

# certify reads back a proof of every phase that `--phases all` stored in the user's cache: the
# suite's plain runs must not depend on what the machine ran before
os.environ["EBVS_CERT_NO_STORED_PROOFS"] = "1"

import sys  # noqa: E402

# Bytecode is cached for the suite even where PYTHONDONTWRITEBYTECODE is set (it is on this
# machine): otherwise each xdist worker re-parses and assertion-rewrites every test module
# (collection 17.4 s against 10.6 s with the cache) and every CLI subprocess and notebook
# kernel compiles the package again. Python ignores a cache it cannot write.
sys.dont_write_bytecode = False
os.environ.pop("PYTHONDONTWRITEBYTECODE", None)

import numpy as np  # noqa: E402
import pytest  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"


@pytest.fixture
def two_fresh_processes(tmp_path):
    """Run a Python snippet in two new processes, one after the other, on one new cache folder.

    Returns a function of the code giving each run's printed words: the first run fills the
    cache, the second finds it.
    """
    import subprocess

    env = {**os.environ, "EBVS_CERT_CACHE": str(tmp_path / "cache")}
    env.pop("EBVS_CERT_NO_RESULT_CACHE", None)

    def run(code: str) -> list[list[str]]:
        return [subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                               env=env).stdout.split() for _ in range(2)]

    return run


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


#: Test files that compile the event kernels (numba): run on one xdist worker (``--dist loadgroup``),
#: so that on a fresh machine the kernels are compiled once, not once per worker at the same time.
EVENT_KERNEL_TESTS = ("tests/events/", "tests/cli/test_events.py")


#: Test files whose module-scoped fixtures cost seconds (a design run, a certified region, a
#: map): each file runs on one worker, so that its fixtures are computed once, not on both.
COSTLY_FIXTURE_TESTS = (
    "tests/certify/test_iss.py", "tests/certify/test_maps.py", "tests/certify/test_roa.py",
    "tests/certify/test_robust.py", "tests/cli/test_certify.py", "tests/design/test_evaluate.py",
    "tests/design/test_patterns.py", "tests/design/test_search.py", "tests/design/test_sensitivity.py",
    "tests/test_figures.py",
)


def pytest_collection_modifyitems(config, items):
    heavy = set()
    for item in items:
        path = Path(str(item.fspath)).resolve().relative_to(ROOT).as_posix()
        if path.startswith(EVENT_KERNEL_TESTS):
            item.add_marker(pytest.mark.xdist_group("event-kernels"))
            heavy.add(item.nodeid)
        elif path in COSTLY_FIXTURE_TESTS:
            item.add_marker(pytest.mark.xdist_group(path))
            heavy.add(item.nodeid)
        if item.get_closest_marker("slow"):
            heavy.add(item.nodeid)
    # longest first (pytest-xdist hands out work in this order): the slow tests and the pinned
    # groups start at once, and the many short tests fill the gaps at the end, so that neither
    # worker waits idle while the other finishes a long unit
    items.sort(key=lambda item: item.nodeid not in heavy)
