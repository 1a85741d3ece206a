"""Open-loop motions: the paper's Table 1 protocol (phases to random targets) and the oscillation."""

import numpy as np
import pytest

from ebvs_cert.exceptions import ConfigError
from ebvs_cert.sim.dvs import DvsCamera, DvsParams
from ebvs_cert.sim.motion import (
    PROTOCOL_MIN_STROKE,
    PROTOCOL_V_MIN,
    Motion,
    PhaseMotion,
    make_motion,
    pattern_travel,
    protocol_motion,
)

#: Bound checks on a fine grid: rounding only.
BOUND_SLACK = 1e-12
#: Central differences against the exact derivative (away from the acceleration's jumps).
DERIVATIVE_TOL = 1e-5
TRAVEL = (-0.2, 0.25)
DURATION = 12.0


def _protocol(seed, v_max=0.65, a_max=3.0, travel=TRAVEL):
    return protocol_motion(v_max, a_max, np.random.default_rng(seed), DURATION, travel=travel)


@pytest.mark.parametrize(("v_max", "a_max"), [(0.45, 2.0), (0.65, 3.0), (0.3, 0.8)])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_protocol_velocity_and_acceleration_limits(v_max, a_max, seed):
    m = _protocol(seed, v_max, a_max)
    t = np.linspace(0, DURATION, 60001)
    v = m.v(t)
    assert np.abs(v).max() <= v_max + BOUND_SLACK
    assert np.abs(v).max() >= PROTOCOL_V_MIN * v_max * 0.5  # it does move at speed
    # the acceleration, from the velocity by finite differences, never exceeds a_max
    acc = np.diff(v) / np.diff(t)
    assert np.abs(acc).max() <= a_max * (1 + 1e-9)
    assert np.abs(m.a(t)).max() == a_max
    env = m.envelope(DURATION)
    x = m.x(t)
    assert env.x_min <= x.min() and env.x_max >= x.max() and env.v_max >= np.abs(v).max() - BOUND_SLACK
    assert env.v_max <= v_max and env.a_max == a_max
    assert TRAVEL[0] <= x.min() and x.max() <= TRAVEL[1]


@pytest.mark.parametrize("seed", [0, 3])
def test_protocol_phases_alternate_and_stop_at_their_targets(seed):
    m = _protocol(seed)
    d = m.direction
    assert set(np.unique(d)) == {-1.0, 1.0} and np.all(d[1:] == -d[:-1])
    np.testing.assert_array_equal(m.x0[1:], m.x1[:-1])  # each phase starts where the last stopped
    ends = m.t0 + m.phase_duration
    np.testing.assert_allclose(m.t0[1:], ends[:-1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(m.x(ends[:-1] - 1e-12), m.x1[:-1], atol=1e-9)
    np.testing.assert_allclose(m.v(m.t0), 0.0, atol=1e-12)  # rest to rest
    assert np.all(np.abs(m.x1 - m.x0) >= PROTOCOL_MIN_STROKE - 1e-15)
    assert ends[-1] >= DURATION and m.t0[-1] < DURATION
    assert m.x(ends[-1] + 5.0) == pytest.approx(m.x1[-1]) and m.v(ends[-1] + 5.0) == 0.0


def test_protocol_targets_and_peaks_are_random():
    a, b = _protocol(0), _protocol(1)
    n = min(len(a.x1), len(b.x1))
    assert not np.allclose(a.x1[:n], b.x1[:n])
    m = protocol_motion(0.65, 3.0, np.random.default_rng(4), 200.0, travel=TRAVEL)
    assert len(np.unique(np.round(m.x1, 9))) == len(m.x1)
    # commanded peaks uniform in [v_min, 1] v_max: the reached ones (long strokes) spread over it
    long = np.abs(m.x1 - m.x0) > 0.65**2 / 3.0
    peaks = m.v_peak[long] / 0.65
    assert peaks.min() >= PROTOCOL_V_MIN - 1e-12 and peaks.max() <= 1.0
    assert peaks.min() < PROTOCOL_V_MIN + 0.1 and peaks.max() > 0.9
    # forward targets fill the travel ahead of the start, backward ones behind it
    fwd = m.direction > 0
    assert m.x1[fwd].max() > TRAVEL[1] - 0.05 and m.x1[~fwd].min() < TRAVEL[0] + 0.05


def test_protocol_is_the_derivative_of_its_position():
    m = _protocol(5)
    t = np.linspace(0.01, DURATION - 0.01, 4001)
    h = 1e-6
    jumps = np.concatenate([m.t0, m.t0 + m.ramp_time, m.t0 + m.phase_duration - m.ramp_time])
    far = np.min(np.abs(t[:, None] - jumps[None, :]), axis=1) > 10 * h
    np.testing.assert_allclose(m.v(t[far]), (m.x(t[far] + h) - m.x(t[far] - h)) / (2 * h), atol=DERIVATIVE_TOL)
    np.testing.assert_allclose(m.a(t[far]), (m.v(t[far] + h) - m.v(t[far] - h)) / (2 * h), atol=DERIVATIVE_TOL)
    assert m.x(np.zeros((3, 4))).shape == (3, 4)


def test_triangular_phase_when_the_stroke_is_short():
    # 0.05 m at 3 m/s^2 reaches sqrt(0.15) = 0.387 m/s at most: below a 0.65 m/s command
    m = PhaseMotion(np.array([0.0]), np.array([0.0]), np.array([0.05]), np.array([np.sqrt(0.05 * 3.0)]), 3.0)
    T = float(m.phase_duration[0])
    assert T == pytest.approx(2 * np.sqrt(0.05 / 3.0))
    assert m.x(T) == pytest.approx(0.05) and m.v(T / 2) == pytest.approx(np.sqrt(0.15))


def test_oscillation_acceleration_is_the_derivative():
    m = Motion(np.array([0.1, 0.05]), np.array([4.0, 5.5]), np.array([0.3, 1.0]))
    t, h = np.linspace(0, 3, 301), 1e-6
    np.testing.assert_allclose(m.a(t), (m.v(t + h) - m.v(t - h)) / (2 * h), rtol=1e-6, atol=1e-7)


def test_pattern_travel_is_where_the_camera_sees_the_pattern(paper):
    lo, hi = pattern_travel(paper)
    assert lo < 0 < hi
    for x, ok in ((0.999 * hi, True), (0.999 * lo, True), (1.01 * hi, False), (1.01 * lo, False)):
        cam = DvsCamera(paper, DvsParams.ideal(), store_events=False)
        if ok:
            cam.start(x)
        else:
            with pytest.raises(ConfigError, match="outside the pattern"):
                cam.start(x)


def test_bad_protocols_and_motions(paper):
    rng = np.random.default_rng(0)
    with pytest.raises(ConfigError, match="positive"):
        protocol_motion(0.0, 2.0, rng, 1.0)
    with pytest.raises(ConfigError, match="fraction"):
        protocol_motion(0.45, 2.0, rng, 1.0, v_min=1.5)
    with pytest.raises(ConfigError, match="no room"):
        protocol_motion(0.45, 2.0, rng, 1.0, travel=(-0.04, 0.04))
    with pytest.raises(ConfigError, match="unknown motion"):
        make_motion(paper, "zigzag", 0.45, None, 1.0, 0)
    with pytest.raises(ConfigError, match="a_max"):
        make_motion(paper, "oscillation", 0.45, 2.0, 1.0, 0)
    with pytest.raises(ConfigError, match="increasing"):
        PhaseMotion(np.array([0.0, 0.0]), np.zeros(2), np.ones(2), np.ones(2), 1.0)
    m = make_motion(paper, "protocol", 0.45, None, 2.0, 0)
    assert isinstance(m, PhaseMotion) and m.a_max == pytest.approx(0.45 / 0.22)
