"""Compiled worst-case sums of a periodic discrete-time system under bounded inputs.

For z_{k+1} = A_k z_k + B_k e_k with |e_k,i| <= d_i, the largest |c^T z_k| over all inputs
is sum_s |c^T Phi(k, k - s) B_{k-s-1}| d (attained by bang-bang inputs). :func:`peak_sums`
evaluates it for every step k of the period and every row c of C, one period of the past at
a time through the lifted monodromy, and stops when a proved bound on the rest is small
(used by :func:`ebvs_cert.certify.loop_models.discrete_peak_gain`).

The steps are independent: the compiled kernels (C, :file:`kernels.c`; a ctypes call releases
the GIL) are shared out among threads, one per available core.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ..ckernels import address
from ..executor import default_workers
from .kernels import library

__all__ = ["peak_sums"]


def _responses(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """G[k, j]: the response at step k to the input of step k - N + j (the last period before k)."""
    N, n, _ = A.shape
    p = B.shape[2]
    G = np.empty((N, N, n, p))
    work = np.empty(3 * n * n)
    library().ebvs_responses(address(A, "A", np.float64, N * n * n), address(B, "B", np.float64, N * n * p), N, n, p,
                             int(G.ctypes.data), int(work.ctypes.data))
    return G


def _peak_rows(A: np.ndarray, G: np.ndarray, d: np.ndarray, C: np.ndarray, tail_tol: float, max_periods: int,
               k0: int, k1: int) -> tuple[np.ndarray, np.ndarray, int]:
    """The sums, rest bounds and fewest periods of the steps k0 <= k < k1 (see :func:`peak_sums`)."""
    N, n, _ = A.shape
    p = G.shape[3]
    D = C.shape[0]
    total = np.zeros((k1 - k0, D))
    tail = np.zeros((k1 - k0, D))
    work = np.empty(3 * n * n + (n + 1) * N * p + 2 * D * (n + 1))
    periods = library().ebvs_peak_rows(
        address(A, "A", np.float64, N * n * n), address(G, "G", np.float64, N * N * n * p),
        address(d, "d", np.float64, p), address(C, "C", np.float64, D * n), N, n, p, D, float(tail_tol),
        int(max_periods), int(k0), int(k1), int(total.ctypes.data), int(tail.ctypes.data), int(work.ctypes.data))
    return total, tail, int(periods)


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
    A, B, d, C = (np.ascontiguousarray(x, dtype=float) for x in (A, B, d, C))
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
