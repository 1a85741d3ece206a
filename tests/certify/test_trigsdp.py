"""Matrix trig polynomials and the every-theta Gram constraint, against numpy evaluation."""

import math
import time

import cvxpy as cp
import numpy as np
import pytest

from ebvs_cert.certify.ltv import PeriodicSystem, TrigMatrix
from ebvs_cert.certify.lyapunov import PeriodicLyapunovProblem
from ebvs_cert.certify.trigsdp import (
    MAX_SDP_COST,
    TrigPoly,
    basis_size,
    check_sdp_size,
    gram_constraint,
    gram_lower_bound,
    gram_operator,
    gram_side,
    gram_terms,
    product_rule,
    sdp_cost,
    sym_index,
)
from ebvs_cert.exceptions import ConfigError

THETA = np.linspace(0.0, 2 * math.pi, 97)
EVAL_ATOL = 1e-12       # products and derivatives of small polynomials, evaluated two ways
FD_STEP = 1e-6
FD_ATOL = 1e-6          # central difference against the exact derivative
REFUSAL_SECONDS = 1.0   # an oversized SDP is refused before anything is built


def _basis(i, th):
    if i == 0:
        return np.ones_like(th)
    k = (i + 1) // 2
    return np.cos(k * th) if i % 2 else np.sin(k * th)


@pytest.mark.parametrize("i", range(7))
@pytest.mark.parametrize("j", range(7))
def test_product_rule_against_numpy(i, j):
    lhs = _basis(i, THETA) * _basis(j, THETA)
    rhs = sum(c * _basis(k, THETA) for k, c in product_rule(i, j))
    assert np.allclose(lhs, rhs, atol=EVAL_ATOL)


def _random_poly(rng, deg, shape=(2, 2)):
    return TrigPoly({i: rng.normal(size=shape) for i in range(basis_size(deg))}, shape)


def test_product_transpose_and_derivative():
    rng = np.random.default_rng(1)
    A, B = _random_poly(rng, 2), _random_poly(rng, 3)
    Am, Bm = A.to_trig_matrix(), B.to_trig_matrix()
    assert np.allclose((A @ B).to_trig_matrix()(THETA), Am(THETA) @ Bm(THETA), atol=EVAL_ATOL)
    assert np.allclose(A.T().to_trig_matrix()(THETA), np.transpose(Am(THETA), (0, 2, 1)), atol=EVAL_ATOL)
    fd = (Am(THETA + FD_STEP) - Am(THETA - FD_STEP)) / (2 * FD_STEP)
    assert np.allclose(A.derivative().to_trig_matrix()(THETA), fd, atol=FD_ATOL)
    assert (A @ B).degree == 5


def test_trig_matrix_round_trip():
    rng = np.random.default_rng(2)
    M = _random_poly(rng, 2).to_trig_matrix()
    assert TrigMatrix.from_dict(M.to_dict()) == M
    assert TrigPoly.from_trig_matrix(M).to_trig_matrix() == M


def test_gram_lower_bound_is_a_lower_bound():
    """L = (2 + cos theta) I + sin(theta) E: a Gram certificate from the SDP, and its proved lower
    bound below the true min_theta lambda_min (numpy on a fine grid) and above zero."""
    n = 2
    E = np.array([[0.0, 0.5], [0.5, 0.0]])
    L = TrigPoly({0: 2 * np.eye(n), 1: np.eye(n), 2: E}, (n, n))
    X, cons, m = gram_constraint(L, n)
    cp.Problem(cp.Minimize(0), cons).solve(solver="CLARABEL")
    lb = gram_lower_bound(L, X.value, m, n)
    true_min = np.linalg.eigvalsh(L.to_trig_matrix()(np.linspace(0, 2 * math.pi, 20001)))[:, 0].min()
    assert 0 < lb <= true_min
    assert gram_side(L.degree, n) == X.shape[0]


@pytest.mark.parametrize(("m", "n"), [(0, 2), (1, 2), (2, 3)])
def test_gram_operator_is_phi_X_phi(m, n):
    """G vec(X) holds the basis coefficients of phi(theta)^T X phi(theta), evaluated with numpy; the
    upper-triangle operator keeps exactly the rows a <= b of each coefficient."""
    rng = np.random.default_rng(3)
    side = gram_side(2 * m, n)
    X = rng.normal(size=(side, side))
    X = X + X.T
    x = X.reshape(-1, order="F")
    C = (gram_operator(m, n) @ x).reshape(gram_terms(m), n * n)
    lhs = sum(np.multiply.outer(_basis(q, THETA), C[q].reshape(n, n, order="F")) for q in range(len(C)))
    phi = np.stack([np.kron(np.array([_basis(i, th) for i in range(basis_size(m))])[:, None], np.eye(n))
                    for th in THETA])
    assert np.allclose(lhs, np.transpose(phi, (0, 2, 1)) @ X @ phi, atol=EVAL_ATOL)
    assert np.array_equal(gram_operator(m, n, upper=True) @ x, C[:, sym_index(n)].ravel())


def test_sdp_cost_grows_and_caps():
    assert sdp_cost([gram_side(5, 2)], 2) < sdp_cost([gram_side(25, 2)], 2)
    check_sdp_size([gram_side(25, 2)] + [gram_side(24, 2)] * 2, 2, "degree 24")  # the measured limit
    with pytest.raises(ConfigError, match="too large"):
        check_sdp_size([gram_side(101, 2)] + [gram_side(100, 2)] * 2, 2, "degree 100")
    assert sdp_cost([gram_side(101, 2)] + [gram_side(100, 2)] * 2, 2) > 100 * MAX_SDP_COST


@pytest.mark.parametrize("degree", [100, 40])
def test_oversized_lyapunov_problem_refused_fast(degree):
    sys = PeriodicSystem.from_fourier([[-1.0, 1.0], [0.0, -2.0]], [[[0.3, 0.0], [0.0, 0.1]]],
                                      period=1.0)
    t0 = time.perf_counter()
    with pytest.raises(ConfigError, match=r"degree \d+ on 2 states.*is too large.*limit"):
        PeriodicLyapunovProblem(sys, degree)
    assert time.perf_counter() - t0 < REFUSAL_SECONDS
