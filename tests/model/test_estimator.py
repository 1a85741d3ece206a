"""Theorem 1: symbolic estimator against the exact ideal count (independent numeric route)."""

import numpy as np
import pytest
import sympy as sp

from ebvs_cert.exceptions import KernelError, ProfileError
from ebvs_cert.model.estimator import (
    CS,
    FX,
    NU,
    NV,
    XDOT,
    ZS,
    MotionEnvelope,
    X,
    derive_estimator,
    estimator_bounds,
    estimator_function,
    first_order_rate,
    ideal_net_count,
)
from ebvs_cert.setup import Camera, Kernel, Pattern

CAM = Camera()
KER = Kernel(nu=40, nv=40)

#: Five profiles: quadratic and linear (the paper's), cubic, sinusoidal, Gaussian-log.
PROFILES = {
    "quadratic": Pattern("-u**2/(2*sigma**2)", {"sigma": 330.0}),
    "linear": Pattern("k*u", {"k": 1.299e-3}),
    "cubic": Pattern("u**3/c**3", {"c": 700.0}),
    "sinusoidal": Pattern("A*sin(u/s)", {"A": 0.8, "s": 150.0}),
    "gaussian_log": Pattern("log(1 + 4*exp(-u**2/(2*s**2)))", {"s": 250.0}),
}
FD_RTOL = 1e-6        # finite difference N(dt)/dt against the exact first-order rate
SYMBOLIC_RTOL = 1e-9  # symbolic M against the numeric pixel sum (1-pixel kernel: same quantity)


def _trajectory(rng, n_modes=3, amp=0.15):
    A = rng.uniform(-1, 1, n_modes)
    A *= amp / np.abs(A).sum()
    w = rng.uniform(1.0, 8.0, n_modes)
    ph = rng.uniform(0, 2 * np.pi, n_modes)

    def x(t):
        return (A * np.sin(np.multiply.outer(t, w) + ph)).sum(-1)

    def v(t):
        return (A * w * np.cos(np.multiply.outer(t, w) + ph)).sum(-1)

    # rigorous bounds for v and a; position range from a dense grid plus the slope margin
    v_max = float(np.abs(A * w).sum())
    a_max = float(np.abs(A * w**2).sum())
    tg = np.linspace(0, 4, 40001)
    xs = x(tg)
    env = MotionEnvelope(xs.min() - v_max * 1e-4, xs.max() + v_max * 1e-4, v_max, a_max)
    return x, v, env


@pytest.mark.parametrize("name", list(PROFILES))
def test_symbolic_M_single_pixel_matches_finite_difference(name):
    """With a 1-pixel kernel the symbolic M is the exact first-order rate for any f."""
    pat = PROFILES[name]
    ker = Kernel(nu=1, nv=1)
    rng = np.random.default_rng(1)
    x = rng.uniform(-0.15, 0.15, 50)
    v = rng.uniform(-0.8, 0.8, 50)
    M = estimator_function(pat, ker, CAM)(x, v)
    # the symbolic derivation with the camera/kernel symbols substituted by hand
    d = derive_estimator(pat)
    expr = d.M.subs({FX: CAM.fx, ZS: CAM.Z, CS: CAM.C, NU: 1, NV: 1})
    expr = expr.subs({s: pat.param_dict[n] for n, s in pat.symbols().items()})
    M_sym = np.array([float(expr.subs({X: xi, XDOT: vi})) for xi, vi in zip(x[:5], v[:5])])
    np.testing.assert_allclose(M_sym, M[:5], rtol=SYMBOLIC_RTOL)
    # finite difference of the exact ideal count along x(t) = x + v t
    h = 1e-7
    N = ideal_net_count(pat, ker, CAM, x - v * h, x + v * h) / (2 * h)
    np.testing.assert_allclose(M, N, rtol=FD_RTOL, atol=1e-6 * np.abs(N).max())


@pytest.mark.parametrize("name", list(PROFILES))
def test_first_order_rate_is_limit_of_ideal_count(name):
    pat = PROFILES[name]
    rng = np.random.default_rng(2)
    x = rng.uniform(-0.15, 0.15, 50)
    v = rng.uniform(-0.8, 0.8, 50)
    h = 1e-7
    N = ideal_net_count(pat, KER, CAM, x - v * h, x + v * h) / (2 * h)
    R = first_order_rate(pat, KER, CAM, x, v)
    np.testing.assert_allclose(R, N, rtol=FD_RTOL, atol=1e-6 * np.abs(N).max())


@pytest.mark.parametrize("name", ["quadratic", "linear"])
def test_paper_M_exact_for_paper_profiles(name):
    """For f''' = 0 and a symmetric kernel, M equals the pixel-sum rate exactly."""
    pat = PROFILES[name]
    rng = np.random.default_rng(3)
    x, v = rng.uniform(-0.15, 0.15, 100), rng.uniform(-0.8, 0.8, 100)
    np.testing.assert_allclose(
        estimator_function(pat, KER, CAM)(x, v), first_order_rate(pat, KER, CAM, x, v), rtol=1e-10
    )


@pytest.mark.parametrize("name", list(PROFILES))
@pytest.mark.parametrize("dt", [0.002, 0.01, 0.03])
def test_theorem1_bound_random_trajectories(name, dt, record_property):
    pat = PROFILES[name]
    worst = 0.0
    for seed in range(8):
        rng = np.random.default_rng(100 + seed)
        x, v, env = _trajectory(rng)
        b = estimator_bounds(pat, KER, CAM, env, dt)
        M = estimator_function(pat, KER, CAM)
        t = np.arange(0, 4, dt / 3)
        N = ideal_net_count(pat, KER, CAM, x(t), x(t + dt))
        err = np.abs(N - M(x(t), v(t)) * dt)
        bound = b.bound(dt)
        assert np.all(err <= bound * (1 + 1e-9) + 1e-9), (name, dt, seed, err.max(), bound)
        # the paper's L_space (N_u^2/8 form) is never below the tight one
        assert b.L_space >= b.L_space_tight * (1 - 1e-12)
        worst = max(worst, err.max() / bound)
    record_property("tightness_ratio", float(worst))
    print(f"{name} dt={dt}: max |N - M dt| / bound = {worst:.3f}")
    # reasonably tight: the bound is attained within a factor 20 on these trajectories
    assert worst > 0.05


def test_asymmetric_kernel_term_is_needed():
    pat = PROFILES["quadratic"]
    ker = Kernel(nu=40, nv=40, offset_u=60.0)
    assert not ker.symmetric
    rng = np.random.default_rng(7)
    x, v, env = _trajectory(rng)
    dt = 0.01
    b = estimator_bounds(pat, ker, CAM, env, dt)
    assert "not symmetric" in b.status
    t = np.arange(0, 4, dt)
    N = ideal_net_count(pat, ker, CAM, x(t), x(t + dt))
    with_term = np.abs(N - estimator_function(pat, ker, CAM)(x(t), v(t)) * dt)
    without = np.abs(N - estimator_function(pat, ker, CAM, include_asymmetric=False)(x(t), v(t)) * dt)
    assert np.all(with_term <= b.bound(dt) * (1 + 1e-9))
    assert without.max() > b.bound(dt)


def test_weighted_kernel_changes_total_weight():
    pat = PROFILES["linear"]
    w = np.ones((4, 6))
    w[:, :3] = 2.0  # heavier left half: first moment != 0
    ker = Kernel(nu=6, nv=4, weights=tuple(map(tuple, w)))
    x, v = np.array([0.05]), np.array([0.3])
    np.testing.assert_allclose(
        estimator_function(pat, ker, CAM)(x, v), first_order_rate(pat, ker, CAM, x, v), rtol=1e-12
    )
    d = derive_estimator(pat)
    assert d.weighted_M.has(sp.Symbol("W_0", positive=True))


def test_eps_q_paper_form_and_envelope_form():
    env = MotionEnvelope.from_orbit(0.18, 2 * np.pi / 1.5)
    b = estimator_bounds(PROFILES["quadratic"], KER, CAM, env, 0.01)
    # paper: F1 = N_u / sigma^2; envelope: (N_u/2 + fx a/Z) / sigma^2 (pixel centres: (N_u-1)/2)
    assert b.F_paper[0] == pytest.approx(KER.nu / 330.0**2, rel=1e-9)
    seen = (KER.nu - 1) / 2 + CAM.fx * 0.18 / CAM.Z
    assert b.F[0] == pytest.approx(seen / 330.0**2, rel=1e-9)
    v, a = env.v_max, env.a_max
    eps_q_paper = (v**2 / 2 + CAM.Z * KER.nu * a / (2 * CAM.fx)) * 0.01
    assert b.eps_paper == pytest.approx(eps_q_paper, rel=1e-9)
    assert b.eps > b.eps_paper  # the motion envelope sees steeper slopes than the paper assumes


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize(
    "expr, params, match",
    [
        ("Abs(u)**3", {}, "not C\\^3"),
        ("1/u", {}, "not C\\^3|not finite"),
        ("log(u)", {}, "not C\\^3|complex|not finite"),
        ("floor(u/10)", {}, "piecewise"),
    ],
)
def test_not_C3_on_range(expr, params, match):
    env = MotionEnvelope(-0.05, 0.05, 0.3, 1.0)
    with pytest.raises(ProfileError, match=match):
        estimator_bounds(Pattern(expr, params), KER, CAM, env, 0.01)


def test_smooth_away_from_kink_is_fine():
    # |u|^3 is C^3 on a range that avoids 0
    pat = Pattern("Abs(u)**3/1e8", {}, u_range=(300, 900))
    ker = Kernel(nu=10, nv=10, offset_u=500)
    b = estimator_bounds(pat, ker, CAM, MotionEnvelope(-0.01, 0.01, 0.1, 1.0), 0.01)
    assert b.F[2] > 0


def test_kernel_sees_outside_pattern():
    with pytest.raises(ProfileError, match="outside the pattern"):
        estimator_bounds(PROFILES["linear"], KER, CAM, MotionEnvelope(-0.4, 0.4, 1, 1), 0.01)


def test_kernel_larger_than_sensor_in_bounds():
    with pytest.raises(KernelError):
        estimator_bounds(PROFILES["linear"], Kernel(nu=10, nv=800), CAM,
                         MotionEnvelope(-0.1, 0.1, 1, 1), 0.01)


def test_reserved_symbol_in_profile():
    with pytest.raises(ProfileError, match="function of u alone"):
        derive_estimator(Pattern("u*fx", {"fx": 1.0}))


def test_bad_window():
    with pytest.raises(ProfileError, match="positive"):
        estimator_bounds(PROFILES["linear"], KER, CAM, MotionEnvelope(-0.1, 0.1, 1, 1), 0.0)
