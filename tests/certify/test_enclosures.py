"""Intervals, Taylor models and the window's map over boxes: every enclosure checked against an
independent route (mpmath at 60 digits for the arithmetic; the compiled period map and its
Jacobians for the window's map at points inside the boxes)."""

from __future__ import annotations

import math

import mpmath
import numpy as np
import pytest

from ebvs_cert.certify.intervals import Interval
from ebvs_cert.certify.jets import Jet, median, select, variables
from ebvs_cert.certify.sampled import SampledLoop
from ebvs_cert.certify.taylor import TM
from ebvs_cert.certify.window_enclosure import StepConstants, window_step

mpmath.mp.dps = 60
RNG = np.random.default_rng(20261221)


def _mp(x: float) -> mpmath.mpf:
    return mpmath.mpf(float(x))


def _inside(value: mpmath.mpf, lo: float, hi: float) -> bool:
    return _mp(lo) <= value <= _mp(hi)


@pytest.mark.parametrize("op", ["+", "-", "*", "/"])
def test_interval_field_operations_enclose_the_exact_results(op):
    a = RNG.normal(size=400) * 10.0 ** RNG.integers(-8, 8, size=400)
    b = RNG.normal(size=400) * 10.0 ** RNG.integers(-8, 8, size=400)
    A, B = Interval(a), Interval(b)
    R = {"+": A + B, "-": A - B, "*": A * B, "/": A / B}[op]
    f = {"+": lambda x, y: x + y, "-": lambda x, y: x - y, "*": lambda x, y: x * y, "/": lambda x, y: x / y}[op]
    for i in range(len(a)):
        assert _inside(f(_mp(a[i]), _mp(b[i])), R.lo[i], R.hi[i]), (op, a[i], b[i])
        assert R.lo[i] < R.hi[i]  # widened: a point result is never claimed exactly


@pytest.mark.parametrize("name", ["exp", "log", "tanh", "sin", "cos"])
def test_interval_functions_enclose_the_function_over_the_interval(name):
    lo = RNG.uniform(0.01, 7.0, size=300) if name == "log" else RNG.uniform(-7.0, 7.0, size=300)
    width = 10.0 ** RNG.uniform(-9, 0.5, size=300)
    X = Interval(lo, lo + width)
    Y = getattr(X, name)()
    f = getattr(mpmath, name)
    for i in range(len(lo)):
        for s in np.linspace(0.0, 1.0, 7):
            x = _mp(lo[i]) + _mp(s) * (_mp(lo[i] + width[i]) - _mp(lo[i]))
            assert _inside(f(x), Y.lo[i], Y.hi[i]), (name, lo[i], width[i], s)


def test_sin_and_cos_find_the_extrema_inside():
    X = Interval(np.array([1.5, math.pi - 0.01, 4.7]), np.array([1.6, math.pi + 0.01, 4.72]))
    assert X.sin().hi[0] == 1.0 and X.cos().lo[1] == -1.0 and X.sin().lo[2] == -1.0
    assert X.cos().hi[0] < 1.0  # no maximum of cos in [1.5, 1.6]


def test_a_nan_is_never_decided():
    X = Interval(0.0) * Interval(np.inf)  # 0 * inf
    assert not X.certainly_positive().any() and not X.certainly_negative().any()
    assert not np.isfinite(X.mag).all()


def _tm_cases(d):
    """Compositions of the functions the window's map uses, with their mpmath twins."""
    return [
        (lambda x: (x * 3.0 + 0.5).exp() * (x - 0.2), lambda x: mpmath.exp(3 * x + 0.5) * (x - 0.2)),
        (lambda x: ((x * 1000.0 + 0.01).cos() * 1000.0).tanh(), lambda x: mpmath.tanh(1000 * mpmath.cos(1000 * x + 0.01))),
        (lambda x: (1.0 - (x + 0.01) / (x * 2.0 - 1.25)).log() / 2.53, lambda x: mpmath.log(1 - (x + 0.01) / (2 * x - 1.25)) / 2.53),
        (lambda x: (x * 4.1887902047863905 + 0.37).sin().sqr() / (x + 2.0), lambda x: mpmath.sin(4.1887902047863905 * x + 0.37) ** 2 / (x + 2)),
    ]


@pytest.mark.parametrize("h", [1e-6, 1e-4, 0.05])
def test_taylor_models_enclose_compositions_at_every_delta(h):
    d = TM.variable(np.zeros(3), np.array([h, h / 3, h / 10]))
    for f, g in _tm_cases(d):
        m = f(d)
        for j, hj in enumerate((h, h / 3, h / 10)):
            for s in np.linspace(0.0, 1.0, 9):
                x = _mp(s) * _mp(hj)
                poly = _mp(m.c0[j]) + _mp(m.c1[j]) * x + _mp(m.c2[j]) * x * x
                assert _inside(g(x) - poly, m.r.lo[j], m.r.hi[j]), (h, j, s)


def test_taylor_models_on_a_domain_without_zero():
    # the Lagrange point lies between c0 and x: on [1, 2] c0 = f(0) is outside the model's range
    d = TM.variable(np.array([1.0, -3.0]), np.array([2.0, -2.5]))
    for f, g in ((lambda x: x.exp(), mpmath.exp), (lambda x: x.tanh(), mpmath.tanh), (lambda x: x.sin(), mpmath.sin),
                 (lambda x: (x + 4.0).log(), lambda x: mpmath.log(x + 4)), (lambda x: (x + 4.0).reciprocal(),
                                                                              lambda x: 1 / (x + 4))):
        m = f(d)
        for j, (lo, hi) in enumerate(((1.0, 2.0), (-3.0, -2.5))):
            for s in np.linspace(0.0, 1.0, 9):
                x = _mp(lo) + _mp(s) * (_mp(hi) - _mp(lo))
                poly = _mp(m.c0[j]) + _mp(m.c1[j]) * x + _mp(m.c2[j]) * x * x
                assert _inside(g(x) - poly, m.r.lo[j], m.r.hi[j]), (j, s)


def test_taylor_models_are_second_order_tight():
    # e^{2 delta} over [0, h]: the remainder is of order h^3
    for h in (1e-3, 1e-4):
        m = (TM.variable(np.zeros(1), np.full(1, h)) * 2.0).exp()
        assert float(m.r.mag[0]) < 2.0 * (2 * h) ** 3
        assert m.c1[0] == 2.0 and m.c2[0] == 2.0


def test_median_of_models_uses_the_differences():
    d = TM.variable(np.zeros(1), np.full(1, 1e-3))
    a, b, c = d * 1.0 + 1.0, d * 1.0 + 1.0 + 1e-9, d * -3.0 + 5.0  # a, b move together: b stays above a
    m, cand = median([a, b, c])
    assert cand[:, 0].tolist() == [False, True, False]
    # as plain intervals a and b overlap, and the median could be either
    _, cand_iv = median([a.range(), b.range(), c.range()])
    assert cand_iv[:, 0].tolist() == [True, True, False]


def test_select_hulls_the_undecided_branch():
    x = Interval(np.array([-1.0, 1.0]), np.array([1.0, 2.0]))
    out = select(x.certainly_positive(), x.hi <= 0, Interval(np.array([10.0, 10.0])), Interval(np.array([20.0, 20.0])))
    assert out.lo.tolist() == [10.0, 10.0] and out.hi.tolist() == [20.0, 10.0]


@pytest.fixture(scope="module")
def loop_and_orbit():
    from ebvs_cert.setup import paper_setup
    loop = SampledLoop(paper_setup())
    return loop, loop.analyse(0.00414)


def test_the_window_map_on_floats_is_the_compiled_one(loop_and_orbit):
    loop, orb = loop_and_orbit
    n = loop.n
    cs = StepConstants.of(loop)
    z = [orb.z[:, i] for i in range(n)]
    z1, bad, kinks = window_step(orb.t, z, cs)
    assert not bad.any() and not kinks.any()
    nxt = np.roll(orb.z, -1, axis=0)
    for i in range(n):
        assert np.max(np.abs(z1[i] - nxt[:, i])) < 1e-12
    J = variables(z + [orb.t])
    out, _, _ = window_step(J[-1], J[:-1], cs)
    A = np.stack([out[i].d[:n] for i in range(n)]).transpose(2, 0, 1)
    assert np.max(np.abs(A - orb.A)) < 1e-12


def test_the_window_maps_jacobian_over_a_box_encloses_every_point(loop_and_orbit):
    loop, orb = loop_and_orbit
    n = loop.n
    cs = StepConstants.of(loop)
    r = 1e-8
    Z = [Interval(orb.z[:, i] - r, orb.z[:, i] + r) for i in range(n)]
    T = Interval(orb.t - 1e-7, orb.t + 1e-7)
    J = variables(Z + [T])
    out, bad, _ = window_step(J[-1], J[:-1], cs)
    assert not bad.any()
    lo = np.stack([out[i].d.lo for i in range(n)])  # (n, n + 1, N)
    hi = np.stack([out[i].d.hi for i in range(n)])
    for _ in range(5):
        zp = [orb.z[:, i] + RNG.uniform(-r, r, size=len(orb.t)) for i in range(n)]
        tp = orb.t + RNG.uniform(-1e-7, 1e-7, size=len(orb.t))
        Jp = variables(zp + [tp])
        op, _, _ = window_step(Jp[-1], Jp[:-1], cs)
        D = np.stack([op[i].d for i in range(n)])
        assert np.all(lo <= D) and np.all(D <= hi)


def test_the_window_maps_model_encloses_the_map_along_the_phase(loop_and_orbit):
    loop, orb = loop_and_orbit
    n, N = loop.n, len(orb.t)
    cs = StepConstants.of(loop)
    h = 2e-6
    y = RNG.normal(size=(N, n)) * 0.5
    d = TM.variable(np.zeros(N), np.full(N, h))
    Z = [d * y[:, i] + orb.z[:, i] for i in range(n)]
    F, bad, _ = window_step(d + orb.t, Z, cs)
    assert not bad.any()
    for s in np.linspace(0.0, 1.0, 6):
        dl = s * h
        f, _, _ = window_step(orb.t + dl, [orb.z[:, i] + dl * y[:, i] for i in range(n)], cs)
        for i in range(n):
            c = F[i].c0 + F[i].c1 * dl + F[i].c2 * dl * dl
            # the float evaluation itself rounds (1e-15 relative): within the remainder plus that
            assert np.all(f[i] >= c + F[i].r.lo - 1e-14) and np.all(f[i] <= c + F[i].r.hi + 1e-14)


def test_jets_over_models_differentiate_models():
    d = TM.variable(np.zeros(1), np.full(1, 1e-4))
    (x,) = variables([d * 2.0 + 1.0])
    y = x * x * x  # dy/dx = 3 x^2 = 3 (1 + 2 delta)^2
    g = y.d[0]
    assert isinstance(y, Jet) and g.c0[0] == 3.0 and g.c1[0] == 12.0 and g.c2[0] == 12.0
