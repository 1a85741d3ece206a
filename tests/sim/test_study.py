"""Estimator study and calibration: motions, least-squares constants, Table 1, recordings."""

import dataclasses
import math
import warnings

import numpy as np
import pytest

from ebvs_cert.events import write_evt3
from ebvs_cert.exceptions import ConfigError
from ebvs_cert.model.estimator import theoretical_alphas
from ebvs_cert.sim.dvs import DvsCamera, DvsParams
from ebvs_cert.sim.study import (
    TABLE1_TRIALS,
    Motion,
    StudyResult,
    calibrate_alphas,
    calibrate_from_recording,
    estimator_study,
    medfilt,
    paper_norm,
    random_oscillation,
    rms_norm,
    table1_grid,
    table1_study,
)

#: Relative agreement of a numerical derivative with the motion's exact velocity.
DERIVATIVE_TOL = 1e-6
#: Calibrated constants against Theorem 1's 1 / (C dt): the same order (the paper's 10-25 %).
ALPHA_RATIO_RANGE = (0.5, 2.0)
#: A recording's constants against the simulator's own calibration of the same camera.
CALIBRATION_REL = 0.1
STUDY_SECONDS = 4.0
#: Runs of the Table 1 study tests [s]: short, the statistics are what is checked.
SHORT_SECONDS = 0.4


def test_random_oscillation_speed_bound_is_exact():
    m = random_oscillation(0.45, np.random.default_rng(1))
    assert float(np.abs(m.A * m.w).sum()) == pytest.approx(0.45, rel=1e-12)
    t = np.linspace(0, 5, 20001)
    assert np.abs(m.v(t)).max() <= 0.45 + 1e-12
    env = m.envelope(5.0)
    assert env.x_min <= m.x(t).min() and env.x_max >= m.x(t).max() and env.v_max == pytest.approx(0.45)
    with pytest.raises(ConfigError, match="positive"):
        random_oscillation(0.0, np.random.default_rng(1))


def test_motion_velocity_is_the_derivative():
    m = Motion(np.array([0.1, 0.05]), np.array([4.0, 5.5]), np.array([0.3, 1.0]))
    t, h = np.linspace(0, 3, 301), 1e-6
    np.testing.assert_allclose(m.v(t), (m.x(t + h) - m.x(t - h)) / (2 * h), rtol=DERIVATIVE_TOL, atol=1e-9)
    assert np.shape(m.x(0.5)) == ()


@pytest.fixture(scope="module")
def study(paper):
    return estimator_study(paper, v_max=0.45, duration=STUDY_SECONDS)


def test_estimator_study(paper, study):
    assert study.windows == int(round(STUDY_SECONDS / paper.control.dt))
    assert study.sigma == paper.pattern_q.param_dict["sigma"] and study.k == paper.pattern_l.param_dict["k"]
    assert 0 < study.rel_e_q < 1 and 0 < study.rel_e_l < 1
    tq, tl = theoretical_alphas(paper)
    assert ALPHA_RATIO_RANGE[0] < study.alpha_q / tq < ALPHA_RATIO_RANGE[1]
    assert ALPHA_RATIO_RANGE[0] < study.alpha_l / tl < ALPHA_RATIO_RANGE[1]
    assert study.eps_q > 0 and study.eps_l > 0 and math.isfinite(study.a_max)


def test_study_is_deterministic_and_round_trips(paper, study):
    assert estimator_study(paper, v_max=0.45, duration=STUDY_SECONDS) == study  # by value, every field
    d = study.to_dict()
    assert StudyResult.from_dict(d) == study
    with pytest.raises(ConfigError, match="keys"):
        StudyResult.from_dict({**d, "extra": 1})


def test_both_norms_by_hand():
    e = np.array([1.0, -2.0, 2.0])  # ||e||_2 = 3 over N_s = 3 samples
    assert paper_norm(e) == pytest.approx(1.0, rel=1e-15)
    assert rms_norm(e) == pytest.approx(math.sqrt(3.0), rel=1e-15)
    e = np.full(400, 0.01)  # a constant error: RMS is the constant, the paper's norm 1/sqrt(N_s) of it
    assert rms_norm(e) == pytest.approx(0.01) and paper_norm(e) == pytest.approx(0.01 / 20)


def test_study_reports_both_norms(paper, study):
    """The paper's (1/N_s)||e||_2 is the RMS over sqrt(N_s); both from the same residuals."""
    assert study.motion == "protocol" and study.windows == int(round(STUDY_SECONDS / paper.control.dt))
    for m in ("e_q", "e_l"):
        assert getattr(study, f"{m}_paper") == pytest.approx(getattr(study, m) / math.sqrt(study.windows), rel=1e-12)
    osc = estimator_study(paper, v_max=0.45, duration=1.0, motion="oscillation")
    assert osc.motion == "oscillation" and osc.e_q != estimator_study(paper, v_max=0.45, duration=1.0).e_q


def test_table1_study_seeds_and_repeats(paper):
    trials = [TABLE1_TRIALS[0], TABLE1_TRIALS[1]]
    rows = table1_study(paper, duration=SHORT_SECONDS, seeds=[3, 4], repeats=2, trials=trials)
    assert [r.trial for r in rows] == [1, 2] and [(r.v_max, r.a_max) for r in rows] == [(0.45, 2.0), (0.65, 3.0)]
    for r in rows:
        assert len(r.runs) == 4
        assert [(x.seed, x.camera_seed) for x in r.runs] == [(0, 3), (0, 4), (1, 3), (1, 4)]
        st = r.stats("e_l")
        vals = r.values("e_l")
        assert st["n"] == 4 and st["mean"] == pytest.approx(vals.mean()) and st["std"] == pytest.approx(vals.std(ddof=1))
        assert st["std"] > 0 and st["min"] < st["max"]
        d = r.to_dict()
        assert d["stats"]["e_q_paper"]["n"] == 4 and len(d["runs"]) == 4
    # one camera seed, one repetition: no spread, and the run is estimator_study's
    one = table1_study(paper, duration=SHORT_SECONDS, seeds=1, trials=trials[:1])[0]
    assert one.stats("e_q")["std"] == 0.0
    assert one.runs[0] == estimator_study(paper, 0.45, 330.0, 1.299e-3, SHORT_SECONDS, a_max=2.0, seed=0,
                                          camera_seed=0)
    with pytest.raises(ConfigError, match="at least one"):
        table1_study(paper, duration=SHORT_SECONDS, seeds=[], trials=trials)


def test_table1_grid_order(paper):
    rows = table1_grid(paper, duration=0.2)
    assert [(r.v_max, r.sigma, r.k) for r in rows[:3]] == [(0.45, 330.0, 1.299e-3), (0.45, 330.0, 2.205e-3),
                                                          (0.45, 430.0, 1.299e-3)]
    assert {r.a_max for r in rows[:4]} == {2.0} and {r.a_max for r in rows[4:]} == {3.0}
    # the paper's trial order: v_max fastest, then k, then sigma
    assert [t[:3] for t in TABLE1_TRIALS[:3]] == [(0.45, 2.0, 330.0), (0.65, 3.0, 330.0), (0.45, 2.0, 330.0)]
    assert TABLE1_TRIALS[2][3] == 2.205e-3 and TABLE1_TRIALS[4][2] == 430.0


def test_study_pattern_parameters(paper):
    r = estimator_study(paper, v_max=0.45, sigma=430.0, k=1.299e-3, duration=1.0)
    assert (r.sigma, r.k) == (430.0, 1.299e-3)


def test_calibrate_from_recording_library(paper, tmp_path):
    """The library call behind ``ebvs-cert calibrate``: a recording with ground truth."""
    rng = np.random.default_rng(5)
    motion = random_oscillation(0.6, rng)
    cam = DvsCamera(paper, DvsParams(seed=5))
    cam.start(float(motion.x(0.0)))
    dt = paper.control.dt
    for k in range(int(8.0 / dt)):
        ts = k * dt + np.linspace(0, dt, 21)
        cam.advance(ts, motion.x(ts))
    write_evt3(tmp_path / "cal.raw", cam.events())
    tt = np.arange(0, 8.0, 1e-3)
    aq, al, info = calibrate_from_recording(paper, tmp_path / "cal.raw", tt * 1e6, motion.x(tt))
    ref_q, ref_l = calibrate_alphas(paper, DvsParams(seed=5))
    assert aq == pytest.approx(ref_q, rel=CALIBRATION_REL) and al == pytest.approx(ref_l, rel=CALIBRATION_REL)
    assert info["windows"] > 1000 and info["e_q"] > 0 and info["e_l"] > 0
    with pytest.raises(ConfigError, match="increase"):
        calibrate_from_recording(paper, tmp_path / "cal.raw", tt[::-1] * 1e6, motion.x(tt))
    with pytest.raises(ConfigError, match="fewer than 10"):
        calibrate_from_recording(paper, tmp_path / "cal.raw", tt[:20] * 1e6, motion.x(tt[:20]))


@pytest.mark.parametrize("size", [1, 3, 5, 7, 9])
def test_medfilt_is_scipys(size):
    """Our running median gives exactly scipy.signal.medfilt's output (zero padding at the ends)."""
    import scipy.signal

    rng = np.random.default_rng(size)
    signals = [rng.normal(size=200), rng.integers(-5, 6, 57).astype(float), np.arange(4.0), np.array([2.5]),
               np.repeat(rng.normal(size=9), 3), -np.abs(rng.normal(size=31))]
    for x in signals:
        with warnings.catch_warnings():  # scipy warns when the window is longer than the signal
            warnings.simplefilter("ignore")
            expected = scipy.signal.medfilt(x, size)
        got = medfilt(x, size)
        assert got.dtype == expected.dtype and got.shape == expected.shape
        np.testing.assert_array_equal(got, expected)
    with pytest.raises(ConfigError, match="odd"):
        medfilt(signals[0], 4)
    with pytest.raises(ConfigError, match="1-D"):
        medfilt(np.zeros((3, 3)), size)


def test_calibration_cached_and_not(paper):
    """Calibrations are kept per process; an unhashable setup is calibrated directly, to the same values."""
    fields = {f.name: getattr(paper, f.name) for f in dataclasses.fields(paper)}
    unhashable = type("UnhashableSetup", (type(paper),), {"__hash__": None})(**fields)
    with pytest.raises(TypeError):
        hash(unhashable)
    cached = calibrate_alphas(paper, duration=1.0)
    assert calibrate_alphas(unhashable, duration=1.0) == cached == calibrate_alphas(paper, duration=1.0)
    assert calibrate_alphas(paper, duration=1.0, seed=7) != cached
