"""Two bounds the proofs over cells of phases need: a periodic Green's function and a spectral radius.

:class:`Preconditioner` holds, for a period of window matrices A_k, an entrywise bound Gamma
>= |G| of the periodic Green's function (the solution operator of e_{k+1} = A_k e_k + g_k,
periodic: e_k = sum_j G(k, j) g_j) and a bound kappa on every transition norm
||Phi(k, j)||_2, both for the exact products of the given floats (the float products'
rounding bounded from the products of |A_k|, the inverse of I - M from its residual).

:func:`monodromy_bound` bounds the spectral radius of every matrix M0 + delta M1 + E
(0 <= delta <= h, ||E||_2 <= R) at once: in the basis of M0's dominant eigenvector,
rho(M) <= ||K^p||^{1/p} with K the matrix in that basis, and the part of K^p affine in delta
has a convex norm, largest at delta = 0 or delta = h.

Examples
--------
>>> M0 = np.array([[0.5, 10.0], [0.0, 0.1]])
>>> b, c = monodromy_bound(M0, np.zeros((2, 2)), 0.0, 0.0, 0.0)
>>> bool(0.5 <= b < 0.5001)      # ||M0|| is about 10: the eigenvector basis sees 0.5
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Preconditioner", "monodromy_bound", "EPS"]

EPS = float(np.finfo(float).eps)
#: Above this condition number of the dominant eigenvector basis no bound is tried.
MAX_BASIS_COND = 1e8
#: The powers p of rho(M) <= ||K^p||^{1/p} tried.
POWERS = 4


def _gamma_n(n: int) -> float:
    return n * EPS / (1 - n * EPS)


@dataclass(frozen=True)
class Preconditioner:
    """The periodic Green's function of a period of matrices, bounded entrywise, and its transitions."""

    A: np.ndarray
    """(N, n, n) the matrices."""
    gamma: np.ndarray
    """(N n, N n) Gamma >= |G(k, j)| entrywise, block (k, j) at rows k n.., columns j n.."""
    kappa: float
    """>= ||Phi(k, j)||_2 for every 0 <= j <= k <= N (Phi(N, 0) = M included)."""

    @classmethod
    def of(cls, A: np.ndarray) -> Preconditioner:
        """The preconditioner of the matrices A.

        Parameters
        ----------
        A : numpy.ndarray
            (N, n, n).

        Returns
        -------
        Preconditioner

        Raises
        ------
        ArithmeticError
            When I - M is singular to working accuracy (a multiplier at 1).
        """
        A = np.ascontiguousarray(A, dtype=float)
        N, n, _ = A.shape
        eye = np.eye(n)
        U = np.empty((N + 1, n, n))
        U[0] = eye
        V = np.empty((N, n, n))
        V[N - 1] = eye
        S = np.zeros((N, N, n, n))  # S[k, j] = Phi(k, j + 1), j < k
        absA = np.abs(A)
        big = 1.0                   # the largest entry of any product of |A_k| (rounding bound)
        fwd, bwd = eye, eye
        for k in range(N):
            U[k + 1] = A[k] @ U[k]
            fwd = absA[k] @ fwd
            bwd = bwd @ absA[N - 1 - k]
            big = max(big, float(fwd.max()), float(bwd.max()))
        for j in range(N - 2, -1, -1):
            V[j] = V[j + 1] @ A[j + 1]
        for k in range(1, N):
            if k > 1:
                S[k, :k - 1] = A[k - 1] @ S[k - 1, :k - 1]
            S[k, k - 1] = eye
        big = max(big, _all_pairs_abs_max(absA))
        e_prod = 1.01 * N * _gamma_n(n) * big * n  # ||fl(product) - product||_2 for any product
        M = U[N]
        X = np.linalg.inv(eye - M)
        theta = (float(np.linalg.norm(eye - X @ (eye - M), "fro")) + float(np.linalg.norm(X, 2)) * e_prod
                 + 4 * n * EPS * float(np.linalg.norm(X, "fro")) * (1 + float(np.linalg.norm(M, "fro"))))
        if not theta < 0.5:
            raise ArithmeticError(f"I - M is singular to working accuracy (residual {theta:.3g})")
        # computed norms, rounded up (their own floating-point error is a few n EPS relative)
        up = 1 + 16 * n * EPS
        nX = float(np.linalg.norm(X, 2)) * up
        e_X = nX * theta / (1 - theta)
        nU = float(np.linalg.norm(U, axis=(1, 2), ord=2).max()) * up
        nV = float(np.linalg.norm(V, axis=(1, 2), ord=2).max()) * up
        UXV = (U[:N] @ X).reshape(N * n, n) @ V.transpose(1, 0, 2).reshape(n, N * n)
        gamma = np.abs(S.transpose(0, 2, 1, 3).reshape(N * n, N * n) + UXV)
        # the last products' rounding: gamma times |U||X||V| (not |U X V|: cancellation)
        absUXV = (np.abs(U[:N]) @ np.abs(X)).reshape(N * n, n) @ np.abs(V).transpose(1, 0, 2).reshape(n, N * n)
        sigma = (e_prod * (1 + (nX + e_X) * (nV + e_prod) + nU * (nX + e_X)) + (nU + e_prod) * e_X * (nV + e_prod)
                 + 4 * n * n * EPS * float(absUXV.max()))
        gamma += sigma
        kappa = float(max(np.linalg.norm(S, axis=(2, 3)).max() * up, nU, nV, 1.0)) + e_prod
        return cls(A, gamma, kappa)

    def apply(self, v: np.ndarray) -> np.ndarray:
        """Gamma v for nonnegative v, rounded up.

        Parameters
        ----------
        v : numpy.ndarray
            (P, N, n) nonnegative.

        Returns
        -------
        numpy.ndarray
            (P, N, n).
        """
        P = v.shape[0]
        out = (self.gamma @ v.reshape(P, -1).T).T
        return (out * (1.0 + 2 * self.gamma.shape[1] * EPS) + 1e-300).reshape(v.shape)

    def kappa_of(self, A: np.ndarray) -> np.ndarray:
        """Bounds on every transition norm of other periods of matrices (the perturbation series
        from this one's): kappa / (1 - kappa sum_k ||A_k - A_pre,k||), inf where that fails.

        Parameters
        ----------
        A : numpy.ndarray
            (P, N, n, n).

        Returns
        -------
        numpy.ndarray
            (P,).
        """
        d = np.linalg.norm(A - self.A, axis=(2, 3)).sum(axis=1) * (1 + 4 * A.shape[1] * EPS)
        s = self.kappa * d
        with np.errstate(divide="ignore"):
            return np.where(s < 0.5, self.kappa / (1 - s), np.inf)


def _all_pairs_abs_max(absA: np.ndarray) -> float:
    """The largest entry of |A_{k-1}| ... |A_j| over all 0 <= j < k <= N (batched over j)."""
    N, n, _ = absA.shape
    acc = np.broadcast_to(np.eye(n), (N, n, n)).copy()  # acc[j] = |A_{k-1}| ... |A_j| for the current k
    big = 1.0
    for k in range(1, N + 1):
        acc[:k] = absA[k - 1] @ acc[:k]
        big = max(big, float(acc[:k].max()))
        if k < N:
            acc[k] = np.eye(n)
    return big


def _dominant_basis(M0: np.ndarray) -> np.ndarray | None:
    """Z = [v, Q]: v the right eigenvector of the dominant eigenvalue (real, simple), Q an
    orthonormal basis of the kernel of its left eigenvector: Z^{-1} M0 Z = diag(lambda_1, B)."""
    n = len(M0)
    w_r, Vr = np.linalg.eig(M0)
    i = int(np.argmax(np.abs(w_r)))
    lam = w_r[i]
    if abs(lam.imag) > 1e-12 * max(abs(lam), 1e-300) or np.sum(np.abs(w_r) >= abs(lam) * (1 - 1e-9)) > 1:
        return None  # a complex or repeated dominant eigenvalue: no real rank-one split
    v = Vr[:, i].real
    w_l, Vl = np.linalg.eig(M0.T)
    w = Vl[:, int(np.argmin(np.abs(w_l - lam)))].real
    if n == 1:
        return v[:, None]
    _, _, vt = np.linalg.svd(w[None, :])  # the kernel of w^T: its last n - 1 right singular vectors
    return np.column_stack([v / np.linalg.norm(v), vt[1:].T])


def monodromy_bound(M0: np.ndarray, M1: np.ndarray, h: float, R: float, nM1: float,
                    powers: int | None = None) -> tuple[float, float] | str:
    """A bound b >= rho(M) for every M = M0 + delta M1 + E, 0 <= delta <= h, ||E||_2 <= R; and c
    with ||M^q||_2 <= c b^q for every q >= 0.

    Parameters
    ----------
    M0, M1 : numpy.ndarray
        (n, n) the exact matrices (floats).
    h : float
        The largest delta.
    R : float
        The bound on ||E||_2.
    nM1 : float
        A bound on ||M1||_2.
    powers : int, optional
        The largest p tried (default :data:`POWERS`). With p = 1 the bound is a norm,
        ||Y M Y^{-1}||_2 <= b for every M of the set, so it also bounds every product of them
        (b^q): what a period map that may differ from period to period needs.

    Returns
    -------
    tuple of float, or str
        (b, c), or why no bound was found.
    """
    n = len(M0)
    Z = _dominant_basis(M0)
    if Z is None:
        return "the monodromy's dominant eigenvalue is complex or repeated"
    if not np.all(np.isfinite(Z)) or np.linalg.cond(Z) > MAX_BASIS_COND:
        return "the monodromy's dominant eigenvector basis is too ill-conditioned"
    Y = np.linalg.inv(Z)
    th = float(np.linalg.norm(np.eye(n) - Y @ Z, "fro")) + 4 * n * EPS * float(
        np.linalg.norm(np.abs(Y) @ np.abs(Z), "fro"))
    if not th < 0.5:
        return "the eigenvector basis is not invertible to working accuracy"
    up = 1 + 16 * n * EPS  # computed norms, rounded up
    nY, nZ = float(np.linalg.norm(Y, 2)) * up, float(np.linalg.norm(Z, 2)) * up
    nZe = nZ / (1 - th)                                 # ||Y^{-1}||, Y^{-1} = Z (Y Z)^{-1}
    nM = float(np.linalg.norm(M0, 2)) * (1 + 4 * n * EPS) + h * nM1 + R
    d = nY * R * nZe + nY * nM * nZ * th / (1 - th)    # ||K - Y (M0 + delta M1) Z||_2
    L0, L1 = Y @ M0 @ Z, Y @ M1 @ Z
    err0 = 8 * n * EPS * float(np.linalg.norm(np.abs(Y) @ np.abs(M0) @ np.abs(Z), "fro"))
    err1 = 8 * n * EPS * float(np.linalg.norm(np.abs(Y) @ np.abs(M1) @ np.abs(Z), "fro"))
    l0 = float(np.linalg.norm(L0, 2)) * up + err0
    l1 = float(np.linalg.norm(L1, 2)) * up + err1
    ell = l0 + h * l1
    best: tuple[float, float] | None = None
    Lp = [np.eye(n)]
    top = POWERS if powers is None else max(1, min(int(powers), POWERS))
    for _ in range(top):
        Lp.append(Lp[-1] @ L0)
    for p in range(1, top + 1):
        first = sum(Lp[i] @ L1 @ Lp[p - 1 - i] for i in range(p))
        ends = [float(np.linalg.norm(Lp[p] + dl * first, 2)) for dl in (0.0, h)]
        # the rounding of the products L0^p, L0^i L1 L0^j (and of L0, L1 themselves) against ell^p
        rnd = (16 * p * n * EPS + p * (err0 + h * err1) / max(ell, 1e-300)) * ell ** p
        lin = max(ends) * (1 + 8 * n * EPS) + rnd
        second = ell ** p - l0 ** p - p * l0 ** (p - 1) * h * l1  # the delta^2.. terms of (L0 + delta L1)^p
        pert = (ell + d) ** p - ell ** p                            # the terms with E
        b = ((lin + max(second, 0.0) + pert) * (1 + 4 * EPS)) ** (1.0 / p) * (1 + 4 * EPS)
        if not math.isfinite(b):
            continue
        transient = nZe * nY * max(1.0, (ell + d) / b) ** (p - 1)
        if best is None or b < best[0]:
            best = (b, transient)
    if best is None:
        return "the monodromy's bound is not finite"
    return best
