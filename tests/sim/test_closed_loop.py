"""Closed loop: events in the loop settle on the orbit; ideal mode against the Floquet rate."""

import dataclasses
import math

import numpy as np
import pytest

from ebvs_cert.certify.ltv import PeriodicSystem, floquet
from ebvs_cert.codegen import load
from ebvs_cert.exceptions import ConfigError, SimulationError
from ebvs_cert.sim.closed_loop import MIN_WINDOWS, SimConfig, orbit_metrics, rk4_window, simulate
from ebvs_cert.sim.dvs import DvsCamera

AMPLITUDE_TOL = 0.10   # issue acceptance: within 10 % of a
PERIOD_TOL = 0.02      # within 2 % of 1.5 s
REPLAY_SECONDS = 2.0   # length of the runs compared by value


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
                "final_state", "setup_seconds"):
        assert key in d
    # the start-up (camera, kernels) is timed apart from the windows, and both are positive
    assert d["setup_seconds"] > 0 and d["wall_seconds"] > 0


def test_kernels_loaded_before_the_clock_leave_the_run_unchanged(paper):
    """The throwaway camera that loads the kernels has its own generator: a camera of the same
    seed, driven alone along the run's own commands, gives the run's events bit for bit."""
    cfg = SimConfig(duration=0.5, store_events=True)
    r = simulate(paper, cfg)
    dt, pl, nsub = paper.control.dt, paper.plant, cfg.substeps
    pf = np.array([pl.p1_fwd, pl.p2_fwd, pl.p3_fwd])
    pb = np.array([pl.p1_bwd, pl.p2_bwd, pl.p3_bwd])
    bt, bx, bv = np.empty(nsub + 1), np.empty(nsub + 1), np.empty(nsub + 1)
    cam = DvsCamera(paper, cfg.dvs, store_events=True)
    x, v = r.x[0], r.v[0]
    cam.start(x)
    for k, u in enumerate(r.u):
        x, v = rk4_window(x, v, float(u), k * dt, dt, nsub, pf, pb, pl.beta, bt, bx, bv)
        cam.advance(bt, bx)
    assert np.array_equal(cam.events(), r.events)


def test_paper_switch_on_v_hat_loses_amplitude_and_centre(paper):
    """The paper's switch on sign(v_hat): after each reversal a pixel needs 2C of contrast
    before it fires again, v_hat stays near 0 and the friction constant p3 (+1.35 / -1.51) is
    blended away, so the loop drives less (amplitude about 8-12 % short) and its centre
    wanders. Characterised here, not claimed to match the paper."""
    m = simulate(with_switch(paper, "v_hat"), SimConfig(duration=20.0)).metrics
    assert 0.80 * paper.orbit.a < m["amplitude"] < 0.95 * paper.orbit.a
    assert abs(m["period"] - paper.orbit.period) <= PERIOD_TOL * paper.orbit.period
    assert m["orbit_error_rms"] > 0.01


def test_orbit_metrics_separates_centre_from_amplitude(paper):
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
    (p1 switching with the sign of v*); the paper's forward-p1 linearisation gives a little more.
    With exact feedback and the law switched on v_hat = v, the law's p2, p3 switch with the
    plant's and cancel them: only p1's switch is left."""
    paper = with_switch(paper, "v_hat")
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


@pytest.mark.parametrize("duration", [0.001, 0.004])
def test_too_short_a_run_is_refused(paper, duration):
    """Fewer than two windows: one line saying the minimum, not a numpy traceback."""
    with pytest.raises(SimulationError, match=r"at least 2 windows \(duration >= 0.01 s\)"):
        simulate(paper, SimConfig(duration=duration))
    with pytest.raises(SimulationError, match="orbit_metrics"):
        simulate(paper, SimConfig(duration=duration, ideal=True))


def test_shortest_run_accepted(paper):
    r = simulate(paper, SimConfig(duration=MIN_WINDOWS * paper.control.dt, ideal=True))
    assert len(r.t) == MIN_WINDOWS and r.to_dict()["windows"] == MIN_WINDOWS


def test_orbit_metrics_needs_two_samples():
    with pytest.raises(SimulationError, match="at least 2 samples"):
        orbit_metrics(np.zeros(1), np.zeros(1), np.zeros(1), 0.15, 4.0)


@pytest.fixture(scope="module")
def short_run(paper):
    return simulate(paper, SimConfig(duration=REPLAY_SECONDS))


def test_same_inputs_same_run_by_value(paper, short_run):
    """A run is a function of its setup and config: a second one is identical, value by value."""
    again = simulate(paper, SimConfig(duration=REPLAY_SECONDS))
    for name in ("t", "x", "v", "u", "xv_hat", "v_hat", "counts", "target"):
        np.testing.assert_array_equal(getattr(again, name), getattr(short_run, name), err_msg=name)
    assert again.events_total == short_run.events_total and again.alphas == short_run.alphas


def test_commands_from_counts_by_value(paper, short_run):
    """Each window's estimates are alpha times the median of the previous windows' counts, and
    its command the generated law on them, exactly (a gain or offset error shows here)."""
    r, m = short_run, paper.control.median  # the median length is the setup's
    aq, al = r.alphas
    law = load(paper)
    xv = [0.0] + [aq * float(np.median(r.counts[max(0, k - m):k, 0])) for k in range(1, len(r.t))]
    vh = [0.0] + [al * float(np.median(r.counts[max(0, k - m):k, 1])) for k in range(1, len(r.t))]
    np.testing.assert_array_equal(r.xv_hat, xv)
    np.testing.assert_array_equal(r.v_hat, vh)
    u_max = paper.control.u_max
    u = [float(law(t, a, b)) for t, a, b in zip(r.t, r.xv_hat, r.v_hat)]
    if u_max is not None:
        u = [min(max(x, -u_max), u_max) for x in u]
    np.testing.assert_array_equal(r.u, u)


def test_result_to_dict(short_run):
    d = short_run.to_dict()
    assert d["windows"] == len(short_run.t) and d["alpha_q"] == short_run.alphas[0]
    assert d["final_state"] == {"t": float(short_run.t[-1]), "x": float(short_run.x[-1]),
                                "v": float(short_run.v[-1])}
    np.testing.assert_equal({k: d[k] for k in short_run.metrics}, short_run.metrics)  # NaN == NaN


def test_the_law_clock_is_the_window_grid(paper):
    """The simulator asks law (8) at t_k = k dt: grid phase 0, the phase certify proves and marks."""
    seen = []
    real = load(paper)
    simulate(paper, SimConfig(duration=0.5, ideal=True), law=lambda t, a, b: seen.append(t) or real(t, a, b))
    dt = paper.control.dt
    assert seen == [k * dt for k in range(len(seen))] and len(seen) == round(0.5 / dt)
