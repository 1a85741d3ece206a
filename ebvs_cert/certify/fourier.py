"""Matrix trigonometric polynomials in theta = 2 pi t / T, and their exact extraction from sympy.

A periodic A(t) that is a trigonometric polynomial (the paper's linearisation of
law (8), Mathieu, random test systems) is kept as its Fourier coefficients: the
every-t SDP proofs of :mod:`ebvs_cert.certify.lyapunov` need them exactly.

Examples
--------
>>> import numpy as np
>>> M = TrigMatrix(np.eye(1), np.array([[[1.0]]]), np.zeros((1, 1, 1)))
>>> float(M(0.0)[0, 0]), M.degree
(2.0, 1)
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

__all__ = ["TrigMatrix", "trig_coefficients_symbolic", "trig_matrix_from_sympy"]


@dataclass(frozen=True)
class TrigMatrix:
    """Real matrix trigonometric polynomial M(theta) = C0 + sum_k (Cc[k] cos k theta + Cs[k] sin k theta).

    ``cos`` and ``sin`` have shape (d, r, c) for harmonics 1..d.

    Parameters
    ----------
    c0 : numpy.ndarray
        Constant term, shape (r, c).
    cos, sin : numpy.ndarray
        Coefficients of cos k theta and sin k theta, shape (d, r, c).
    """

    c0: np.ndarray
    cos: np.ndarray
    sin: np.ndarray

    @property
    def degree(self) -> int:
        """The highest harmonic d."""
        return int(self.cos.shape[0])

    def __call__(self, theta: Any) -> np.ndarray:
        """M(theta), shape (r, c) for a scalar theta, (len(theta), r, c) for an array."""
        if np.ndim(theta) == 0:  # the integrator's hot path: one time at a time
            if self.degree == 0:
                return self.c0
            th = float(theta)
            out = self.c0 + math.cos(th) * self.cos[0] + math.sin(th) * self.sin[0]
            for k in range(2, self.degree + 1):
                out += math.cos(k * th) * self.cos[k - 1] + math.sin(k * th) * self.sin[k - 1]
            return out
        tha = np.atleast_1d(np.asarray(theta, dtype=float))
        ks = np.arange(1, self.degree + 1)
        c = np.cos(np.multiply.outer(tha, ks))
        s = np.sin(np.multiply.outer(tha, ks))
        return self.c0 + np.einsum("tk,kij->tij", c, self.cos) + np.einsum("tk,kij->tij", s, self.sin)

    def to_dict(self) -> dict[str, Any]:
        """The coefficients as nested lists.

        Returns
        -------
        dict
            ``{"c0": ..., "cos": ..., "sin": ...}``; :meth:`from_dict` reads it back.
        """
        return {"c0": self.c0.tolist(), "cos": self.cos.tolist(), "sin": self.sin.tolist()}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> TrigMatrix:
        """Read back :meth:`to_dict`.

        Parameters
        ----------
        data : mapping
            As :meth:`to_dict` returns it.

        Returns
        -------
        TrigMatrix
            The same coefficients.
        """
        c0 = np.asarray(data["c0"], dtype=float)
        return cls(c0, np.asarray(data["cos"], dtype=float).reshape(-1, *c0.shape),
                   np.asarray(data["sin"], dtype=float).reshape(-1, *c0.shape))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, TrigMatrix):
            return NotImplemented
        return all(np.array_equal(a, b) for a, b in ((self.c0, other.c0), (self.cos, other.cos),
                                                     (self.sin, other.sin)))

    __hash__ = None  # type: ignore[assignment]  # arrays are not hashable

    def derivative_norm_bound(self) -> float:
        """Bound on sup_theta ||dM/dtheta||_2 from the coefficients.

        Returns
        -------
        float
            sum_k k (||Cc_k||_2 + ||Cs_k||_2).
        """
        k = np.arange(1, self.degree + 1)
        return float(sum(kk * (np.linalg.norm(a, 2) + np.linalg.norm(b, 2))
                         for kk, a, b in zip(k, self.cos, self.sin)))

    def sup_norm_bound(self) -> float:
        """Bound on sup_theta ||M(theta)||_2 from the coefficients.

        Returns
        -------
        float
            ||C0||_2 + sum_k (||Cc_k||_2 + ||Cs_k||_2).
        """
        return float(np.linalg.norm(self.c0, 2) + sum(
            np.linalg.norm(a, 2) + np.linalg.norm(b, 2) for a, b in zip(self.cos, self.sin)))


#: |k - round(k)| up to which a harmonic number read from floats is taken as the integer.
HARMONIC_TOL = 1e-9


def _harmonic(w: Any) -> int | None:
    """The integer k that ``w`` (a multiple of theta, or of I theta) stands for; None if none."""
    if w.is_number and w.is_integer:
        return int(w)
    try:
        r = complex(w)
    except TypeError:
        return None
    if abs(r.imag) > HARMONIC_TOL or abs(r.real - round(r.real)) > HARMONIC_TOL:
        return None
    return int(round(r.real))


def _add_coefficient(coeffs: dict[int, Any], k: int, c: Any, numeric: bool) -> bool:
    """coeffs[k] += c (as a complex number if ``numeric``); False if c is not a number then."""
    if numeric:
        try:
            c = complex(c)
        except TypeError:
            return False
    coeffs[k] = coeffs.get(k, 0) + c
    return True


def _exp_coefficients(term: sp.Expr, theta: sp.Symbol, coeffs: dict[int, Any], numeric: bool) -> bool:
    """Add the exp(i k theta) coefficients of one term, by rewriting it in exponentials (the
    general route); False if it is not a trigonometric polynomial."""
    e = sp.expand(sp.expand(term.rewrite(sp.exp)), power_exp=True)
    for part in sp.Add.make_args(e):
        if part == 0:
            continue
        c, rest = part.as_independent(theta, as_Add=False)
        if rest == 1:
            k: int | None = 0
        else:
            rest = sp.powsimp(rest, combine="exp")
            if not isinstance(rest, sp.exp):
                return False
            ratio = rest.args[0].as_coefficient(sp.I * theta)
            if ratio is None:
                ratio = sp.simplify(rest.args[0] / (sp.I * theta))
            k = _harmonic(ratio)
        if k is None or not _add_coefficient(coeffs, k, c, numeric):
            return False
    return True


def _trig_coefficients(entry: sp.Expr, theta: sp.Symbol, numeric: bool = True) -> dict[int, Any] | None:
    """Coefficients c_k of entry = sum c_k exp(i k theta); None if not a trig polynomial.

    Terms c cos(k theta) and c sin(k theta) (the usual input) are read off directly; any
    other term (products and powers of cosines, phases, exponentials) is rewritten in
    exponentials and expanded. With ``numeric=False`` the coefficients stay sympy
    expressions (parameters kept).
    """
    coeffs: dict[int, Any] = {}
    for term in sp.Add.make_args(sp.expand(entry)):
        if term == 0:
            continue
        c, rest = term.as_independent(theta, as_Add=False)
        if rest == 1:
            if not _add_coefficient(coeffs, 0, c, numeric):
                return None
            continue
        if isinstance(rest, (sp.cos, sp.sin)):
            w = rest.args[0].as_coefficient(theta)
            k = None if w is None else _harmonic(w)
            if k is not None:
                # cos(k th) = (e^{ik th} + e^{-ik th}) / 2, sin(k th) = (e^{ik th} - e^{-ik th}) / (2 i)
                half = c / 2 if isinstance(rest, sp.cos) else c / (2 * sp.I)
                sign = 1 if isinstance(rest, sp.cos) else -1
                if not (_add_coefficient(coeffs, k, half, numeric)
                        and _add_coefficient(coeffs, -k, sign * half, numeric)):
                    return None
                continue
        if not _exp_coefficients(term, theta, coeffs, numeric):
            return None
    return coeffs


def trig_coefficients_symbolic(
    A: sp.Matrix, t: sp.Symbol, period: sp.Expr
) -> tuple[sp.Matrix, list[sp.Matrix], list[sp.Matrix]] | None:
    """Real Fourier coefficient matrices of A in theta = 2 pi t / T, parameters kept.

    Parameters
    ----------
    A : sympy.Matrix
        A(t), possibly with symbolic parameters.
    t : sympy.Symbol
        Its time symbol.
    period : sympy.Expr
        The period T (may be symbolic, e.g. pi / omega).

    Returns
    -------
    tuple or None
        (C0, [Cc_k], [Cs_k]) as sympy matrices; None if A is not a trig polynomial in t.
    """
    theta = sp.Symbol("theta", real=True)
    At = A.subs(t, theta * period / (2 * sp.pi))
    n, m = A.shape
    per: list[list[dict[int, Any]]] = []
    for i in range(n):
        row = []
        for j in range(m):
            c = _trig_coefficients(sp.sympify(At[i, j]), theta, numeric=False)
            if c is None:
                return None
            row.append(c)
        per.append(row)
    deg = max((abs(k) for r in per for c in r for k in c), default=0)

    def mat(fn: Callable[[dict[int, Any]], Any]) -> sp.Matrix:
        return sp.Matrix(n, m, lambda i, j: sp.simplify(fn(per[i][j])))

    def cos_k(k: int) -> Callable[[dict[int, Any]], Any]:
        return lambda c: c.get(k, 0) + c.get(-k, 0)

    def sin_k(k: int) -> Callable[[dict[int, Any]], Any]:
        return lambda c: sp.I * (c.get(k, 0) - c.get(-k, 0))

    c0 = mat(lambda c: c.get(0, 0))
    cos = [mat(cos_k(k)) for k in range(1, deg + 1)]
    sin = [mat(sin_k(k)) for k in range(1, deg + 1)]
    return c0, cos, sin


def trig_matrix_from_sympy(A: sp.Matrix, t: sp.Symbol, period: Any) -> TrigMatrix | None:
    """Numeric Fourier coefficients of a numeric sympy A(t) in theta = 2 pi t / T.

    Parameters
    ----------
    A : sympy.Matrix
        A(t), numeric apart from ``t``.
    t : sympy.Symbol
        Its time symbol.
    period : float or sympy expression
        T [s].

    Returns
    -------
    TrigMatrix or None
        The exact coefficients; None if A is not a trigonometric polynomial in t.
    """
    theta = sp.Symbol("theta", real=True)
    At = A.subs(t, theta * float(period) / (2 * sp.pi))
    n, m = A.shape
    per_entry: list[list[dict[int, Any]]] = []
    deg = 0
    for i in range(n):
        row = []
        for j in range(m):
            c = _trig_coefficients(sp.sympify(At[i, j]), theta)
            if c is None:
                return None
            deg = max(deg, max((abs(k) for k in c), default=0))
            row.append(c)
        per_entry.append(row)
    c0 = np.zeros((n, m))
    cc = np.zeros((deg, n, m))
    cs = np.zeros((deg, n, m))
    for i in range(n):
        for j in range(m):
            c = per_entry[i][j]
            c0[i, j] = c.get(0, 0).real
            for k in range(1, deg + 1):
                cp, cm = c.get(k, 0), c.get(-k, 0)
                cc[k - 1, i, j] = (cp + cm).real
                cs[k - 1, i, j] = (1j * (cp - cm)).real
    return TrigMatrix(c0, cc, cs)
