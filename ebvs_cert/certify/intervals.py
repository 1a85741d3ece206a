"""Interval arithmetic on numpy arrays, rounded outward: enclosures that hold for every point.

An :class:`Interval` is a pair of float64 arrays ``lo <= hi`` (of one shape, one interval
per entry). Each operation computes its end points in the machine's round-to-nearest and
then moves each one ulp or more outward: the exact result of +, -, *, / and
sqrt is within half an ulp of the rounded one, so the widened interval contains it. The
elementary functions (exp, log, tanh, sin, cos) come from the C library, whose results are
not correctly rounded; they are moved :data:`LIBM_ULPS` ulps outward, four times the error
bound glibc documents for them on x86-64 (1-2 ulp). Results are therefore enclosures of the
exact real function over the whole input interval, which is what a proof over a box needs.

Only what the proofs over boxes here use is implemented: the field operations, powers by
squaring, exp, log, tanh, sin, cos, the hull, and the three-valued sign tests
(:meth:`Interval.certainly_positive` and the like) by which a branch is taken only where it
is taken for every point of the box.

Examples
--------
>>> x = Interval(1.0, 2.0)
>>> y = x * x - x                 # the dependency problem: [1 - 2, 4 - 1], not [0, 2]
>>> bool(y.lo[()] <= -1.0 and y.hi[()] >= 3.0)
True
>>> third = Interval(1.0) / 3.0
>>> bool(third.lo[()] < 1 / 3 < third.hi[()])
True
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["Interval", "LIBM_ULPS", "as_interval", "hull"]

#: Ulps by which the C library's elementary functions are widened (glibc documents at most 1-2).
LIBM_ULPS = 4
_INF = np.inf


#: Added to every widening: covers results at or below the subnormal range.
_TINY = 1e-300


def _down(x: np.ndarray, ulps: int = 1) -> np.ndarray:
    """x moved down by at least ``ulps`` ulps: for a normal float c, ulp(c) <= 2^-51 |c|, and the
    subtraction's own rounding (at most half an ulp up) stays within the 2^-51 |c| moved."""
    return x - (np.abs(x) * (ulps * 2.0 ** -51) + _TINY)


def _up(x: np.ndarray, ulps: int = 1) -> np.ndarray:
    """x moved up by at least ``ulps`` ulps (see :func:`_down`)."""
    return x + (np.abs(x) * (ulps * 2.0 ** -51) + _TINY)


class Interval:
    """Intervals [lo, hi], one per array entry, with outward-rounded arithmetic.

    Parameters
    ----------
    lo : float or array_like
        Lower ends.
    hi : float or array_like, optional
        Upper ends (default: ``lo``, a point interval: the float itself, taken as exact).

    Raises
    ------
    ValueError
        If an end is NaN or ``lo > hi`` somewhere.
    """

    __slots__ = ("lo", "hi")
    __array_ufunc__ = None  # numpy arrays on the left defer to our operators

    def __init__(self, lo: Any, hi: Any = None) -> None:
        lo_a = np.asarray(lo, dtype=float)
        hi_a = lo_a if hi is None else np.asarray(hi, dtype=float)
        lo_a, hi_a = np.broadcast_arrays(lo_a, hi_a)
        if np.any(np.isnan(lo_a)) or np.any(np.isnan(hi_a)) or np.any(lo_a > hi_a):
            raise ValueError("an interval needs ends without NaN and lo <= hi")
        self.lo = lo_a
        self.hi = hi_a

    @classmethod
    def _raw(cls, lo: np.ndarray, hi: np.ndarray) -> Interval:
        """Without the checks (ends already ordered). A NaN end (0 * inf, inf - inf) is kept: it
        propagates through every later operation, and every test on it (lo > 0, x <= hi) is
        False, so nothing is ever decided or proved from it; :meth:`mag` and the ranges give NaN,
        which the proofs here treat as unbounded."""
        out = object.__new__(cls)
        out.lo, out.hi = lo, hi
        return out

    # ---- queries -------------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, ...]:
        """Shape of the array of intervals."""
        return self.lo.shape

    @property
    def mid(self) -> np.ndarray:
        """Midpoints (rounded)."""
        return 0.5 * self.lo + 0.5 * self.hi

    @property
    def rad(self) -> np.ndarray:
        """Radii, rounded up: [mid - rad, mid + rad] contains the interval."""
        m = self.mid
        return _up(np.maximum(self.hi - m, m - self.lo))

    @property
    def mag(self) -> np.ndarray:
        """The largest |x| in each interval."""
        return np.maximum(np.abs(self.lo), np.abs(self.hi))

    def contains(self, x: Any) -> np.ndarray:
        """Whether each interval contains x.

        Parameters
        ----------
        x : float or array_like

        Returns
        -------
        numpy.ndarray of bool
        """
        x = np.asarray(x, dtype=float)
        return (self.lo <= x) & (x <= self.hi)

    def certainly_positive(self) -> np.ndarray:
        """lo > 0: every point is positive.

        Returns
        -------
        numpy.ndarray of bool
        """
        return self.lo > 0

    def certainly_negative(self) -> np.ndarray:
        """hi < 0: every point is negative.

        Returns
        -------
        numpy.ndarray of bool
        """
        return self.hi < 0

    def __getitem__(self, key: Any) -> Interval:
        return Interval._raw(self.lo[key], self.hi[key])

    def __len__(self) -> int:
        return len(self.lo)

    def __repr__(self) -> str:
        return f"Interval(lo={self.lo!r}, hi={self.hi!r})"

    # ---- arithmetic ----------------------------------------------------------------------
    def __neg__(self) -> Interval:
        return Interval._raw(-self.hi, -self.lo)

    def __pos__(self) -> Interval:
        return self

    def __add__(self, other: Any) -> Interval:
        if getattr(other, "__jet__", False):
            return NotImplemented
        o = as_interval(other)
        return Interval._raw(_down(self.lo + o.lo), _up(self.hi + o.hi))

    __radd__ = __add__

    def __sub__(self, other: Any) -> Interval:
        if getattr(other, "__jet__", False):
            return NotImplemented
        o = as_interval(other)
        return Interval._raw(_down(self.lo - o.hi), _up(self.hi - o.lo))

    def __rsub__(self, other: Any) -> Interval:
        if getattr(other, "__jet__", False):
            return NotImplemented
        return as_interval(other) - self

    def __mul__(self, other: Any) -> Interval:
        if getattr(other, "__jet__", False):
            return NotImplemented
        o = as_interval(other)
        with np.errstate(invalid="ignore"):  # 0 * inf: NaN, propagated (unbounded)
            a, b, c, d = self.lo * o.lo, self.lo * o.hi, self.hi * o.lo, self.hi * o.hi
        lo = np.minimum(np.minimum(a, b), np.minimum(c, d))
        hi = np.maximum(np.maximum(a, b), np.maximum(c, d))
        return Interval._raw(_down(lo), _up(hi))

    __rmul__ = __mul__

    def __truediv__(self, other: Any) -> Interval:
        if getattr(other, "__jet__", False):
            return NotImplemented
        o = as_interval(other)
        zero = (o.lo <= 0) & (o.hi >= 0)
        with np.errstate(divide="ignore", invalid="ignore"):
            a, b, c, d = self.lo / o.lo, self.lo / o.hi, self.hi / o.lo, self.hi / o.hi
        lo = _down(np.minimum(np.minimum(a, b), np.minimum(c, d)))
        hi = _up(np.maximum(np.maximum(a, b), np.maximum(c, d)))
        if np.any(zero):  # a divisor that may vanish: no bound
            lo, hi = np.where(zero, -_INF, lo), np.where(zero, _INF, hi)
        return Interval._raw(lo, hi)

    def __rtruediv__(self, other: Any) -> Interval:
        if getattr(other, "__jet__", False):
            return NotImplemented
        return as_interval(other) / self

    def sqr(self) -> Interval:
        """x^2, without the dependency of x * x.

        Returns
        -------
        Interval
        """
        a, b = self.lo * self.lo, self.hi * self.hi
        lo = np.where((self.lo <= 0) & (self.hi >= 0), 0.0, _down(np.minimum(a, b)))
        return Interval._raw(np.maximum(lo, 0.0), _up(np.maximum(a, b)))

    def __pow__(self, k: int) -> Interval:
        if not isinstance(k, int) or k < 0:
            raise ValueError(f"only integer powers >= 0, got {k!r}")
        if k == 0:
            return as_interval(np.ones_like(self.lo))
        if k % 2 == 0:
            return (self ** (k // 2)).sqr()
        return self * (self ** (k - 1))

    # ---- elementary functions ------------------------------------------------------------
    def exp(self) -> Interval:
        """e^x.

        Returns
        -------
        Interval
        """
        with np.errstate(over="ignore"):
            return Interval._raw(np.maximum(_down(np.exp(self.lo), LIBM_ULPS), 0.0), _up(np.exp(self.hi), LIBM_ULPS))

    def log(self) -> Interval:
        """ln x (the whole line where an interval reaches 0 or below).

        Returns
        -------
        Interval
        """
        bad = self.lo <= 0
        with np.errstate(divide="ignore", invalid="ignore"):
            lo, hi = _down(np.log(self.lo), LIBM_ULPS), _up(np.log(self.hi), LIBM_ULPS)
        return Interval._raw(np.where(bad, -_INF, lo), np.where(self.hi <= 0, _INF, hi))

    def tanh(self) -> Interval:
        """tanh x.

        Returns
        -------
        Interval
        """
        return Interval._raw(np.maximum(_down(np.tanh(self.lo), LIBM_ULPS), -1.0),
                             np.minimum(_up(np.tanh(self.hi), LIBM_ULPS), 1.0))

    def sin(self) -> Interval:
        """sin x: the ends, and +-1 where a maximum or minimum may lie inside.

        Returns
        -------
        Interval
        """
        return self._periodic(np.sin, 0.5 * math.pi)

    def cos(self) -> Interval:
        """cos x: the ends, and +-1 where a maximum or minimum may lie inside.

        Returns
        -------
        Interval
        """
        return self._periodic(np.cos, 0.0)

    def _periodic(self, f: Any, peak: float) -> Interval:
        """f = sin or cos, with maxima at peak + 2 pi k and minima at peak + pi + 2 pi k."""
        a, b = f(self.lo), f(self.hi)
        lo = np.maximum(_down(np.minimum(a, b), LIBM_ULPS), -1.0)
        hi = np.minimum(_up(np.maximum(a, b), LIBM_ULPS), 1.0)
        two_pi = 2.0 * math.pi
        # an extremum x_e lies in [lo, hi] if k = ceil((lo - x_e0) / 2 pi) has x_e0 + 2 pi k <= hi;
        # pi's rounding and this arithmetic are covered by a slack of 1e-9 relative (wider only)
        slack = 1e-9 * (1.0 + np.maximum(np.abs(self.lo), np.abs(self.hi)))
        wide = (self.hi - self.lo) >= two_pi
        for x0, is_max in ((peak, True), (peak + math.pi, False)):
            k = np.ceil((self.lo - slack - x0) / two_pi)
            inside = wide | (x0 + two_pi * k <= self.hi + slack)
            if is_max:
                hi = np.where(inside, 1.0, hi)
            else:
                lo = np.where(inside, -1.0, lo)
        return Interval._raw(lo, hi)

    def hull(self, other: Any) -> Interval:
        """The smallest interval containing both.

        Parameters
        ----------
        other : Interval or float or array_like

        Returns
        -------
        Interval
        """
        o = as_interval(other)
        return Interval._raw(np.minimum(self.lo, o.lo), np.maximum(self.hi, o.hi))


def as_interval(x: Any) -> Interval:
    """x as an Interval (a float or an array: point intervals, the floats taken as exact).

    Parameters
    ----------
    x : Interval, float or array_like

    Returns
    -------
    Interval
    """
    if isinstance(x, Interval):
        return x
    a = np.asarray(x, dtype=float)
    return Interval._raw(a, a)


def hull(a: Any, b: Any) -> Interval:
    """The hull of two intervals (or floats).

    Parameters
    ----------
    a, b : Interval or float or array_like

    Returns
    -------
    Interval
    """
    return as_interval(a).hull(b)
