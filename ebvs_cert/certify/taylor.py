"""Second-order Taylor models in one variable: f(delta) in c0 + c1 delta + c2 delta^2 + R on a box.

A :class:`TM` encloses a function of one real variable delta over a domain [lo, hi] (here the
offset of the window grid's phase within a cell of phases) by a quadratic and an interval
remainder: for every delta of the domain, f(delta) lies in c0 + c1 delta + c2 delta^2 + R.
Unlike an interval, a model keeps the correlation between quantities that move together with
delta: the difference of two window averages that shift in step is enclosed by the
difference of their quadratics, not by the difference of two intervals, and the defect of a
second-order prediction of the loop's orbit cancels to third order. This is what decides a
median's selection or a reversal's window over a whole cell of phases, and keeps the
enclosures of the orbit and of its Jacobians tight.

Every operation is rigorous. The coefficients are floats rounded to nearest; the rounding
error of each (at most ``ROUND`` of the magnitudes that entered it) goes into the remainder,
and so do the terms of order three and more (of a product; of a function, with f''' enclosed
over the model's range) in outward-rounded interval arithmetic
(:mod:`~ebvs_cert.certify.intervals`).

Examples
--------
>>> d = TM.variable(np.array(0.0), np.array(1e-3))       # delta itself over [0, 1 ms]
>>> y = (d * 2.0 + 1.0).exp()                             # e^{1 + 2 delta}
>>> r = y.range()
>>> bool(r.lo <= np.e and r.hi >= np.exp(1.002))
True
>>> float(y.c1) == float(2 * np.exp(1.0)), float(y.c2) == float(2 * np.exp(1.0))
(True, True)
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .intervals import Interval, as_interval

__all__ = ["TM", "ROUND"]

#: Bound on the relative rounding error of a coefficient (a few products and sums of floats):
#: 8 unit roundoffs of the magnitudes that entered it.
ROUND = 8.0 * 2.0 ** -53


def _iv(x: np.ndarray) -> Interval:
    x = np.asarray(x, dtype=float)
    return Interval._raw(x, x)


class TM:
    """c0 + c1 delta + c2 delta^2 + R over delta in [lo, hi], elementwise over arrays.

    Parameters
    ----------
    c0, c1, c2 : float arrays
        The quadratic's coefficients.
    r : Interval
        The remainder.
    lo, hi : float arrays
        The domain of delta (broadcast from the right against the coefficients).
    """

    __slots__ = ("c0", "c1", "c2", "r", "lo", "hi")
    __array_ufunc__ = None

    def __init__(self, c0: Any, c1: Any, c2: Any, r: Interval, lo: Any, hi: Any) -> None:
        self.c0 = np.asarray(c0, dtype=float)
        self.c1 = np.asarray(c1, dtype=float)
        self.c2 = np.asarray(c2, dtype=float)
        self.r = r
        self.lo = lo
        self.hi = hi

    @classmethod
    def variable(cls, lo: Any, hi: Any) -> TM:
        """delta itself over [lo, hi].

        Parameters
        ----------
        lo, hi : float arrays

        Returns
        -------
        TM
        """
        lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
        z = np.zeros_like(lo)
        return cls(z, np.ones_like(lo), z, _iv(z), lo, hi)

    def constant(self, x: Any) -> TM:
        """A constant (float, array or Interval) on this model's domain.

        Parameters
        ----------
        x : float, array or Interval

        Returns
        -------
        TM
        """
        if isinstance(x, Interval):
            m = x.mid
            z = np.zeros_like(m)
            return TM(m, z, z, x - m, self.lo, self.hi)
        a = np.asarray(x, dtype=float)
        z = np.zeros_like(a)
        return TM(a, z, z, _iv(z), self.lo, self.hi)

    # ---- ranges -------------------------------------------------------------------------
    def _dom(self) -> Interval:
        return Interval._raw(np.asarray(self.lo, float), np.asarray(self.hi, float))

    def poly_range(self) -> Interval:
        """The range of c1 delta + c2 delta^2 over the domain (without c0 and R).

        Returns
        -------
        Interval
        """
        D = self._dom()
        return _iv(self.c1) * D + _iv(self.c2) * D.sqr()

    def range(self) -> Interval:
        """The range of the model over its domain.

        Returns
        -------
        Interval
        """
        return (self.poly_range() + self.r) + self.c0

    def _lagrange(self) -> Interval:
        """The hull of the range and c0: where the Lagrange remainder's point may lie."""
        return self.range().hull(_iv(self.c0))

    @property
    def _dmag(self) -> np.ndarray:
        return np.maximum(np.abs(self.lo), np.abs(self.hi))

    def _err(self, m0: np.ndarray, m1: np.ndarray, m2: np.ndarray) -> Interval:
        """The coefficients' rounding: ROUND (m0 + m1 |delta| + m2 delta^2) for the magnitudes m."""
        d = self._dmag
        e = ROUND * (m0 + (m1 + m2 * d) * d) + 1e-300
        e = np.nextafter(e, np.inf)
        return Interval._raw(-e, e)

    def __getitem__(self, key: Any) -> TM:
        return TM(self.c0[key], self.c1[key], self.c2[key], self.r[key], self.lo, self.hi)

    def __repr__(self) -> str:
        return f"TM(c0={self.c0!r}, c1={self.c1!r}, c2={self.c2!r}, r={self.r!r})"

    # ---- arithmetic ---------------------------------------------------------------------
    def _lift(self, o: Any) -> TM | None:
        if isinstance(o, TM):
            return o
        if getattr(o, "__jet__", False):
            return None
        return self.constant(o)

    def __neg__(self) -> TM:
        return TM(-self.c0, -self.c1, -self.c2, -self.r, self.lo, self.hi)

    def __add__(self, o: Any) -> Any:
        b = self._lift(o)
        if b is None:
            return NotImplemented
        c0, c1, c2 = self.c0 + b.c0, self.c1 + b.c1, self.c2 + b.c2
        return TM(c0, c1, c2, (self.r + b.r) + self._err(np.abs(c0), np.abs(c1), np.abs(c2)), self.lo, self.hi)

    __radd__ = __add__

    def __sub__(self, o: Any) -> Any:
        b = self._lift(o)
        if b is None:
            return NotImplemented
        c0, c1, c2 = self.c0 - b.c0, self.c1 - b.c1, self.c2 - b.c2
        return TM(c0, c1, c2, (self.r - b.r) + self._err(np.abs(c0), np.abs(c1), np.abs(c2)), self.lo, self.hi)

    def __rsub__(self, o: Any) -> Any:
        b = self._lift(o)
        if b is None:
            return NotImplemented
        return b - self

    def __mul__(self, o: Any) -> Any:
        if isinstance(o, (float, int)) and not isinstance(o, bool):
            k = float(o)
            c0, c1, c2 = self.c0 * k, self.c1 * k, self.c2 * k
            return TM(c0, c1, c2, self.r * k + self._err(np.abs(c0), np.abs(c1), np.abs(c2)), self.lo, self.hi)
        b = self._lift(o)
        if b is None:
            return NotImplemented
        a0, a1, a2, b0, b1, b2 = self.c0, self.c1, self.c2, b.c0, b.c1, b.c2
        c0 = a0 * b0
        c1 = a0 * b1 + a1 * b0
        c2 = a0 * b2 + a1 * b1 + a2 * b0
        D = self._dom()
        D3 = D * D.sqr()
        hi_terms = (_iv(a1) * _iv(b2) + _iv(a2) * _iv(b1)) * D3 + (_iv(a2) * _iv(b2)) * (D.sqr().sqr())
        pa, pb = self.poly_range(), b.poly_range()
        r = hi_terms + (pa + self.c0) * b.r + (pb + b.c0) * self.r + self.r * b.r
        m1 = np.abs(a0 * b1) + np.abs(a1 * b0)
        m2 = np.abs(a0 * b2) + np.abs(a1 * b1) + np.abs(a2 * b0)
        return TM(c0, c1, c2, r + self._err(np.abs(c0), m1, m2), self.lo, self.hi)

    __rmul__ = __mul__

    def __truediv__(self, o: Any) -> Any:
        if isinstance(o, (float, int)) and not isinstance(o, bool):
            return self * self.constant(1.0 / as_interval(float(o)))
        b = self._lift(o)
        if b is None:
            return NotImplemented
        return self * b.reciprocal()

    def __rtruediv__(self, o: Any) -> Any:
        b = self._lift(o)
        if b is None:
            return NotImplemented
        return b * self.reciprocal()

    # ---- functions ----------------------------------------------------------------------
    def _unary(self, f0: Interval, f1: Interval, f2: Interval, f3: Interval) -> TM:
        """f(x) from enclosures f0, f1, f2 of f, f', f'' at c0 and f3 of f''' over the hull of the
        range and c0 (the Lagrange point lies between c0 and x; c0 need not be in the range when
        the domain leaves out 0): f(x) = f0 + f1 y + f2 y^2 / 2 + f'''(xi) y^3 / 6 with
        y = x - c0 = c1 delta + c2 delta^2 + R."""
        D = self._dom()
        p = self.poly_range()
        y = p + self.r                        # the range of x - c0
        d0, d1, d2 = f0.mid, f1.mid, f2.mid
        half = 0.5 * d2
        c1 = d1 * self.c1
        c2 = d1 * self.c2 + half * (self.c1 * self.c1)
        # y^2 = c1^2 delta^2 + [2 c1 c2 delta^3 + c2^2 delta^4 + 2 (c1 delta + c2 delta^2) R + R^2]
        k1, k2 = _iv(self.c1), _iv(self.c2)
        sq_rest = ((k1 * k2) * 2.0 * (D * D.sqr()) + k2.sqr() * D.sqr().sqr()
                   + p * self.r * 2.0 + self.r.sqr())
        r = ((f0 - d0) + (f1 - d1) * p + f1 * self.r + (f2 - d2) * 0.5 * (k1.sqr() * D.sqr())
             + f2 * 0.5 * sq_rest + f3 * (y * y.sqr()) * (1.0 / 6.0))
        m1 = np.abs(c1)
        m2 = np.abs(d1 * self.c2) + np.abs(half * (self.c1 * self.c1)) * 2.0
        return TM(d0, c1, c2, r + self._err(np.zeros_like(d0), m1, m2), self.lo, self.hi)

    def exp(self) -> TM:
        """e^x.

        Returns
        -------
        TM
        """
        e0 = _iv(self.c0).exp()
        return self._unary(e0, e0, e0, self._lagrange().exp())

    def log(self) -> TM:
        """ln x (the whole line where the range reaches 0).

        Returns
        -------
        TM
        """
        c = _iv(self.c0)
        x = self._lagrange()
        inv = 1.0 / c
        return self._unary(c.log(), inv, -inv.sqr(), 2.0 / (x * x.sqr()))

    def tanh(self) -> TM:
        """tanh x.

        Returns
        -------
        TM
        """
        t0 = _iv(self.c0).tanh()
        tx = self._lagrange().tanh()
        s0, sx = 1.0 - t0.sqr(), 1.0 - tx.sqr()
        return self._unary(t0, s0, t0 * s0 * -2.0, sx * (1.0 - tx.sqr() * 3.0) * -2.0)

    def sin(self) -> TM:
        """sin x.

        Returns
        -------
        TM
        """
        c = _iv(self.c0)
        return self._unary(c.sin(), c.cos(), -c.sin(), -self._lagrange().cos())

    def cos(self) -> TM:
        """cos x.

        Returns
        -------
        TM
        """
        c = _iv(self.c0)
        return self._unary(c.cos(), -c.sin(), -c.cos(), self._lagrange().sin())

    def reciprocal(self) -> TM:
        """1 / x (the whole line where the range reaches 0).

        Returns
        -------
        TM
        """
        c = _iv(self.c0)
        x = self._lagrange()
        inv = 1.0 / c
        inv2 = inv.sqr()
        return self._unary(inv, -inv2, inv * inv2 * 2.0, (1.0 / x.sqr().sqr()) * -6.0)

    def sqr(self) -> TM:
        """x^2.

        Returns
        -------
        TM
        """
        return self * self

    # ---- branches -----------------------------------------------------------------------
    def where(self, mask: np.ndarray, other: Any) -> TM:
        """self where mask, else other (elementwise).

        Parameters
        ----------
        mask : numpy.ndarray of bool
        other : TM, float, array or Interval

        Returns
        -------
        TM
        """
        b = self._lift(other)
        assert b is not None
        def pick(u: np.ndarray, v: np.ndarray) -> np.ndarray:
            return np.asarray(np.where(mask, u, v), dtype=float)

        r = Interval._raw(pick(self.r.lo, b.r.lo), pick(self.r.hi, b.r.hi))
        return TM(pick(self.c0, b.c0), pick(self.c1, b.c1), pick(self.c2, b.c2), r, self.lo, self.hi)

    def hull_into(self, mask: np.ndarray, base: Any) -> TM:
        """``base`` with its remainder widened, where mask, to contain self at every delta.

        Parameters
        ----------
        mask : numpy.ndarray of bool
        base : TM, float, array or Interval

        Returns
        -------
        TM
        """
        b = self._lift(base)
        assert b is not None
        z = np.zeros_like(b.c0)
        need = (self - TM(b.c0, b.c1, b.c2, _iv(z), b.lo, b.hi)).range()  # self - b's quadratic
        r = Interval._raw(np.where(mask, np.minimum(b.r.lo, need.lo), b.r.lo),
                          np.where(mask, np.maximum(b.r.hi, need.hi), b.r.hi))
        shape = r.lo.shape
        return TM(np.broadcast_to(b.c0, shape).copy(), np.broadcast_to(b.c1, shape).copy(),
                  np.broadcast_to(b.c2, shape).copy(), r, b.lo, b.hi)
