"""Matrix trigonometric polynomials and the exact "nonnegative for every theta" constraint.

A real symmetric matrix trigonometric polynomial of degree D,
L(theta) = L_0 + sum_k (L_ck cos k theta + L_sk sin k theta), is positive
semidefinite for every theta if and only if

    L(theta) = phi(theta)^T X phi(theta),   X >= 0,

with phi = [1, cos theta, sin theta, ..., cos m theta, sin m theta] (x) I_n and
m = ceil(D / 2). (Matrix Fejer-Riesz gives L = H^H H with H of degree D;
e^{-i m theta} H has frequencies in [-m, m], and its real and imaginary parts
give X = C_R^T C_R + C_I^T C_I; see B. Dumitrescu, *Positive Trigonometric
Polynomials and Signal Processing Applications*, ch. 3.) Matching coefficients
of phi^T X phi with those of L is a set of linear equalities in X: the
trace parameterisation in a real basis.

Coefficients are stored by basis index: 0 -> 1, 2k-1 -> cos k theta,
2k -> sin k theta. The same code serves numpy arrays (verification) and cvxpy
expressions (the SDP), so both sides use one product rule. For the SDP the
coefficient equalities are one vectorised constraint with a sparse constant
matrix (:func:`gram_operator` acting on vec(X)) rather than one small
expression per coefficient: cvxpy compiles that several times faster.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from functools import cache, lru_cache
from typing import Any

import cvxpy as cp
import numpy as np

from ..exceptions import ConfigError
from .fourier import TrigMatrix

__all__ = [
    "basis_size",
    "product_rule",
    "TrigPoly",
    "gram_constraint",
    "gram_operator",
    "gram_terms",
    "sym_index",
    "gram_residual",
    "gram_lower_bound",
    "trig_of_matrix",
    "gram_side",
    "sdp_cost",
    "check_sdp_size",
    "MAX_SDP_COST",
]

#: Largest :func:`sdp_cost` an SDP may have. Clarabel factors one dense block of
#: svec(side)^2 entries per Gram matrix, so this bounds memory and time. Measured on
#: the 2-core build machine (shared), one solve of the rate SDP (compilation included):
#: 2 states (the paper's orbit), degree 4 0.3 s, 8 2.5 s, 12 5 s, 16 8 s, 20 19 s,
#: 24 53 s (cost 5.5e6); 4 states, degree 4 1.2 s, 8 30 s (3.7e6), 10 67 s (7.7e6);
#: degree 100 on 2 states (cost 1.4e9, about 11 GB of dense blocks) ran the machine out
#: of 24 GB. The cap keeps one solve under about a minute: degree <= 24 for 2 states,
#: <= 8 for 4.
MAX_SDP_COST = 6_000_000


def basis_size(degree: int) -> int:
    """Number of real basis functions 1, cos k theta, sin k theta up to ``degree``.

    Parameters
    ----------
    degree : int
        Highest harmonic.

    Returns
    -------
    int
        2 degree + 1.
    """
    return 2 * degree + 1


def gram_side(degree: int, n: int) -> int:
    """Side of the Gram matrix X proving an (n, n) polynomial of ``degree`` nonnegative.

    Parameters
    ----------
    degree : int
        Degree D of the polynomial L(theta).
    n : int
        Its size.

    Returns
    -------
    int
        n (2 ceil(D / 2) + 1).
    """
    return n * basis_size(math.ceil(degree / 2))


def sdp_cost(sides: Iterable[int], n: int) -> int:
    """Size estimate of an SDP from the sides of its Gram matrices.

    Parameters
    ----------
    sides : iterable of int
        The side of each PSD Gram matrix.
    n : int
        The state dimension.

    Returns
    -------
    int
        (n / 2) sum of svec(side)^2, svec(side) = side (side + 1) / 2: the entries of the
        dense blocks an interior-point solver factors (memory), weighted by n / 2 because the
        time per entry grows with the state dimension (measured; see :data:`MAX_SDP_COST`).
    """
    return n * sum((s * (s + 1) // 2) ** 2 for s in sides) // 2


def check_sdp_size(sides: Iterable[int], n: int, what: str) -> None:
    """Refuse an SDP too large to solve here, before any cvxpy object is built.

    Parameters
    ----------
    sides : iterable of int
        The side of each Gram matrix (see :func:`gram_side`).
    n : int
        The state dimension.
    what : str
        The problem in words (degree, states), for the message.

    Raises
    ------
    ConfigError
        If :func:`sdp_cost` exceeds :data:`MAX_SDP_COST`.
    """
    sides = list(sides)
    cost = sdp_cost(sides, n)
    if cost > MAX_SDP_COST:
        raise ConfigError(
            f"{what} is too large: Gram matrices of side {max(sides)} give an SDP of size "
            f"{cost:.2g} (limit {MAX_SDP_COST:.2g}, about a minute per solve; memory and time grow "
            f"with the square of svec(side), and degree 100 on 2 states needs over 24 GB); lower the "
            f"degree (degree 4 certifies the paper's setup at 0.99 of the Floquet rate)"
        )


def _key(i: int) -> tuple[str, int]:
    if i == 0:
        return ("c", 0)
    k = (i + 1) // 2
    return ("c", k) if i % 2 == 1 else ("s", k)


def _index(kind: str, k: int) -> int | None:
    if k == 0:
        return 0 if kind == "c" else None
    return 2 * k - 1 if kind == "c" else 2 * k


@cache
def product_rule(i: int, j: int) -> tuple[tuple[int, float], ...]:
    """b_i(theta) b_j(theta) as a combination of basis functions.

    Parameters
    ----------
    i, j : int
        Basis indices (0 -> 1, 2k-1 -> cos k theta, 2k -> sin k theta).

    Returns
    -------
    tuple of (int, float)
        ((index, coefficient), ...).
    """
    (ti, a), (tj, b) = _key(i), _key(j)
    out: dict[int, float] = {}

    def add(kind: str, k: int, c: float) -> None:
        if kind == "s" and k < 0:
            k, c = -k, -c
        k = abs(k)
        idx = _index(kind, k)
        if idx is not None:
            out[idx] = out.get(idx, 0.0) + c

    if ti == "c" and tj == "c":
        add("c", a - b, 0.5)
        add("c", a + b, 0.5)
    elif ti == "s" and tj == "s":
        add("c", a - b, 0.5)
        add("c", a + b, -0.5)
    elif ti == "s" and tj == "c":
        add("s", a + b, 0.5)
        add("s", a - b, 0.5)
    else:  # cos a * sin b
        add("s", a + b, 0.5)
        add("s", a - b, -0.5)
    return tuple((k, v) for k, v in out.items() if v != 0.0)


class TrigPoly:
    """Matrix trig polynomial with numeric or cvxpy coefficients, by basis index.

    Parameters
    ----------
    coeffs : mapping of int to array or cvxpy expression
        Coefficient of each basis function (0 -> 1, 2k-1 -> cos k theta, 2k -> sin k theta).
    shape : tuple of int
        (rows, columns) of every coefficient.
    """

    def __init__(self, coeffs: Mapping[int, Any], shape: tuple[int, ...]) -> None:
        self.coeffs: dict[int, Any] = dict(coeffs)
        self.shape: tuple[int, ...] = tuple(shape)

    @property
    def degree(self) -> int:
        """The highest harmonic present."""
        return max(((i + 1) // 2 for i in self.coeffs), default=0)

    @classmethod
    def from_trig_matrix(cls, M: TrigMatrix) -> TrigPoly:
        """The same polynomial from a :class:`~ebvs_cert.certify.ltv.TrigMatrix`.

        Parameters
        ----------
        M : TrigMatrix
            Numeric coefficients.

        Returns
        -------
        TrigPoly
            Coefficients by basis index.
        """
        c: dict[int, Any] = {0: M.c0}
        for k in range(1, M.degree + 1):
            c[2 * k - 1] = M.cos[k - 1]
            c[2 * k] = M.sin[k - 1]
        return cls(c, M.c0.shape)

    def T(self) -> TrigPoly:
        """The transpose M(theta)^T.

        Returns
        -------
        TrigPoly
            Every coefficient transposed.
        """
        return TrigPoly({k: v.T for k, v in self.coeffs.items()}, self.shape[::-1])

    def __add__(self, other: TrigPoly) -> TrigPoly:
        c = dict(self.coeffs)
        for k, v in other.coeffs.items():
            c[k] = c[k] + v if k in c else v
        return TrigPoly(c, self.shape)

    def __neg__(self) -> TrigPoly:
        return TrigPoly({k: -v for k, v in self.coeffs.items()}, self.shape)

    def __sub__(self, other: TrigPoly) -> TrigPoly:
        return self + (-other)

    def scale(self, s: Any) -> TrigPoly:
        """s M(theta).

        Parameters
        ----------
        s : float or cvxpy expression
            A scalar.

        Returns
        -------
        TrigPoly
            The scaled polynomial.
        """
        return TrigPoly({k: s * v for k, v in self.coeffs.items()}, self.shape)

    def __matmul__(self, other: TrigPoly) -> TrigPoly:
        c: dict[int, Any] = {}
        for i, a in self.coeffs.items():
            for j, b in other.coeffs.items():
                prod = a @ b
                for k, w in product_rule(i, j):
                    term = w * prod
                    c[k] = c[k] + term if k in c else term
        return TrigPoly(c, (self.shape[0], other.shape[1]))

    def derivative(self) -> TrigPoly:
        """d/dtheta.

        Returns
        -------
        TrigPoly
            The derivative in theta.
        """
        c: dict[int, Any] = {}
        for i, v in self.coeffs.items():
            kind, k = _key(i)
            if k == 0:
                continue
            if kind == "c":
                c[2 * k] = (-k) * v
            else:
                c[2 * k - 1] = k * v
        return TrigPoly(c, self.shape)

    def add_constant(self, M: Any) -> TrigPoly:
        """M(theta) + M.

        Parameters
        ----------
        M : array or cvxpy expression
            A constant matrix of the polynomial's shape.

        Returns
        -------
        TrigPoly
            The sum.
        """
        c = dict(self.coeffs)
        c[0] = c[0] + M if 0 in c else M
        return TrigPoly(c, self.shape)

    # numeric helpers -------------------------------------------------
    def value(self) -> TrigPoly:
        """Numeric copy (cvxpy expressions replaced by their values).

        Returns
        -------
        TrigPoly
            Coefficients as float arrays.
        """
        return TrigPoly({k: np.asarray(getattr(v, "value", v), dtype=float)
                         for k, v in self.coeffs.items()}, self.shape)

    def to_trig_matrix(self) -> TrigMatrix:
        """The numeric polynomial as a :class:`~ebvs_cert.certify.ltv.TrigMatrix`.

        Returns
        -------
        TrigMatrix
            (c0, cos, sin) arrays.
        """
        d = self.degree
        z = np.zeros(self.shape)
        c0 = np.asarray(self.coeffs.get(0, z), dtype=float)
        cos = np.stack([np.asarray(self.coeffs.get(2 * k - 1, z), dtype=float)
                        for k in range(1, d + 1)]) if d else np.zeros((0, *self.shape))
        sin = np.stack([np.asarray(self.coeffs.get(2 * k, z), dtype=float)
                        for k in range(1, d + 1)]) if d else np.zeros((0, *self.shape))
        return TrigMatrix(c0, cos, sin)


def trig_of_matrix(M: TrigMatrix) -> TrigPoly:
    """Same as :meth:`TrigPoly.from_trig_matrix`.

    Parameters
    ----------
    M : TrigMatrix
        Numeric coefficients.

    Returns
    -------
    TrigPoly
        Coefficients by basis index.
    """
    return TrigPoly.from_trig_matrix(M)


@lru_cache(maxsize=64)
def _gram_maps(m: int, n: int) -> tuple[dict[int, np.ndarray], np.ndarray]:
    """For basis of degree m: {target index: kron(E_q, ones(n, n))} and the stacking R."""
    nb = basis_size(m)
    E: dict[int, np.ndarray] = {}
    for i in range(nb):
        for j in range(nb):
            for q, w in product_rule(i, j):
                E.setdefault(q, np.zeros((nb, nb)))[i, j] += w
    ones = np.ones((n, n))
    R = np.kron(np.ones((nb, 1)), np.eye(n))
    return {q: np.kron(e, ones) for q, e in E.items()}, R


def sym_index(n: int) -> np.ndarray:
    """Positions of the upper triangle (a <= b) of an (n, n) matrix in its column-major vec.

    Parameters
    ----------
    n : int
        The size.

    Returns
    -------
    numpy.ndarray
        n (n + 1) / 2 indices b n + a, column by column.
    """
    return np.array([b * n + a for b in range(n) for a in range(b + 1)], dtype=int)


def gram_terms(m: int) -> int:
    """Number of basis coefficients of phi^T X phi for a Gram basis of half-degree m.

    Parameters
    ----------
    m : int
        Half-degree of the Gram basis.

    Returns
    -------
    int
        4 m + 1 (harmonics 0 .. 2 m).
    """
    return basis_size(2 * m)


@lru_cache(maxsize=64)
def gram_operator(m: int, n: int, upper: bool = False) -> Any:
    """The coefficients of phi^T X phi as one sparse matrix acting on vec(X).

    Row q n^2 + b n + a of ``G @ vec(X)`` (column-major vec) is entry (a, b) of the coefficient
    of basis function q = 0 .. 4 m, the same sum R^T (kron(E_q, 1) * X) R that
    :func:`gram_residual` evaluates; with ``upper`` only the entries a <= b are kept
    (:func:`sym_index` within each q), which for symmetric X and L drops exact duplicates.

    Parameters
    ----------
    m : int
        Half-degree of the Gram basis.
    n : int
        Size of the polynomial.
    upper : bool
        Keep only the upper-triangle rows.

    Returns
    -------
    scipy.sparse.csr_matrix
        Shape (:func:`gram_terms` (m) r, side^2) with r = n^2, or n (n + 1) / 2 with ``upper``.
    """
    import scipy.sparse as sps

    nb = basis_size(m)
    side = n * nb
    rows_ab = sym_index(n) if upper else np.arange(n * n)
    a, b = rows_ab % n, rows_ab // n
    nr = len(rows_ab)
    rr, cc, vv = [], [], []
    for i in range(nb):
        for j in range(nb):
            for q, w in product_rule(i, j):
                rr.append(q * nr + np.arange(nr))
                cc.append((j * n + b) * side + (i * n + a))
                vv.append(np.full(nr, w))
    G = sps.coo_matrix((np.concatenate(vv), (np.concatenate(rr), np.concatenate(cc))),
                       shape=(gram_terms(m) * nr, side * side))
    return G.tocsr()


def gram_constraint(L: TrigPoly, n: int) -> tuple[cp.Variable, list[cp.Constraint], int]:
    """Constraints proving L(theta) >= 0 for every theta (matrix Fejer-Riesz).

    All coefficient equalities are one vectorised constraint ``G vec(X) == [vec(L_q)]_q`` with
    the sparse :func:`gram_operator` G.

    Parameters
    ----------
    L : TrigPoly
        (n, n) symmetric polynomial with cvxpy or numeric coefficients.
    n : int
        Its size.

    Returns
    -------
    tuple
        (X, constraints, m): the PSD Gram variable, the coefficient equalities and the
        half-degree m = ceil(D / 2).
    """
    m = math.ceil(L.degree / 2)
    nq = gram_terms(m)
    for q in L.coeffs:
        if not 0 <= q < nq:  # cannot happen: degree of the Gram covers L
            raise AssertionError("Gram basis too small")
    side = n * basis_size(m)
    X = cp.Variable((side, side), PSD=True)
    zero = np.zeros(n * n)
    pieces = [L.coeffs.get(q, zero) for q in range(nq)]
    if any(isinstance(v, cp.Expression) for v in pieces):
        rhs: Any = cp.hstack([cp.vec(v, order="F") if isinstance(v, cp.Expression)
                              else np.asarray(v, dtype=float).reshape(-1, order="F") for v in pieces])
    else:
        rhs = np.concatenate([np.asarray(v, dtype=float).reshape(-1, order="F") for v in pieces])
    G = gram_operator(m, n)
    return X, [G @ cp.vec(X, order="F") == rhs], m


def gram_residual(L: TrigPoly, X: np.ndarray, m: int, n: int) -> float:
    """sum_q ||L_q - (phi^T X phi)_q||_2: a bound on sup_theta ||L - phi^T X phi||.

    Parameters
    ----------
    L : TrigPoly
        Numeric polynomial.
    X : numpy.ndarray
        Gram matrix.
    m : int
        Half-degree of the Gram basis.
    n : int
        Size of L.

    Returns
    -------
    float
        The residual bound.
    """
    maps, R = _gram_maps(m, n)
    zero = np.zeros((n, n))
    res = 0.0
    keys = set(maps) | set(L.coeffs)
    for q in keys:
        G = R.T @ (maps[q] * X) @ R if q in maps else zero
        res += float(np.linalg.norm(np.asarray(L.coeffs.get(q, zero)) - G, 2))
    return res


def gram_lower_bound(L: TrigPoly, X: np.ndarray, m: int, n: int) -> float:
    """Proved lower bound on min_theta lambda_min(L(theta)) from a Gram matrix X.

    phi^T phi = (1 + m) I exactly, so phi^T X phi >= (1 + m) lambda_min(X) I, and
    the coefficient residual R = L - phi^T X phi has sup ||R|| <= sum_q ||R_q||.

    Parameters
    ----------
    L : TrigPoly
        Numeric polynomial.
    X : numpy.ndarray
        The solver's Gram matrix.
    m : int
        Half-degree of the Gram basis.
    n : int
        Size of L.

    Returns
    -------
    float
        (1 + m) lambda_min(X) - sum_q ||R_q||.
    """
    Xs = 0.5 * (X + X.T)
    return (1 + m) * float(np.linalg.eigvalsh(Xs)[0]) - gram_residual(L, Xs, m, n)
