"""Compiled worst-case sums of a periodic discrete-time system under bounded inputs.

For z_{k+1} = A_k z_k + B_k e_k with |e_k,i| <= d_i, the largest |c^T z_k| over all inputs
is sum_s |c^T Phi(k, k - s) B_{k-s-1}| d (attained by bang-bang inputs). :func:`peak_sums`
evaluates it for every step k of the period and every row c of C, one period of the past at
a time through the lifted monodromy, and stops when a proved bound on the rest is small
(used by :func:`ebvs_cert.certify.loop_models.discrete_peak_gain`).
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["peak_sums"]


@numba.njit(cache=True)
def peak_sums(A, B, d, C, tail_tol, max_periods):  # pragma: no cover - compiled
    """Worst-case sums over the past, per step k of the period and row c of C.

    sum_s |c^T Phi(k, k - s) B| d, period by period (w_P = c^T M_k^P, M_k = Phi(k, k - N)),
    until the bound on the rest, F_k ||w_P|| S_k, falls below tail_tol times the sum:
    F_k = sum_j,q ||G[k, j, :, q]|| d_q bounds one period's sum for a unit w, and
    S_k = sum_{q < Q} ||M_k^q||_F / (1 - ||M_k^Q||_F) bounds sum_q ||M_k^q|| once
    ||M_k^Q||_F <= 1/2 (inf when that is not reached). Returns (sums, rest bounds, the
    fewest periods summed).
    """
    N, n, _ = A.shape
    p = B.shape[2]
    D = C.shape[0]
    # G[k, j]: the response at step k to the input of step k - N + j (the last period before k)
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
    total = np.zeros((N, D))
    tail = np.zeros((N, D))
    periods = max_periods
    dw = np.empty(N * p)
    for j in range(N):
        dw[j * p:(j + 1) * p] = d
    for k in range(N):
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
                    total[k, c] += R[c]
                    tail[k, c] = F * math.sqrt(np.sum(W[c] ** 2)) * S
                    if tail[k, c] <= tail_tol * total[k, c] or it >= max_periods:
                        done[c] = True
                        periods = min(periods, it)
                    else:
                        all_done = False
            if all_done:
                break
    return total, tail, periods
