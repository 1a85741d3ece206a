"""Discrete periodic certificates: tight below the exact rate, refused above it, re-checked here."""

import math

import numpy as np
import pytest

from ebvs_cert.certify.discrete import discrete_certificate, discrete_rate, max_discrete_rate

#: Fractions of the exact rate that must be certified / refused.
BELOW, ABOVE = 0.97, 1.001


def random_periodic(rng, n, N, scale):
    A = [rng.normal(size=(n, n)) * scale for _ in range(N)]
    rho = max(abs(np.linalg.eigvals(np.linalg.multi_dot(A[::-1]) if N > 1 else A[0])))
    return [a / rho ** (1 / N) * rng.uniform(0.6, 0.98) for a in A]


def independent_check(As, P, r):
    """Smallest eigenvalue of P_k and of r^2 P_k - A_k^T P_{k+1} A_k, by numpy.linalg.eigvals."""
    N = len(As)
    lo = math.inf
    for k in range(N):
        R = r * r * P[k] - As[k].T @ P[(k + 1) % N] @ As[k]
        lo = min(lo, np.linalg.eigvals(P[k]).real.min(), np.linalg.eigvals(0.5 * (R + R.T)).real.min())
    return lo


@pytest.mark.parametrize("seed", range(12))
def test_certified_below_and_refused_above(seed):
    rng = np.random.default_rng(seed)
    n, N = int(rng.integers(2, 7)), int(rng.integers(1, 40))
    As = random_periodic(rng, n, N, rng.uniform(0.3, 2.0))
    dt = 0.01
    exact = discrete_rate(As, dt)
    c = max_discrete_rate(As, dt, exact)
    assert c.certified and BELOW * exact <= c.alpha <= exact
    assert independent_check(As, c.P, math.exp(-c.alpha * dt)) > 0
    assert not discrete_certificate(As, dt, ABOVE * exact).certified


def test_unstable_is_never_certified():
    As = [np.array([[1.2, 0.0], [0.3, 0.5]])] * 3
    c = max_discrete_rate(As, 1.0)
    assert not c.certified and "not exponentially stable" in c.status


def test_jordan_block_kappa_grows_towards_the_exact_rate():
    As = [np.array([[0.9, 1.0], [0.0, 0.9]])]
    exact = discrete_rate(As, 1.0)
    kappas = [discrete_certificate(As, 1.0, f * exact).kappa for f in (0.5, 0.9, 0.99)]
    assert kappas[0] < kappas[1] < kappas[2]


def _numpy_sequence(As, r):
    """The tight sequence built in numpy, as the construction did before it was compiled."""
    from ebvs_cert.certify.discrete import solve_stein

    n = As[0].shape[0]
    scaled = [A / r for A in As]
    M, W, Phi = np.eye(n), np.zeros((n, n)), np.eye(n)
    for A in scaled:
        M = A @ M
        W += Phi.T @ Phi
        Phi = A @ Phi
    P0 = solve_stein(M.T, W)
    P = np.empty((len(As), n, n))
    nxt = 0.5 * (P0 + P0.T)
    for k in range(len(As) - 1, -1, -1):
        nxt = scaled[k].T @ nxt @ scaled[k] + np.eye(n)
        P[k] = 0.5 * (nxt + nxt.T)
    return M, P / np.linalg.eigvalsh(P)[:, 0].min()


@pytest.mark.parametrize("n,N", [(1, 1), (2, 7), (5, 300), (9, 40)])
def test_compiled_construction_is_numpys_to_rounding(n, N):
    """The compiled monodromy, Gramian and backward recursion against the same products in numpy."""
    from ebvs_cert.certify.discrete import discrete_monodromy

    rng = np.random.default_rng(n * 100 + N)
    As = random_periodic(rng, n, N, 1.0)
    M, P = _numpy_sequence(As, 1.0)
    np.testing.assert_allclose(discrete_monodromy(As), M, rtol=1e-10, atol=1e-12 * np.abs(M).max())
    rate = discrete_rate(As, 0.01)
    cert = discrete_certificate(As, 0.01, 0.97 * rate)
    assert cert.certified
    _, P = _numpy_sequence(As, math.exp(-0.97 * rate * 0.01))
    np.testing.assert_allclose(cert.P, P, rtol=1e-8, atol=1e-10 * np.abs(P).max())


def test_large_and_threaded_monodromies_are_numpys(paper):
    """n >= 12 (past numpy's small-block cache) from four threads at once, and the sampled loop with a
    median of 11 (n = 13): the compiled products write only into memory they own."""
    from concurrent.futures import ThreadPoolExecutor

    from ebvs_cert.certify.discrete import discrete_monodromy
    from ebvs_cert.certify.sampled import SampledLoop

    rng = np.random.default_rng(20)
    systems = [[rng.normal(size=(20, 20)) / 5 for _ in range(30)] for _ in range(8)]

    def numpy_product(As):
        M = np.eye(20)
        for A in As:
            M = A @ M
        return M

    with ThreadPoolExecutor(4) as pool:
        got = list(pool.map(discrete_monodromy, systems * 4))
    for g, As in zip(got, systems * 4):
        want = numpy_product(As)
        np.testing.assert_allclose(g, want, rtol=1e-9, atol=1e-12 * np.abs(want).max())
    assert SampledLoop(paper, median=11).analyse(0.0).rate > 0


def test_stack_refuses_what_is_not_a_period_of_real_square_matrices():
    from ebvs_cert.certify.discrete import discrete_monodromy
    from ebvs_cert.exceptions import ConfigError

    for bad in ([np.eye(2), np.eye(3)], [np.eye(2) * 1j], [], np.eye(2)):
        with pytest.raises(ConfigError):
            discrete_monodromy(bad)
