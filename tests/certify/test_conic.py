"""The Gram SDP handed to clarabel directly, against cvxpy's compilation of the same program."""

import math

import numpy as np
import pytest
import scipy.sparse as sps

from ebvs_cert.certify.conic import GramSDP, smat, svec_map
from ebvs_cert.certify.ltv import floquet
from ebvs_cert.certify.lyapunov import PeriodicLyapunovProblem
from ebvs_cert.certify.orbit import orbit_system
from ebvs_cert.exceptions import CertificationError

#: The two routes solve the same program; clarabel's iterates differ with the variable order
#: and scaling, so kappa and the rate of a search agree to this (measured: 1e-7 on the paper).
ROUTE_RTOL = 1e-4
#: Solver accuracy on the small SDP with a known optimum.
SOLVER_ATOL = 1e-6


@pytest.fixture(scope="module")
def paper_sys(paper):
    return orbit_system(paper)


def _svec_by_hand(X):
    """Clarabel's triangle: upper triangle by columns, off-diagonal entries times sqrt 2."""
    side = X.shape[0]
    return np.array([X[i, j] * (1.0 if i == j else math.sqrt(2.0)) for j in range(side) for i in range(j + 1)])


@pytest.mark.parametrize("side", [1, 2, 5])
def test_svec_map_and_smat_invert_the_triangle(side):
    rng = np.random.default_rng(side)
    X = rng.normal(size=(side, side))
    X = X + X.T
    s = _svec_by_hand(X)
    assert np.allclose(svec_map(side) @ s, X.reshape(-1, order="F"), rtol=0, atol=1e-15)
    assert np.allclose(smat(s, side), X, rtol=0, atol=1e-15)


@pytest.mark.parametrize("backend", ["clarabel", "cvxpy"])
def test_known_optimum(backend):
    """min w subject to [[w, 1 + alpha w], [1 + alpha w, w]] PSD: at alpha = 0, w = 1 and
    X = [[1, 1], [1, 1]]; at alpha = 2 it needs w >= |1 + 2 w| with w >= 0: infeasible."""
    G = sps.csr_matrix(np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0], [0, 0, 0, 1.0]]))  # X00, X10, X11
    F0 = sps.csr_matrix(np.array([[-1.0], [0.0], [-1.0]]))
    F1 = sps.csr_matrix(np.array([[0.0], [-1.0], [0.0]]))  # X10 = 1 + alpha w
    sdp = GramSDP([2], G, F0, F1, np.array([0.0, 1.0, 0.0]), np.array([1.0]), {"max_threads": 1}, backend)
    sol = sdp.solve(0.0)
    assert sol.status == "optimal" and sol.iterations > 0
    assert sol.free[0] == pytest.approx(1.0, abs=SOLVER_ATOL)
    assert np.allclose(sol.grams[0], np.ones((2, 2)), atol=SOLVER_ATOL)
    assert sdp.solve(2.0).status.startswith("infeasible")


def test_bad_backend_refused(paper_sys):
    with pytest.raises(CertificationError, match="backend"):
        PeriodicLyapunovProblem(paper_sys, 2, backend="scs")
    with pytest.raises(ValueError, match="backend"):
        GramSDP([1], sps.eye(1), sps.eye(1), sps.eye(1), np.zeros(1), np.zeros(1), backend="mosek")


def _same_certificate(a, b):
    """Both certify with one kappa, or both refuse (where both refuse, clarabel's last
    iterates differ and so may the word for it: infeasible, inaccurate, no progress)."""
    assert a.certified == b.certified, (a.status, b.status)
    if a.certified:
        assert a.kappa == pytest.approx(b.kappa, rel=ROUTE_RTOL)
        assert a.margin_gram > 0 and b.margin_gram > 0


def test_routes_agree_on_the_paper_system(paper_sys):
    """Below the Floquet rate both certify with one kappa; above it both refuse."""
    fl = floquet(paper_sys)
    direct = PeriodicLyapunovProblem(paper_sys, 4)
    compiled = PeriodicLyapunovProblem(paper_sys, 4, backend="cvxpy")
    for alpha in (0.5 * fl.rate, 0.98 * fl.rate, 1.01 * fl.rate):
        _same_certificate(direct.solve(alpha), compiled.solve(alpha))
    assert direct.solve(0.98 * fl.rate).certified and not direct.solve(1.01 * fl.rate).certified


@pytest.mark.parametrize("seed", range(6))
def test_routes_agree_on_random_systems(random_trig_system, seed):
    rng = np.random.default_rng([77, seed])
    sys = random_trig_system(rng, 2 + seed % 3)
    fl = floquet(sys)
    alphas = (0.5 * fl.rate, 0.9 * fl.rate, 1.05 * fl.rate) if fl.stable else (0.5 * fl.rate,)
    direct = PeriodicLyapunovProblem(sys, 2)
    compiled = PeriodicLyapunovProblem(sys, 2, backend="cvxpy")
    for alpha in alphas:
        _same_certificate(direct.solve(alpha), compiled.solve(alpha))
