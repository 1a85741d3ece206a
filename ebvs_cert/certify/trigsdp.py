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
expressions (the SDP), so both sides use one product rule.
"""

from __future__ import annotations

import math
from functools import cache, lru_cache

import cvxpy as cp
import numpy as np

from .ltv import TrigMatrix

__all__ = [
    "basis_size",
    "product_rule",
    "TrigPoly",
    "gram_constraint",
    "gram_residual",
    "gram_lower_bound",
    "trig_of_matrix",
]


def basis_size(degree: int) -> int:
    return 2 * degree + 1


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
    """b_i(theta) b_j(theta) as a combination of basis functions: ((index, coef), ...)."""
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
    """Matrix trig polynomial with numeric or cvxpy coefficients, by basis index."""

    def __init__(self, coeffs: dict[int, object], shape: tuple[int, int]):
        self.coeffs = {k: v for k, v in coeffs.items()}
        self.shape = shape

    @property
    def degree(self) -> int:
        return max(((i + 1) // 2 for i in self.coeffs), default=0)

    @classmethod
    def from_trig_matrix(cls, M: TrigMatrix) -> TrigPoly:
        c = {0: M.c0}
        for k in range(1, M.degree + 1):
            c[2 * k - 1] = M.cos[k - 1]
            c[2 * k] = M.sin[k - 1]
        return cls(c, M.c0.shape)

    def T(self) -> TrigPoly:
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

    def scale(self, s) -> TrigPoly:
        return TrigPoly({k: s * v for k, v in self.coeffs.items()}, self.shape)

    def __matmul__(self, other: TrigPoly) -> TrigPoly:
        c: dict[int, object] = {}
        for i, a in self.coeffs.items():
            for j, b in other.coeffs.items():
                prod = a @ b
                for k, w in product_rule(i, j):
                    term = w * prod
                    c[k] = c[k] + term if k in c else term
        return TrigPoly(c, (self.shape[0], other.shape[1]))

    def derivative(self) -> TrigPoly:
        """d/dtheta."""
        c: dict[int, object] = {}
        for i, v in self.coeffs.items():
            kind, k = _key(i)
            if k == 0:
                continue
            if kind == "c":
                c[2 * k] = (-k) * v
            else:
                c[2 * k - 1] = k * v
        return TrigPoly(c, self.shape)

    def add_constant(self, M) -> TrigPoly:
        c = dict(self.coeffs)
        c[0] = c[0] + M if 0 in c else M
        return TrigPoly(c, self.shape)

    # numeric helpers -------------------------------------------------
    def value(self) -> TrigPoly:
        """Numeric copy (cvxpy expressions replaced by their values)."""
        return TrigPoly({k: np.asarray(getattr(v, "value", v), dtype=float)
                         for k, v in self.coeffs.items()}, self.shape)

    def to_trig_matrix(self) -> TrigMatrix:
        d = self.degree
        z = np.zeros(self.shape)
        c0 = np.asarray(self.coeffs.get(0, z), dtype=float)
        cos = np.stack([np.asarray(self.coeffs.get(2 * k - 1, z), dtype=float)
                        for k in range(1, d + 1)]) if d else np.zeros((0, *self.shape))
        sin = np.stack([np.asarray(self.coeffs.get(2 * k, z), dtype=float)
                        for k in range(1, d + 1)]) if d else np.zeros((0, *self.shape))
        return TrigMatrix(c0, cos, sin)


def trig_of_matrix(M: TrigMatrix) -> TrigPoly:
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


def gram_constraint(L: TrigPoly, n: int) -> tuple[cp.Variable, list[cp.Constraint], int]:
    """Constraints proving L(theta) >= 0 for every theta; returns (X, constraints, m)."""
    m = math.ceil(L.degree / 2)
    maps, R = _gram_maps(m, n)
    X = cp.Variable((n * basis_size(m), n * basis_size(m)), PSD=True)
    cons = []
    zero = np.zeros((n, n))
    for q, W in maps.items():
        lhs = R.T @ cp.multiply(W, X) @ R
        cons.append(lhs == L.coeffs.get(q, zero))
    for q in L.coeffs:
        if q not in maps:  # cannot happen: degree of the Gram covers L
            raise AssertionError("Gram basis too small")
    return X, cons, m


def gram_residual(L: TrigPoly, X: np.ndarray, m: int, n: int) -> float:
    """sum_q ||L_q - (phi^T X phi)_q||_2: a bound on sup_theta ||L - phi^T X phi||."""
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
    """
    Xs = 0.5 * (X + X.T)
    return (1 + m) * float(np.linalg.eigvalsh(Xs)[0]) - gram_residual(L, Xs, m, n)
