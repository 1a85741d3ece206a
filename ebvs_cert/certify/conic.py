"""Gram SDPs handed to clarabel directly: one affine equality, PSD Gram blocks, free variables.

The periodic Lyapunov SDP is already one sparse affine equality in the Gram matrices and the
coefficients of P (see :class:`~ebvs_cert.certify.lyapunov.PeriodicLyapunovProblem`). cvxpy's
compilation of such a problem cost about as much as clarabel's solve of it (70 ms against
80 ms for a 4-state system at degree 2), and a new system means a new compilation. Here the
conic form is written out once: the variables are z = [svec X_1, ..., svec X_K, w], the
equality is ``sum_k G_k vec(X_k) + F w = c`` and each X_k is PSD, with clarabel's
convention for the PSD triangle (upper triangle by columns, off-diagonal entries scaled by
sqrt 2). Nothing is certified on this module's word: the callers verify the returned
matrices independently.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import clarabel
import cvxpy as cp
import numpy as np
import scipy.sparse as sps

from .certificate import solve_status

__all__ = ["GramSDP", "GramSolution", "svec_map", "smat", "CLARABEL_STATUS", "BACKENDS"]

#: The routes to clarabel: the conic form written out, or stated in cvxpy and compiled by it.
BACKENDS = ("clarabel", "cvxpy")

#: clarabel's status -> the status text the certificates report (cvxpy's names, so that a
#: status reads the same whichever route solved).
CLARABEL_STATUS = {
    "Solved": "optimal",
    "AlmostSolved": "optimal_inaccurate",
    "PrimalInfeasible": "infeasible",
    "AlmostPrimalInfeasible": "infeasible_inaccurate",
    "DualInfeasible": "unbounded",
    "AlmostDualInfeasible": "unbounded_inaccurate",
    "MaxIterations": "user_limit: iteration limit reached",
    "MaxTime": "user_limit: time limit reached",
}


@lru_cache(maxsize=64)
def svec_map(side: int) -> Any:
    """Sparse D with vec(X) = D @ svec(X), X symmetric (side, side), vec column-major.

    svec is clarabel's PSD triangle: the upper triangle by columns (entry (i, j), i <= j, at
    j (j + 1) / 2 + i), off-diagonal entries times sqrt 2.

    Parameters
    ----------
    side : int
        The matrix side.

    Returns
    -------
    scipy.sparse.csr_matrix
        Shape (side**2, side (side + 1) / 2).
    """
    j, i = np.divmod(np.arange(side * side), side)  # vec index i + j side
    lo, hi = np.minimum(i, j), np.maximum(i, j)
    cols = hi * (hi + 1) // 2 + lo
    vals = np.where(i == j, 1.0, 1.0 / math.sqrt(2.0))
    return sps.csr_matrix((vals, (np.arange(side * side), cols)), shape=(side * side, side * (side + 1) // 2))


def smat(s: np.ndarray, side: int) -> np.ndarray:
    """The symmetric matrix of a clarabel svec (the inverse of svec).

    Parameters
    ----------
    s : numpy.ndarray
        side (side + 1) / 2 values.
    side : int
        The matrix side.

    Returns
    -------
    numpy.ndarray
        (side, side).
    """
    return np.asarray(svec_map(side) @ np.asarray(s, dtype=float)).reshape((side, side), order="F")


@dataclass(frozen=True)
class GramSolution:
    """One solve of a :class:`GramSDP`.

    Attributes
    ----------
    status : str
        "optimal", "infeasible", "optimal_inaccurate", ..., or "solver_error: ...".
    grams : tuple of numpy.ndarray
        The Gram matrices X_k (empty unless a point came back).
    free : numpy.ndarray or None
        The free variables w.
    iterations : int
        clarabel's interior-point iterations.
    seconds : float
        Set-up and solve time [s].
    """

    status: str
    grams: tuple[np.ndarray, ...]
    free: np.ndarray | None
    iterations: int
    seconds: float


class GramSDP:
    """min q . w  subject to  sum_k G_k vec(X_k) + (F0 + alpha F1) w = c,  X_k PSD.

    Set up once; each :meth:`solve` gives the scalar alpha (a rate), so that one set-up
    serves a whole rate search. ``backend="clarabel"`` writes the conic form out and hands
    it to clarabel; ``backend="cvxpy"`` states the same program in cvxpy (alpha a DPP
    Parameter) and lets cvxpy compile it for clarabel: the reference the direct form is
    tested against, and about twice as slow on a new problem.

    Parameters
    ----------
    sides : sequence of int
        The sides of X_1, ..., X_K.
    G : scipy.sparse matrix
        Shape (rows, sum side_k**2): the equality's action on [vec X_1, ..., vec X_K].
    F0, F1 : scipy.sparse matrix
        Shape (rows, len(q)): its action on w, at alpha = 0 and per unit alpha.
    c : numpy.ndarray
        The right-hand side, shape (rows,).
    q : numpy.ndarray
        The objective on w.
    settings : dict, optional
        clarabel settings (attribute name -> value).
    backend : {"clarabel", "cvxpy"}
        The route to clarabel.

    Raises
    ------
    ValueError
        If ``backend`` is neither.
    """

    def __init__(self, sides: Sequence[int], G: Any, F0: Any, F1: Any, c: np.ndarray, q: np.ndarray,
                 settings: dict[str, Any] | None = None, backend: str = "clarabel") -> None:
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        self.backend = backend
        self.sides = tuple(int(s) for s in sides)
        self.q = np.asarray(q, dtype=float).ravel()
        self.c = np.asarray(c, dtype=float).ravel()
        self.F0, self.F1 = sps.csc_matrix(F0), sps.csc_matrix(F1)
        self.settings = dict(settings or {})
        D = sps.block_diag([svec_map(s) for s in self.sides], format="csr")
        self.n_svec = D.shape[1]
        self.rows = G.shape[0]
        self._offsets = np.cumsum([0] + [s * (s + 1) // 2 for s in self.sides])
        if backend == "clarabel":
            self._G_svec = sps.csc_matrix(G @ D)
            self._psd_rows = sps.hstack([-sps.identity(self.n_svec, format="csc"),
                                         sps.csc_matrix((self.n_svec, len(self.q)))], format="csc")
        else:
            self._alpha = cp.Parameter(name="alpha")
            self._X = [cp.Variable((s, s), PSD=True) for s in self.sides]
            self._w = cp.Variable(len(self.q))
            x = cp.hstack([cp.vec(X, order="F") for X in self._X])
            con = G @ x + self.F0 @ self._w + self._alpha * (self.F1 @ self._w) == self.c
            self._problem = cp.Problem(cp.Minimize(self.q @ self._w), [con])

    def solve(self, alpha: float) -> GramSolution:
        """Solve at ``alpha``.

        Parameters
        ----------
        alpha : float
            The scalar in F0 + alpha F1.

        Returns
        -------
        GramSolution
            The status and, when the solver returned a point, the Gram matrices and w.
        """
        t0 = time.perf_counter()
        if self.backend == "cvxpy":
            return self._solve_cvxpy(float(alpha), t0)
        A = sps.vstack([sps.hstack([self._G_svec, self.F0 + float(alpha) * self.F1]), self._psd_rows],
                       format="csc")
        b = np.concatenate([self.c, np.zeros(self.n_svec)])
        q = np.concatenate([np.zeros(self.n_svec), self.q])
        cones = [clarabel.ZeroConeT(self.rows)] + [clarabel.PSDTriangleConeT(s) for s in self.sides]
        st = clarabel.DefaultSettings()
        st.verbose = False
        for key, value in self.settings.items():
            setattr(st, key, value)
        nz = A.shape[1]
        try:
            sol = clarabel.DefaultSolver(sps.csc_matrix((nz, nz)), q, A, b, cones, st).solve()
        except Exception as exc:  # clarabel raises plain exceptions on bad data
            return GramSolution(f"solver_error: {exc}", (), None, 0, time.perf_counter() - t0)
        name = str(sol.status)
        status = CLARABEL_STATUS.get(name, f"solver_error: clarabel stopped with {name}")
        if not status.startswith("optimal"):
            return GramSolution(status, (), None, int(sol.iterations), time.perf_counter() - t0)
        z = np.asarray(sol.x, dtype=float)
        o = self._offsets
        grams = tuple(smat(z[a:b_], s) for a, b_, s in zip(o[:-1], o[1:], self.sides))
        return GramSolution(status, grams, z[self.n_svec:], int(sol.iterations), time.perf_counter() - t0)

    def _solve_cvxpy(self, alpha: float, t0: float) -> GramSolution:
        self._alpha.value = alpha
        status = solve_status(self._problem, self.settings)
        stats = self._problem.solver_stats
        its = int(stats.num_iters) if stats is not None and stats.num_iters is not None else 0
        if not status.startswith("optimal") or self._w.value is None:
            return GramSolution(status, (), None, its, time.perf_counter() - t0)
        grams = tuple(np.asarray(X.value, dtype=float) for X in self._X)
        return GramSolution(status, grams, np.asarray(self._w.value, dtype=float), its, time.perf_counter() - t0)
