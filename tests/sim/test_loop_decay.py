"""The loop with events in it, against the sampled model and the issue's orbit-holding target."""

import json

import numpy as np
import pytest

from ebvs_cert.certify.sampled import SampledLoop
from ebvs_cert.cli.main import main
from ebvs_cert.sim import SimConfig, simulate

#: The simulator's measured decay agrees with the sampled model's exact rate to this (issue 10: 5 %).
SIM_RTOL = 0.05
#: The default simulated loop holds its amplitude to this fraction of a, its centre to this [m].
AMPLITUDE_RTOL = 0.05
CENTRE_ATOL = 0.02
#: Periods of the fit: after the first transient, before the DVS's noise floor.
FIT = slice(3, 16)


@pytest.mark.slow
def test_events_in_the_loop_decay_at_the_sampled_rate(paper):
    """Events in the loop (DVS camera, kernel counts with calibrated constants, median, the
    generated C law) from a perturbed start: the period-to-period change decays at the sampled
    model's exact rate for the simulator's grid phase (its windows start at t = 0)."""
    orb = SampledLoop(paper).analyse(0.0)
    N = len(orb.t)
    r = simulate(paper, SimConfig(duration=36.0, x0=0.03))
    periods = len(r.t) // N
    X, V = r.x[: periods * N].reshape(periods, N), r.v[: periods * N].reshape(periods, N)
    d = np.array([np.max(np.hypot(X[i + 1] - X[i], (V[i + 1] - V[i]) / paper.orbit.omega))
                  for i in range(periods - 1)])
    t = np.arange(periods - 1) * paper.orbit.period
    measured = -np.polyfit(t[FIT], np.log(d[FIT]), 1)[0]
    assert measured == pytest.approx(orb.rate, rel=SIM_RTOL)


@pytest.mark.slow
def test_default_simulation_holds_the_orbit(paper, capsys):
    """``ebvs-cert simulate --duration 30 --json`` on the default setup (events in the loop)."""
    assert main(["simulate", "--duration", "30", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["amplitude"] == pytest.approx(paper.orbit.a, rel=AMPLITUDE_RTOL)
    assert abs(out["center"]) <= CENTRE_ATOL
