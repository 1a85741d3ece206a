"""New pattern pairs in the design: a non-polynomial pattern's approximation error enters the error bound.

The law takes K1's estimate for x xdot and K2's for xdot. A Gaussian bump and a tanh ramp give
x xdot exp(-(g x)^2 / (2 s^2)) and xdot / cosh(g x / s)^2 instead (g = fx / Z); the bound then
carries sup |estimate - target| over the motion envelope, proved by interval arithmetic and
checked here against scipy on hand-written numpy functions (not the sympy expressions).
"""

from pathlib import Path

import numpy as np
import pytest
import scipy.optimize
import sympy as sp

from ebvs_cert.certify.loop_models import certify_sampled_loop
from ebvs_cert.design import DesignSpace, design
from ebvs_cert.design.evaluate import pattern_problem
from ebvs_cert.design.report import validate_design
from ebvs_cert.exceptions import ProfileError
from ebvs_cert.model.estimator import XDOT, X, estimate_target, estimator_bounds
from ebvs_cert.model.profile import MotionEnvelope, ideal_net_count, proved_sup_abs
from ebvs_cert.setup import Pattern, load_setup, paper_setup

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
GAUSS_TANH = EXAMPLES / "patterns_gauss_tanh.toml"
SIGMA500 = EXAMPLES / "patterns_sigma500_k3e-3.toml"
GAUSS = Pattern("A*exp(-u**2/(2*s**2))", {"A": 36.7, "s": 2000.0})
TANH = Pattern("A*tanh(u/s)", {"A": 6.6, "s": 3000.0})
PAPER = paper_setup()
G = PAPER.camera.fx / PAPER.camera.Z


def _err_gauss(x, s=2000.0):
    """estimate / xdot - x for the Gaussian bump, by hand."""
    return x * np.exp(-(G * x) ** 2 / (2 * s**2)) - x


def _err_tanh(x, s=3000.0):
    """estimate / xdot - 1 for the tanh ramp, by hand."""
    return 1.0 / np.cosh(G * x / s) ** 2 - 1.0


def _scipy_sup(fn, lo, hi):
    """max |fn| on [lo, hi]: dense grid, then scipy's bounded search around the best point."""
    grid = np.linspace(lo, hi, 20001)
    i = int(np.argmax(np.abs(fn(grid))))
    a, b = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    res = scipy.optimize.minimize_scalar(lambda t: -abs(fn(t)), bounds=(a, b), method="bounded",
                                         options={"xatol": 1e-12})
    return max(float(np.abs(fn(grid)).max()), -float(res.fun))


@pytest.mark.parametrize("pattern, fn, target", [(GAUSS, _err_gauss, X * XDOT), (TANH, _err_tanh, XDOT)])
def test_approximation_error_is_proved_and_agrees_with_scipy(pattern, fn, target):
    env = MotionEnvelope(-0.12, 0.23, 0.9, 5.0)  # asymmetric: the sup is at the far end
    b = estimator_bounds(pattern, PAPER.kernel_q, PAPER.camera, env, 0.002)
    assert estimate_target(pattern) == target and b.target == str(target)
    ref = env.v_max * _scipy_sup(fn, env.x_min, env.x_max)
    assert ref > 0
    assert ref * (1 - 1e-12) <= b.approx <= ref * (1 + 2e-3)
    theorem1 = (b.L_time * b.dt + b.L_space) / abs(b.constant)
    assert b.eps == pytest.approx(theorem1 + b.approx, rel=1e-12)


def test_approximation_error_grows_with_travel_and_is_zero_for_the_polynomials():
    travels = (0.08, 0.16, 0.24)
    for pattern in (GAUSS, TANH):
        approx = [estimator_bounds(pattern, PAPER.kernel_q, PAPER.camera, MotionEnvelope(-x, x, 0.8, 4.0),
                                   0.002).approx for x in travels]
        assert all(a2 > a1 > 0 for a1, a2 in zip(approx, approx[1:])), approx
    for pattern, target in ((PAPER.pattern_q, "x*xdot"), (PAPER.pattern_l, "xdot")):
        env = MotionEnvelope(-0.25, 0.25, 0.8, 4.0)
        b = estimator_bounds(pattern, PAPER.kernel_q, PAPER.camera, env, 0.002)
        assert b.approx == 0.0 and b.target == target


@pytest.mark.parametrize("pattern, truth", [(GAUSS, lambda x, v: x * v), (TANH, lambda x, v: v)])
def test_bound_with_the_approximation_holds_for_ideal_counts_and_needs_it(pattern, truth):
    """|N / (constant dt) - target| <= Theorem 1's per-window bound + approx; without approx it fails."""
    dt = 0.005
    t = np.arange(0.0, 6.0, dt)
    x = 0.19 * np.sin(4.2 * t) + 0.02 * np.sin(9.1 * t + 1.0)
    v = 0.19 * 4.2 * np.cos(4.2 * t) + 0.02 * 9.1 * np.cos(9.1 * t + 1.0)
    x1 = 0.19 * np.sin(4.2 * (t + dt)) + 0.02 * np.sin(9.1 * (t + dt) + 1.0)
    acc = 0.19 * 4.2**2 + 0.02 * 9.1**2
    env = MotionEnvelope(-0.21, 0.21, float(np.abs(v).max()) + 0.01, acc)  # |x| <= 0.21 all along
    b = estimator_bounds(pattern, PAPER.kernel_q, PAPER.camera, env, dt)
    est = ideal_net_count(pattern, PAPER.kernel_q, PAPER.camera, x, x1) / (b.constant * dt)
    err = np.abs(est - truth(x, v))
    theorem1 = b.bound(dt) / (abs(b.constant) * dt)
    assert err.max() <= theorem1 + b.approx
    assert err.max() > theorem1  # the approximation term is needed
    assert err.max() > 0.2 * (theorem1 + b.approx)  # and the bound is not vacuous


def test_proved_sup_against_scipy_with_an_interior_maximum():
    e = sp.sin(3 * X) * sp.exp(-X**2)
    low, up = proved_sup_abs(e, X, -2.0, 2.5)
    ref = _scipy_sup(lambda s: np.sin(3 * s) * np.exp(-s**2), -2.0, 2.5)
    assert low <= ref * (1 + 1e-12) and ref <= up <= low * (1 + 1e-3)
    with pytest.raises(ProfileError, match="interval arithmetic"):
        proved_sup_abs(sp.atan(X), X, -1.0, 1.0)


def test_a_pattern_the_law_cannot_use_is_refused_by_name():
    s = PAPER.replace(pattern_q={"expr": "k*u", "params": {"k": 2e-3}})  # K1's estimate would be xdot
    assert "K1" in pattern_problem(s)
    r = design(s, space=DesignSpace(grid=1, rounds=0, discrete=False))
    assert not r.feasible and r.binding == "pattern" and "x*xdot" in r.reason
    for path in (GAUSS_TANH, SIGMA500, EXAMPLES / "patterns_gauss_tanh_narrow.toml"):
        assert pattern_problem(load_setup(path)) is None


#: The Gauss/tanh pair at the paper's orbit and gain: one candidate, a few evaluations.
NARROW = DesignSpace(a=(0.18, 0.18), period=(1.5, 1.5), K=(1.5, 1.5), grid=1, rounds=0, discrete=False,
                     verify=1)


@pytest.fixture(scope="module")
def gauss_tanh_design():
    return design(load_setup(GAUSS_TANH), space=NARROW)


def test_gauss_tanh_design_certifies_with_the_approximation_in_its_bound(gauss_tanh_design):
    r = gauss_tanh_design
    assert r.feasible and r.best is not None and r.setup is not None
    cert = certify_sampled_loop(r.setup, phases=1, refine=False, error_bound="theorem1")
    assert cert.certified and cert.iss is not None
    assert r.best.approx_q is not None and r.best.approx_q > 0  # the bump's approximation is in the bound
    env = cert.iss["error_bound"]["envelope"]
    box = MotionEnvelope(env["x_min"], env["x_max"], env["v_max"], env["a_max"])
    s = r.setup
    for key, pattern, kernel in (("q", s.pattern_q, s.kernel_q), ("l", s.pattern_l, s.kernel_l)):
        b = estimator_bounds(pattern, kernel, s.camera, box, s.control.dt)
        assert b.approx > 0
        assert cert.iss["error_bound"][f"eps_{key}"] >= b.approx


def test_gauss_tanh_design_holds_its_orbit_in_the_tube_with_events(gauss_tanh_design):
    v = validate_design(gauss_tanh_design, seeds=(0,), duration=12.0)
    run = v["runs"][0]
    assert "error" not in run, run
    assert v["holds"], (run, v["certified_position_radius"])
