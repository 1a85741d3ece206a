"""Law (8): the orbit solves the closed loop; A(t), Q(t) equal the paper's printed forms."""

import numpy as np
import sympy as sp

from ebvs_cert.model.control_law import (
    SYM,
    T,
    closed_loop_acceleration,
    corollary1_Q,
    law_expression,
    linearisation,
    numeric_linearisation,
)

p1, d, w, eta, a, K = SYM.p1, SYM.delta, SYM.omega, SYM.eta, SYM.a, SYM.K


def test_orbit_is_exact_solution():
    xs = a * sp.sin(w * T)
    acc = closed_loop_acceleration().subs({SYM.x: xs, SYM.xdot: sp.diff(xs, T)})
    assert sp.simplify(acc - sp.diff(xs, T, 2)) == 0


def test_law_is_eq8():
    u = law_expression()
    printed = (p1 * a * w * sp.cos(w * T) - a * w**2 * sp.sin(w * T) + SYM.p3
               - K * (SYM.xv_hat * SYM.v_hat - a**3 * w**2 * sp.sin(w * T) * sp.cos(w * T) ** 2)) / SYM.p2
    assert sp.simplify(u - printed) == 0


def test_linearisation_equals_paper():
    A = linearisation()
    paper = sp.Matrix([[0, 1], [-d * w**2 * sp.cos(w * T) ** 2, -p1 - d * w * sp.sin(2 * w * T)]])
    assert sp.simplify(A - paper) == sp.zeros(2, 2)


def test_Q_equals_paper_printed():
    """Q(t) = -(P A + A^T P)/2 with P = [[1, 1/p1], [1/p1, eta]], entries as printed."""
    Q = corollary1_Q()
    c, s2 = sp.cos(w * T), sp.sin(2 * w * T)
    printed = sp.Matrix([
        [d * w**2 * c**2 / p1, (d * w * s2 / p1 + eta * d * w**2 * c**2) / 2],
        [(d * w * s2 / p1 + eta * d * w**2 * c**2) / 2, eta * p1 - 1 / p1 + eta * d * w * s2],
    ])
    assert sp.simplify(Q - printed) == sp.zeros(2, 2)


def test_linearisation_matches_finite_difference_of_closed_loop(paper):
    """Independent route: numeric Jacobian of the nonlinear closed loop along the orbit."""
    acc = sp.lambdify((T, SYM.x, SYM.xdot), closed_loop_acceleration().subs({
        p1: paper.plant.p1_fwd, SYM.p2: paper.plant.p2_fwd, SYM.p3: paper.plant.p3_fwd,
        a: paper.orbit.a, w: paper.orbit.omega, K: paper.control.K}))
    A = numeric_linearisation(paper)
    om, am = paper.orbit.omega, paper.orbit.a
    h = 1e-6
    for t in np.linspace(0, 1.5, 7):
        x, v = am * np.sin(om * t), am * om * np.cos(om * t)
        J = [(acc(t, x + h, v) - acc(t, x - h, v)) / (2 * h), (acc(t, x, v + h) - acc(t, x, v - h)) / (2 * h)]
        np.testing.assert_allclose(A(t)[1], J, rtol=1e-7, atol=1e-9)
        assert A(t)[0].tolist() == [0.0, 1.0]
