"""DVS model: exact count identity of the ideal camera, Theorem 1 against simulated events."""

import numpy as np
import pytest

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
