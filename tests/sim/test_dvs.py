"""DVS model: exact count identity of the ideal camera, Theorem 1 against simulated events."""

import numba
import numpy as np
import pytest

from ebvs_cert.events import EVENT_DTYPE
from ebvs_cert.model.estimator import estimator_bounds, estimator_function, ideal_net_count
from ebvs_cert.setup import Camera, Kernel, Pattern
from ebvs_cert.sim.dvs import DvsParams, KernelSensor
from ebvs_cert.sim.study import random_oscillation

CAM = Camera()
KER = Kernel(nu=40, nv=40, offset_v=-150)
PATTERNS = {"quadratic": Pattern("-u**2/(2*sigma**2)", {"sigma": 330.0}),
            "linear": Pattern("k*u", {"k": 2.205e-3})}
DT = 0.005


def run(pattern, params, duration=4.0, seed=0, substeps=10):
    rng = np.random.default_rng(seed)
    motion = random_oscillation(0.6, rng)
    sensor = KernelSensor(pattern, KER, CAM, params, np.random.default_rng(seed))
    sensor.start(float(motion.x(0.0)))
    n = int(duration / DT)
    N, dr = np.empty(n), np.empty(n)
    r_prev = np.zeros(KER.nu * KER.nv)
    for k in range(n):
        ts = k * DT + np.linspace(0, DT, substeps + 1)
        N[k] = sensor.advance(ts, motion.x(ts))
        if params.mismatch == 0 and params.leak_rate == 0:
            r = sensor.residual()
            dr[k] = (r - r_prev).sum()
            r_prev = r
    t0 = np.arange(n) * DT
    return motion, sensor, N, dr, t0


@pytest.mark.parametrize("name", list(PATTERNS))
def test_ideal_camera_count_identity(name):
    """With no mismatch, refractory or noise: N_sim = N_ideal - sum(delta residual) / C exactly."""
    pat = PATTERNS[name]
    motion, sensor, N, dr, t0 = run(pat, DvsParams.ideal())
    N_ideal = ideal_net_count(pat, KER, CAM, motion.x(t0), motion.x(t0 + DT))
    np.testing.assert_allclose(N, N_ideal - dr / CAM.C, atol=1e-6)
    assert np.abs(N).sum() > 1000


@pytest.mark.parametrize("name", list(PATTERNS))
def test_simulated_counts_within_theorem1_plus_quantisation(name, record_property):
    pat = PATTERNS[name]
    motion, sensor, N, dr, t0 = run(pat, DvsParams.ideal())
    env = motion.envelope(4.0)
    b = estimator_bounds(pat, KER, CAM, env, DT)
    M = estimator_function(pat, KER, CAM)(motion.x(t0), motion.v(t0)) * DT
    dev = np.abs(N - M)
    # Theorem 1 covers the ideal (continuous) count; the integer events add |sum delta r| / C
    assert np.all(dev <= b.bound(DT) + np.abs(dr) / CAM.C + 1e-6)
    record_property("rms_deviation_over_rms_signal", float(np.sqrt(np.mean(dev**2)) / np.sqrt(np.mean(M**2))))


@pytest.mark.parametrize("name", list(PATTERNS))
def test_deviation_with_noise_and_mismatch_reported(name, record_property):
    pat = PATTERNS[name]
    motion, sensor, N, dr, t0 = run(pat, DvsParams(seed=3))
    M = estimator_function(pat, KER, CAM)(motion.x(t0), motion.v(t0)) * DT
    rel = float(np.sqrt(np.mean((N - M) ** 2)) / np.sqrt(np.mean(M**2)))
    record_property("rms_deviation_over_rms_signal", rel)
    print(f"{name}: rms(N - M dt) / rms(M dt) = {rel:.3f} with mismatch 15 %, refractory, noise")
    assert 0 < rel < 1.0
    corr = np.corrcoef(N, M)[0, 1]
    assert corr > 0.8


def test_events_interpolated_sorted_and_refractory():
    params = DvsParams(mismatch=0.15, refractory=5e-4, shot_rate=0.0, leak_rate=0.0, seed=1)
    motion, sensor, N, dr, t0 = run(PATTERNS["quadratic"], params, duration=2.0, substeps=2)
    ev = sensor.events()
    assert len(ev) > 1000
    assert np.all(np.diff(ev["t"]) >= 0)
    on_grid = np.isin(ev["t"], np.round(np.arange(0, 2.0 + 1e-9, DT / 2) * 1e6).astype(np.int64))
    assert on_grid.mean() < 0.2  # times are interpolated, not rounded to the step
    key = ev["y"].astype(np.int64) * 2048 + ev["x"]
    order = np.lexsort((ev["t"], key))
    same = key[order][1:] == key[order][:-1]
    gaps = np.diff(ev["t"][order])[same]
    assert gaps.min() >= 500 - 1  # refractory 0.5 ms, timestamps in whole us
    assert set(np.unique(ev["p"])) <= {-1, 1}


def test_shot_noise_rate():
    params = DvsParams(mismatch=0, refractory=0, shot_rate=50.0, leak_rate=0.0, seed=2)
    sensor = KernelSensor(PATTERNS["linear"], KER, CAM, params, np.random.default_rng(2))
    sensor.start(0.0)
    ts = np.linspace(0, 1.0, 11)
    sensor.advance(ts, np.zeros_like(ts))  # no motion: only noise
    n = len(sensor.events())
    expected = 50.0 * KER.nu * KER.nv
    assert abs(n - expected) < 5 * np.sqrt(expected)


def test_monitor_quantisation_changes_counts():
    q = DvsParams(mismatch=0, refractory=0, shot_rate=0, leak_rate=0, quantize_8bit=True, gamma=2.2)
    _, _, Nq, _, _ = run(PATTERNS["quadratic"], q)
    _, _, Ni, _, _ = run(PATTERNS["quadratic"], DvsParams.ideal())
    assert not np.array_equal(Nq, Ni)
    assert np.corrcoef(Nq, Ni)[0, 1] > 0.9


@numba.njit
def _reference_window(L, times, col_of_pixel, ref, c_on, c_off, t_last, refr, leak, ev_t, ev_pix, ev_p):
    """The unscreened rule: every pixel through every sub-interval (the simulator's first kernel)."""
    n_ev = 0
    net = 0
    for k in range(times.shape[0] - 1):
        t0, t1 = times[k], times[k + 1]
        span = t1 - t0
        for p in range(ref.shape[0]):
            c = col_of_pixel[p]
            l0, l1 = L[k, c], L[k + 1, c]
            dl = l1 - l0
            ref[p] -= leak * span
            while True:
                if l1 - ref[p] >= c_on[p]:
                    level, pol = ref[p] + c_on[p], 1
                elif ref[p] - l1 >= c_off[p]:
                    level, pol = ref[p] - c_off[p], -1
                else:
                    break
                tc = min(max(t0 + (level - l0) / dl * span, t0), t1) if dl != 0.0 else t0
                te = max(tc, t_last[p] + refr)
                if te > t1:
                    break
                ref[p] = level
                t_last[p] = te
                net += pol
                ev_t[n_ev], ev_pix[n_ev], ev_p[n_ev] = te, p, pol
                n_ev += 1
    return n_ev, net


def _reference_events(sensor, times, L, buf):
    """One window by the reference rule on ``sensor``'s state: events as the sensor stores them."""
    n, net = _reference_window(L, times, sensor.col_of_pixel, sensor.ref, sensor.c_on, sensor.c_off, sensor.t_last,
                               sensor.params.refractory, sensor.leak, *buf)
    ev = np.empty(n, EVENT_DTYPE)
    ev["t"] = np.round(buf[0][:n] * 1e6).astype(np.int64)
    ev["x"] = sensor.x0 + buf[1][:n] % KER.nu
    ev["y"] = sensor.y0 + buf[1][:n] // KER.nu
    ev["p"] = buf[2][:n]
    return ev[np.argsort(ev["t"], kind="stable")], net


@pytest.mark.parametrize("name", list(PATTERNS))
@pytest.mark.parametrize("params", [DvsParams(shot_rate=0.0, seed=4),
                                    DvsParams(shot_rate=0.0, leak_rate=3.0, refractory=2e-3, seed=5),
                                    DvsParams(shot_rate=0.0, quantize_8bit=True, gamma=2.2, seed=6)],
                         ids=["defaults", "strong-leak", "monitor"])
def test_screened_kernel_is_bit_identical_to_every_pixel_every_step(name, params):
    """Mismatch, leak and refractory on: the same events (t, x, y, p, in order), counts and pixel state."""
    motion = random_oscillation(0.6, np.random.default_rng(7))
    fast = KernelSensor(PATTERNS[name], KER, CAM, params, np.random.default_rng(1))
    slow = KernelSensor(PATTERNS[name], KER, CAM, params, np.random.default_rng(1))
    for s in (fast, slow):
        s.start(float(motion.x(0.0)))
    buf = (np.empty(1 << 16), np.empty(1 << 16, np.int64), np.empty(1 << 16, np.int8))
    n_events = 0
    for k in range(int(3.0 / DT)):
        ts = k * DT + np.linspace(0, DT, 21)
        xs = motion.x(ts)
        ev_ref, net_ref = _reference_events(slow, ts, slow.log_intensity(xs), buf)
        assert fast.advance(ts, xs) == net_ref
        ev = fast.pop_events()
        assert all(np.array_equal(ev[f], ev_ref[f]) for f in "txyp"), f"window {k}"
        n_events += len(ev)
    np.testing.assert_array_equal(fast.ref, slow.ref)
    np.testing.assert_array_equal(fast.t_last, slow.t_last)
    assert n_events > 20_000


def test_unscreened_windows_match_too():
    """Repeated and backward sample times (a rising reference) take the unscreened path: same rule."""
    params = DvsParams(shot_rate=0.0, seed=2)
    fast = KernelSensor(PATTERNS["linear"], KER, CAM, params, np.random.default_rng(3))
    slow = KernelSensor(PATTERNS["linear"], KER, CAM, params, np.random.default_rng(3))
    for s in (fast, slow):
        s.start(0.0)
    buf = (np.empty(1 << 16), np.empty(1 << 16, np.int64), np.empty(1 << 16, np.int8))
    for ts, xs in ((np.array([0.0, 0.001, 0.001, 0.002]), np.array([0.0, 0.01, 0.012, 0.02])),
                   (np.array([0.002, 0.003, 0.0025, 0.004]), np.array([0.02, 0.03, 0.025, 0.01]))):
        ev_ref, net_ref = _reference_events(slow, ts, slow.log_intensity(xs), buf)
        assert fast.advance(ts, xs) == net_ref
        ev = fast.pop_events()
        assert len(ev_ref) > 0 and all(np.array_equal(ev[f], ev_ref[f]) for f in "txyp")
    np.testing.assert_array_equal(fast.ref, slow.ref)


def test_shot_noise_stream_is_one_process():
    """The noise does not depend on how the run is cut into windows nor on storing events."""
    params = DvsParams(mismatch=0, refractory=0, shot_rate=5.0, leak_rate=0.0, seed=8)

    def run(window, store):
        sensor = KernelSensor(PATTERNS["linear"], KER, CAM, params, np.random.default_rng(8), store_events=store)
        sensor.start(0.0)  # no motion: only noise
        nets = [sensor.advance(np.array([t, t + window]), np.zeros(2)) for t in np.arange(0, 2.0, window)]
        return sensor, np.array(nets)

    a, net_a = run(0.005, True)
    b, net_b = run(0.02, True)
    c, net_c = run(0.005, False)
    ea, eb = a.events(), b.events()
    assert len(ea) == a.total_events > 5_000
    assert all(np.array_equal(ea[f], eb[f]) for f in "txyp")
    np.testing.assert_array_equal(net_a, net_c)
    assert c.total_events == a.total_events and net_a.sum() == int(ea["p"].sum())
    assert net_b.sum() == net_a.sum() and net_a.reshape(-1, 4).sum(1).tolist() == net_b.tolist()
    assert set(np.unique(ea["p"])) == {-1, 1}
    ev_in_window = np.histogram(ea["t"], bins=np.arange(0, 2.0 + 1e-9, 0.005) * 1e6)[0]
    assert ev_in_window.var() == pytest.approx(ev_in_window.mean(), rel=0.25)  # Poisson counts
