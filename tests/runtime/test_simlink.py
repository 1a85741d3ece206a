"""Sim-in-the-loop: the simulator as a camera process, the runtime here, over loopback UDP."""

import dataclasses

import pytest

from ebvs_cert.runtime.simlink import sim_in_the_loop

AMPLITUDE_TOL = 0.10  # of a
CENTRE_TOL = 0.02     # [m]
PERIOD_TOL = 0.02     # of the period
#: Real-time seconds of the settling run (the loop starts on the orbit; 8 periods).
SETTLE_SECONDS = 12.0


@pytest.mark.slow
def test_sim_in_the_loop_settles_on_the_orbit(paper):
    """12 s of camera process + runtime over loopback in real time (law switched on the
    reference): the orbit's amplitude within 10 % of a, its centre near 0, latency reported."""
    s = dataclasses.replace(paper, control=dataclasses.replace(paper.control, switch="reference"))
    r = sim_in_the_loop(s, duration=SETTLE_SECONDS)
    print({k: r[k] for k in ("amplitude", "center", "period", "orbit_error_rms", "latency_us_p50",
                             "latency_us_p99", "commands_received")})
    windows = SETTLE_SECONDS / paper.control.dt
    assert r["camera_error"] is None and r["commands_received"] >= 0.975 * windows
    assert abs(r["amplitude"] - paper.orbit.a) <= AMPLITUDE_TOL * paper.orbit.a
    assert abs(r["center"]) < CENTRE_TOL
    assert abs(r["period"] - paper.orbit.period) <= PERIOD_TOL * paper.orbit.period
    assert 0 < r["latency_us_p50"] <= r["latency_us_p99"]


@pytest.mark.slow
def test_sim_in_the_loop_and_cut_stream(tmp_path):
    r = sim_in_the_loop(duration=8.0, log_path=str(tmp_path / "sil.csv"), silence_after=5.0)
    # the loop ran over loopback: every window answered, then the cut stream stopped the car
    assert r["windows"] >= 990 and r["commands_received"] >= 990
    assert r["safe_stop"] and "silent" in r["reason"]
    assert r["camera_error"] is None
    print(r)
