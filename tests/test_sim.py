"""Closed loop: events in the loop settle on the orbit; ideal mode against the Floquet rate."""

import dataclasses
import math

import numpy as np
import pytest

from ebvs_cert.certify.ltv import PeriodicSystem, floquet
from ebvs_cert.exceptions import ConfigError
from ebvs_cert.sim.closed_loop import SimConfig, simulate

AMPLITUDE_TOL = 0.10   # issue acceptance: within 10 % of a
PERIOD_TOL = 0.02      # within 2 % of 1.5 s


def with_switch(setup, switch):
    return dataclasses.replace(setup, control=dataclasses.replace(setup.control, switch=switch))


@pytest.fixture(scope="module")
def event_run(paper):
    return simulate(with_switch(paper, "reference"), SimConfig(duration=30.0))


def test_events_in_loop_settle_on_orbit(paper, event_run):
    """Law (8) switched on the orbit's velocity: amplitude, period and centre of the orbit."""
    m = event_run.metrics
    assert abs(m["amplitude"] - paper.orbit.a) <= AMPLITUDE_TOL * paper.orbit.a
    assert abs(m["amplitude"] - paper.orbit.a) <= 0.02 * paper.orbit.a  # in fact within 2 %
    assert abs(m["center"]) < 0.01 and m["orbit_error_rms"] < 0.01
    assert abs(m["period"] - paper.orbit.period) <= PERIOD_TOL * paper.orbit.period
    assert event_run.events_total > 1_000_000
    d = event_run.to_dict()
    for key in ("amplitude", "center", "period", "orbit_error_rms", "events_total", "realtime_factor",
                "final_state"):
        assert key in d


def test_paper_switch_on_v_hat_loses_amplitude_and_centre(paper):
    """The paper's switch on sign(v_hat): after each reversal a pixel needs 2C of contrast
    before it fires again, v_hat stays near 0 and the friction constant p3 (+1.35 / -1.51) is
    blended away, so the loop drives less (amplitude about 8-12 % short) and its centre
    wanders. Characterised here, not claimed to match the paper."""
    m = simulate(paper, SimConfig(duration=20.0)).metrics
    assert 0.80 * paper.orbit.a < m["amplitude"] < 0.95 * paper.orbit.a
    assert abs(m["period"] - paper.orbit.period) <= PERIOD_TOL * paper.orbit.period
    assert m["orbit_error_rms"] > 0.01


def test_orbit_metrics_separates_centre_from_amplitude(paper):
    from ebvs_cert.sim.closed_loop import orbit_metrics

    a, w = paper.orbit.a, paper.orbit.omega
    t = np.arange(0, 20, 1e-3)
    drift = 0.05 * t / 20  # a slowly moving centre
    m = orbit_metrics(t, drift + a * np.sin(w * t), a * w * np.cos(w * t), a, w)
    assert m["amplitude"] == pytest.approx(a, rel=1e-2)
    assert m["center"] == pytest.approx(np.mean(drift[t >= 10]), abs=3e-3)
    assert m["extent"] > a + 0.01  # the whole tail's half peak-to-peak includes the drift
    assert m["period"] == pytest.approx(2 * np.pi / w, rel=1e-2)


def switched_floquet_rate(setup):
    """Floquet rate of the loop's true linearisation: p1 forward where v* > 0, backward where v* < 0."""
    w, d = setup.orbit.omega, setup.delta
    T = math.pi / w

    def A(t):
        p1 = setup.plant.p1_fwd if math.cos(w * t) > 0 else setup.plant.p1_bwd
        return np.array([[0.0, 1.0], [-d * w * w * math.cos(w * t) ** 2, -p1 - d * w * math.sin(2 * w * t)]])

    return floquet(PeriodicSystem(A, T, breakpoints=[T / 2])).rate


def measured_rate(setup, dt):
    s = dataclasses.replace(setup, control=dataclasses.replace(setup.control, dt=dt))
    ra = simulate(s, SimConfig(duration=25.0, ideal=True, x0=0.002, substeps=4))
    rb = simulate(s, SimConfig(duration=25.0, ideal=True, x0=0.0, substeps=4))
    e = np.hypot(ra.x - rb.x, ra.v - rb.v)  # both converge to the sampled loop's own cycle
    per = int(round(math.pi / setup.orbit.omega / dt))
    peaks = np.array([e[i:i + per].max() for i in range(0, len(e) - per, per)])
    tp = np.arange(len(peaks)) * per * dt
    sel = (tp > 3) & (peaks > 1e-11)
    return -np.polyfit(tp[sel], np.log(peaks[sel]), 1)[0]


def test_ideal_mode_rate_matches_floquet(paper, record_property):
    """As the window shrinks, the ideal loop's rate tends to the Floquet rate of its linearisation
    (p1 switching with the sign of v*); the paper's forward-p1 linearisation gives a little more."""
    target = switched_floquet_rate(paper)
    fine = measured_rate(paper, 5e-4)
    record_property("floquet_switched", float(target))
    record_property("measured_dt_0.5ms", float(fine))
    assert fine == pytest.approx(target, rel=0.05)
    coarse = measured_rate(paper, paper.control.dt)  # sample-and-hold of 5 ms slows it down
    assert coarse < fine


def test_target_switch(paper):
    """Fig. 5B: the pattern (target) jumps by 0.17 m every 20 s; the orbit centre follows it.

    The pattern moves on the monitor, so this scenario needs a wider pattern (+-2000 px). With
    events in the loop the centre carries a bias of a few cm (sensing errors act as an
    acceleration disturbance on a loop of very low position stiffness, see the ISS radius)."""
    wide = dataclasses.replace(paper, pattern_q=dataclasses.replace(paper.pattern_q, u_range=(-2000, 2000)),
                               pattern_l=dataclasses.replace(paper.pattern_l, u_range=(-2000, 2000)))
    r = simulate(wide, SimConfig(duration=60.0, target_switch=20.0))
    centres = []
    for k in range(3):
        sel = (r.t > 20 * k + 12) & (r.t < 20 * (k + 1))
        centres.append(0.5 * (r.x[sel].max() + r.x[sel].min()))
    assert centres[0] - centres[1] > 0.08 and centres[2] - centres[1] > 0.08
    # ideal feedback: after 20 s at the sampled loop's rate (about 0.106 / s) a jump of 0.17 m
    # has shrunk to 0.17 e^{-2.1} = 0.02 m
    ideal = simulate(wide, SimConfig(duration=60.0, target_switch=20.0, ideal=True))
    for k, sign in enumerate((1, -1, 1)):
        sel = (ideal.t > 20 * k + 12) & (ideal.t < 20 * (k + 1))
        assert 0.5 * (ideal.x[sel].max() + ideal.x[sel].min()) == pytest.approx(sign * 0.085, abs=0.03)


def test_bad_sim_config():
    with pytest.raises(ConfigError, match="odd"):
        SimConfig(median=4)
    with pytest.raises(ConfigError, match="positive"):
        SimConfig(duration=0.0)


def test_leaving_the_pattern_is_reported(paper):
    with pytest.raises(ConfigError, match="outside the pattern"):
        simulate(paper, SimConfig(duration=5.0, x0=0.3))
