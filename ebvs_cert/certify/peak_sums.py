"""Compiled worst-case sums of a periodic discrete-time system under bounded inputs.

For z_{k+1} = A_k z_k + B_k e_k with |e_k,i| <= d_i, the largest |c^T z_k| over all inputs
is sum_s |c^T Phi(k, k - s) B_{k-s-1}| d (attained by bang-bang inputs). :func:`peak_sums`
evaluates it for every step k of the period and every row c of C, one period of the past at
a time through the lifted monodromy, and stops when a proved bound on the rest is small
(used by :func:`ebvs_cert.certify.loop_models.discrete_peak_gain`).

The steps are independent: the compiled kernels release the GIL and the steps are shared out
among threads, one per available core (a serial compile: numba's parallel target would take
three times as long to compile on a fresh machine for the same speed-up).
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor

import numba
import numpy as np

from ..executor import default_workers

__all__ = ["peak_sums"]


@numba.njit(cache=True, nogil=True)
def _responses(A, B):  # pragma: no cover - compiled
    """G[k, j]: the response at step k to the input of step k - N + j (the last period before k)."""
    N, n, _ = A.shape
    p = B.shape[2]
    G = np.zeros((N, N, n, p))
    Phi = np.eye(n)
    for s in range(N):
        j = (N - 1 - s) % N
        G[0, N - 1 - s] = Phi @ B[j]
        Phi = Phi @ A[j]
    for k in range(1, N):
        for j in range(N - 1):
            G[k, j] = A[k - 1] @ G[k - 1, j + 1]
        G[k, N - 1] = B[k - 1]
    return G


@numba.njit(cache=True, nogil=True)
def _peak_rows(A, G, d, C, tail_tol, max_periods, k0, k1):  # pragma: no cover - compiled
    """The sums, rest bounds and fewest periods of the steps k0 <= k < k1 (see :func:`peak_sums`)."""
    N, n, _ = A.shape
    p = G.shape[3]
    D = C.shape[0]
    total = np.zeros((k1 - k0, D))
    tail = np.zeros((k1 - k0, D))
    periods = max_periods
    dw = np.empty(N * p)
    for j in range(N):
        dw[j * p:(j + 1) * p] = d
    for k in range(k0, k1):
        i = k - k0
        M = np.eye(n)  # Phi(k, k - N) = A_{k-1} ... A_{k-N}
        for s in range(N):
            M = A[(k + s) % N] @ M
        Gk = np.empty((n, N * p))  # columns: the responses of one period's inputs
        for j in range(N):
            for q in range(p):
                Gk[:, j * p + q] = G[k, j, :, q]
        F = 0.0
        for col in range(N * p):
            F += math.sqrt(np.sum(Gk[:, col] ** 2)) * dw[col]
        S, Mq, Q = 0.0, np.eye(n), 0
        while Q < 100 * max_periods:
            nq = math.sqrt(np.sum(Mq * Mq))
            if nq <= 0.5 and Q > 0:
                S = S / (1.0 - nq)
                break
            S += nq
            Mq = Mq @ M
            Q += 1
        else:
            S = math.inf
        W = C.copy()
        done = np.zeros(D, np.bool_)
        it = 0
        while True:
            R = np.abs(W @ Gk) @ dw
            it += 1
            W = W @ M
            all_done = True
            for c in range(D):
                if not done[c]:
                    total[i, c] += R[c]
                    tail[i, c] = F * math.sqrt(np.sum(W[c] ** 2)) * S
                    if tail[i, c] <= tail_tol * total[i, c] or it >= max_periods:
                        done[c] = True
                        periods = min(periods, it)
                    else:
                        all_done = False
            if all_done:
                break
    return total, tail, periods


def peak_sums(A: np.ndarray, B: np.ndarray, d: np.ndarray, C: np.ndarray, tail_tol: float, max_periods: int
              ) -> tuple[np.ndarray, np.ndarray, int]:
    """Worst-case sums over the past, per step k of the period and row c of C.

    sum_s |c^T Phi(k, k - s) B| d, period by period (w_P = c^T M_k^P, M_k = Phi(k, k - N)),
    until the bound on the rest, F_k ||w_P|| S_k, falls below tail_tol times the sum:
    F_k = sum_j,q ||G[k, j, :, q]|| d_q bounds one period's sum for a unit w, and
    S_k = sum_{q < Q} ||M_k^q||_F / (1 - ||M_k^Q||_F) bounds sum_q ||M_k^q|| once
    ||M_k^Q||_F <= 1/2 (inf when that is not reached).

    Parameters
    ----------
    A : numpy.ndarray
        (N, n, n) the period's matrices (float64, C-contiguous).
    B : numpy.ndarray
        (N, n, p) the input matrices.
    d : numpy.ndarray
        (p,) the input bounds.
    C : numpy.ndarray
        (D, n) the output rows.
    tail_tol : float
        Relative size of the rest at which a sum stops.
    max_periods : int
        At most this many periods are summed.

    Returns
    -------
    sums : numpy.ndarray
        (N, D) the sums.
    rest : numpy.ndarray
        (N, D) the bounds on the rest.
    periods : int
        The fewest periods summed.
    """
    N = A.shape[0]
    G = _responses(A, B)
    parts = min(default_workers(), N)
    edges = [N * i // parts for i in range(parts + 1)]
    if parts == 1:
        return _peak_rows(A, G, d, C, tail_tol, max_periods, 0, N)
    with ThreadPoolExecutor(parts) as pool:
        out = list(pool.map(lambda i: _peak_rows(A, G, d, C, tail_tol, max_periods, edges[i], edges[i + 1]),
                            range(parts)))
    return (np.concatenate([o[0] for o in out]), np.concatenate([o[1] for o in out]),
            min(int(o[2]) for o in out))
