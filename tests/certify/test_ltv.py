"""Floquet analysis against outside references: Mathieu (scipy.special), Hill, Markus-Yamabe."""

import math

import numpy as np
import pytest
import scipy.linalg
import scipy.special
import sympy as sp

from ebvs_cert.certify.ltv import PeriodicSystem, floquet, kappa_star, transition_grid
from ebvs_cert.exceptions import PeriodicSystemError

t = sp.Symbol("t", real=True)
TRACE_TOL = 1e-8
LIOUVILLE_TOL = 1e-9


def mathieu(a, q, c):
    return PeriodicSystem.from_sympy(sp.Matrix([[0, 1], [-(a - 2 * q * sp.cos(2 * t)), -c]]), sp.pi)


@pytest.mark.parametrize("q", [0.5, 1.0, 2.5])
@pytest.mark.parametrize("c", [0.0, 0.1, 0.4])
@pytest.mark.parametrize("kind, m", [("a", 0), ("a", 1), ("b", 1), ("a", 2), ("b", 2)])
def test_damped_mathieu_on_characteristic_curves(q, c, kind, m):
    """At a = a_m(q) + c^2/4 (or b_m) the undamped part has a pi- or 2pi-periodic solution:
    trace M = +-2 e^{-c pi / 2} (sign (-1)^m), independent of our integration choices."""
    char = scipy.special.mathieu_a(m, q) if kind == "a" else scipy.special.mathieu_b(m, q)
    fl = floquet(mathieu(char + c**2 / 4, q, c))
    expected = 2 * (-1) ** m * math.exp(-c * math.pi / 2)
    assert np.trace(fl.monodromy) == pytest.approx(expected, abs=TRACE_TOL)
    assert fl.liouville_rel_error < LIOUVILLE_TOL
    # double multiplier +-e^{-c pi/2}: the rate is c/2 up to the sqrt-sensitivity of a Jordan block
    assert fl.rate == pytest.approx(c / 2, abs=5e-4)
    if m % 2 == 1:
        assert np.all(fl.multipliers.real < 0)  # negative multipliers handled


def test_mathieu_instability_tongue():
    q = 1.0
    lo, hi = scipy.special.mathieu_b(1, q), scipy.special.mathieu_a(1, q)
    fl = floquet(mathieu(0.5 * (lo + hi), q, 0.0))
    assert not fl.stable and fl.rate < 0
    fl = floquet(mathieu(0.5 * (lo + hi) + 0.3**2 / 4, q, 0.3))
    assert abs(np.trace(fl.monodromy)) > 2 * math.exp(-0.3 * math.pi / 2)


def test_mathieu_complex_multipliers_stable_region():
    fl = floquet(mathieu(3.0, 0.5, 0.2))  # between a_1 and b_2: elliptic, complex pair
    assert np.all(np.abs(fl.multipliers.imag) > 1e-3)
    assert fl.spectral_radius == pytest.approx(math.exp(-0.2 * math.pi / 2), rel=1e-9)


@pytest.mark.parametrize("w1, w2, c", [(1.0, 2.0, 0.0), (0.5, 3.0, 0.2), (2.0, 0.3, 0.05)])
def test_hill_square_wave_closed_form(w1, w2, c):
    T = 2.0

    def A(tt):
        w = w1 if (tt % T) < T / 2 else w2
        return np.array([[0.0, 1.0], [-(w**2), -c]])

    sys = PeriodicSystem(A, T, breakpoints=[T / 2])
    A1, A2 = A(0.1), A(1.1)
    M = scipy.linalg.expm(A2 * T / 2) @ scipy.linalg.expm(A1 * T / 2)
    fl = floquet(sys)
    np.testing.assert_allclose(fl.monodromy, M, rtol=1e-9, atol=1e-10)
    assert fl.liouville_rel_error < LIOUVILLE_TOL
    assert sys.trig is None


def markus_yamabe():
    c, s = sp.cos(t), sp.sin(t)
    return sp.Matrix([[-1 + sp.Rational(3, 2) * c**2, 1 - sp.Rational(3, 2) * s * c],
                      [-1 - sp.Rational(3, 2) * s * c, -1 + sp.Rational(3, 2) * s**2]])


def test_markus_yamabe_frozen_stable_but_unstable():
    A = markus_yamabe()
    sys = PeriodicSystem.from_sympy(A, sp.pi)
    for tt in np.linspace(0, math.pi, 50):
        ev = np.linalg.eigvals(sys.A(tt))
        np.testing.assert_allclose(ev.real, -0.25, atol=1e-12)  # frozen-time: always stable
    fl = floquet(sys)
    assert not fl.stable
    assert fl.rate == pytest.approx(-0.5, rel=1e-9)  # solution e^{t/2} (-cos t, sin t)
    np.testing.assert_allclose(sorted(np.abs(fl.multipliers)), [math.exp(-math.pi), math.exp(math.pi / 2)],
                               rtol=1e-9)


def test_trig_coefficients_match_matrix():
    sys = PeriodicSystem.from_sympy(markus_yamabe(), sp.pi)
    assert sys.trig is not None and sys.trig.degree == 1
    ts = np.linspace(0, 3, 17)
    np.testing.assert_allclose(sys.trig(2 * np.pi * ts / sys.period), np.stack([sys.A(x) for x in ts]),
                               atol=1e-14)


@pytest.mark.parametrize("entries", [
    ["0.3 - 1.7*cos(2*t) + 0.25*sin(t)", "2*cos(t)*sin(t) + cos(t)**2", "-1", "sin(3*t)/4 - 1/3"],
    ["cos(t)*cos(2*t) - 0.1", "cos(t + pi/3)", "0.5*sin(2.0*t)*cos(t)", "sin(t)**3"],
])
def test_fourier_coefficients_against_the_fft(entries):
    """Terms read off directly (c cos k t, c sin k t) and terms rewritten in exponentials
    (products, powers, phases): the coefficients equal an FFT of the lambdified matrix."""
    t = sp.Symbol("t", real=True)
    A = sp.Matrix(2, 2, [sp.sympify(e, locals={"t": t}) for e in entries])
    sys = PeriodicSystem.from_sympy(A, 2 * sp.pi, t=t)
    n = 64
    f = sp.lambdify(t, A, "numpy")
    samples = np.stack([np.array(f(x), dtype=complex).real for x in 2 * np.pi * np.arange(n) / n])
    F = np.fft.fft(samples, axis=0) / n
    tm = sys.trig
    assert tm is not None
    np.testing.assert_allclose(tm.c0, F[0].real, atol=1e-13)
    for k in range(1, tm.degree + 1):
        np.testing.assert_allclose(tm.cos[k - 1], 2 * F[k].real, atol=1e-13)
        np.testing.assert_allclose(tm.sin[k - 1], -2 * F[k].imag, atol=1e-13)
    assert np.max(np.abs(F[tm.degree + 1:n - tm.degree])) < 1e-13  # nothing above the degree


def test_kappa_star_lti_against_expm():
    A = np.array([[-0.3, 2.0], [-0.5, -0.4]])
    sys = PeriodicSystem(lambda tt: A, 1.0)
    alpha = 0.1
    taus = np.linspace(0, 40, 40001)
    direct = max(np.linalg.norm(scipy.linalg.expm(A * x), 2) * math.exp(alpha * x) for x in taus[::10])
    assert kappa_star(sys, alpha) == pytest.approx(direct, rel=1e-3)
    assert kappa_star(sys, 10.0) == math.inf


def test_transition_grid_semigroup():
    sys = mathieu(1.3, 0.7, 0.1)
    T = sys.period
    phi = transition_grid(sys, [0.3, T, T + 0.3])
    # Phi(T + s, 0) = Phi(T + s, T) Phi(T, 0) = Phi(s, 0) M by periodicity
    np.testing.assert_allclose(phi[2], phi[0] @ phi[1], rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("bad, match", [
    (("[[0, 1], [x, 0]]", "pi"), "depend on t only"),
    (("[[0, 1], [-1, 0]]", "-1"), "positive"),
    (("[[0, 1], [-cos(t), 0]]", "1"), "not periodic"),
    (("[[0, 1, 2], [-1, 0, 1]]", "pi"), "square"),
])
def test_bad_systems(bad, match):
    with pytest.raises(PeriodicSystemError, match=match):
        PeriodicSystem.from_sympy(*bad)


def test_floquet_result_round_trip():
    import json

    from ebvs_cert.certify.ltv import FloquetResult

    tt = sp.Symbol("t", real=True)
    fl = floquet(PeriodicSystem.from_sympy(sp.Matrix([[-1 + sp.cos(tt), 1], [0, -2]]), 2 * sp.pi))
    back = FloquetResult.from_dict(json.loads(json.dumps(fl.to_dict())))
    assert back == fl
