"""First-order jets (forward-mode derivatives) over floats or intervals, and branch selection.

A :class:`Jet` carries a value and its partial derivatives in D variables. Its base is a float
array or an :class:`~ebvs_cert.certify.intervals.Interval`: over floats it evaluates a
function and its gradient at a point; over intervals, the value and the gradient enclosed
over a whole box (the chain rule evaluated in interval arithmetic encloses the derivative at
every point of the box). The partials are stacked on a leading axis (shape (D,) + the value's),
so one operation of the base runs all D partials at once.

The functions (:func:`exp`, :func:`log`, :func:`tanh`, :func:`sin`, :func:`cos`, :func:`sqr`)
take floats, arrays, intervals and jets alike, so one definition of a map runs on all four.
Branches are taken with :func:`select`: where a test is decided for the whole box the branch
is taken, where it is not the two branches are hulled (which encloses a continuous,
piecewise smooth map and its generalised (Clarke) gradient across the switch; whether the map
is continuous there is the caller's to know). :func:`median` does the same for the median's
selection.

Examples
--------
>>> x = Jet(np.array(2.0), np.array([1.0]))      # x = 2, dx/dx = 1
>>> y = x * exp(x)
>>> float(y.d[0]) == float((1 + 2.0) * np.exp(2.0))
True
>>> from ebvs_cert.certify.intervals import Interval
>>> X = Jet(Interval(1.0, 1.1), Interval(np.ones((1,))))
>>> g = sqr(X).d[0]                               # d(x^2)/dx = 2x over [1, 1.1]
>>> bool(g.lo <= 2.0 and g.hi >= 2.2)
True
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .intervals import Interval, as_interval
from .taylor import TM

__all__ = ["Jet", "variables", "exp", "log", "tanh", "sin", "cos", "sqr", "value_of", "bounds", "select",
           "median", "is_interval"]


class Jet:
    """A value and its D partial derivatives (stacked on the leading axis of ``d``).

    Parameters
    ----------
    v : float array, Interval or TM
        The value (shape S).
    d : float array, Interval or TM
        The partials (shape (D,) + S).
    """

    __slots__ = ("v", "d")
    __array_ufunc__ = None
    __jet__ = True

    def __init__(self, v: Any, d: Any) -> None:
        self.v = v
        self.d = d

    def _same(self, o: Any) -> bool:
        return type(o) is type(self)

    def __neg__(self) -> Any:
        return type(self)(-self.v, -self.d)

    def __add__(self, o: Any) -> Any:
        if self._same(o):
            return type(self)(self.v + o.v, self.d + o.d)
        return type(self)(self.v + o, self.d)

    __radd__ = __add__

    def __sub__(self, o: Any) -> Any:
        if self._same(o):
            return type(self)(self.v - o.v, self.d - o.d)
        return type(self)(self.v - o, self.d)

    def __rsub__(self, o: Any) -> Any:
        return type(self)(o - self.v, -self.d)

    def __mul__(self, o: Any) -> Any:
        if self._same(o):
            return type(self)(self.v * o.v, self.d * o.v + o.d * self.v)
        return type(self)(self.v * o, self.d * o)

    __rmul__ = __mul__

    def __truediv__(self, o: Any) -> Any:
        if self._same(o):
            q = self.v / o.v
            return type(self)(q, (self.d - o.d * q) / o.v)
        return type(self)(self.v / o, self.d / o)

    def __rtruediv__(self, o: Any) -> Any:
        q = o / self.v
        return type(self)(q, -(self.d * q) / self.v)

    def __getitem__(self, key: Any) -> Any:
        k = key if isinstance(key, tuple) else (key,)
        return type(self)(self.v[key], self.d[(slice(None),) + k])

    def __repr__(self) -> str:
        return f"{type(self).__name__}(v={self.v!r}, d={self.d!r})"


def variables(values: Sequence[Any]) -> list[Jet]:
    """Jets seeded as the independent variables: d x_i / d x_j = 1 if i == j else 0.

    Parameters
    ----------
    values : sequence of float arrays, Intervals or Taylor models
        The D variables' values (or boxes, or models), each of one shape S.

    Returns
    -------
    list of Jet
    """
    D = len(values)
    out = []
    for i, x in enumerate(values):
        shape = np.shape(bounds(x)[0])
        seed = np.zeros((D,) + shape)
        seed[i] = 1.0
        if isinstance(x, TM):
            out.append(Jet(x, x.constant(seed)))
        else:
            out.append(Jet(x, as_interval(seed) if isinstance(x, Interval) else seed))
    return out


def _apply(x: Any, name: str, ufunc: Any) -> Any:
    if isinstance(x, (Interval, TM)):
        return getattr(x, name)()
    return ufunc(x)


def exp(x: Any) -> Any:
    """e^x of a float, array, Interval, Taylor model or Jet.

    Parameters
    ----------
    x : float, array, Interval, TM or Jet

    Returns
    -------
    same type as x
    """
    if isinstance(x, Jet):
        e = exp(x.v)
        return type(x)(e, x.d * e)
    return _apply(x, "exp", np.exp)


def log(x: Any) -> Any:
    """ln x of a float, array, Interval, Taylor model or Jet.

    Parameters
    ----------
    x : float, array, Interval, TM or Jet

    Returns
    -------
    same type as x
    """
    if isinstance(x, Jet):
        return type(x)(log(x.v), x.d / x.v)
    return _apply(x, "log", np.log)


def tanh(x: Any) -> Any:
    """tanh x of a float, array, Interval, Taylor model or Jet.

    Parameters
    ----------
    x : float, array, Interval, TM or Jet

    Returns
    -------
    same type as x
    """
    if isinstance(x, Jet):
        th = tanh(x.v)
        return type(x)(th, x.d * (1.0 - sqr(th)))
    return _apply(x, "tanh", np.tanh)


def sin(x: Any) -> Any:
    """sin x of a float, array, Interval, Taylor model or Jet.

    Parameters
    ----------
    x : float, array, Interval, TM or Jet

    Returns
    -------
    same type as x
    """
    if isinstance(x, Jet):
        return type(x)(sin(x.v), x.d * cos(x.v))
    return _apply(x, "sin", np.sin)


def cos(x: Any) -> Any:
    """cos x of a float, array, Interval, Taylor model or Jet.

    Parameters
    ----------
    x : float, array, Interval, TM or Jet

    Returns
    -------
    same type as x
    """
    if isinstance(x, Jet):
        return type(x)(cos(x.v), -(x.d * sin(x.v)))
    return _apply(x, "cos", np.cos)


def sqr(x: Any) -> Any:
    """x^2 of a float, array, Interval, Taylor model or Jet (an interval's without x * x's dependency).

    Parameters
    ----------
    x : float, array, Interval, TM or Jet

    Returns
    -------
    same type as x
    """
    if isinstance(x, Jet):
        return type(x)(sqr(x.v), x.d * (x.v * 2.0))
    if isinstance(x, (Interval, TM)):
        return x.sqr()
    return x * x


def value_of(x: Any) -> Any:
    """The value at the bottom of a jet (a float array, an Interval or a Taylor model).

    Parameters
    ----------
    x : any

    Returns
    -------
    float array, Interval or TM
    """
    while isinstance(x, Jet):
        x = x.v
    return x


def is_interval(x: Any) -> bool:
    """Whether x (or the value at the bottom of a jet) is an Interval or a Taylor model (an enclosure).

    Parameters
    ----------
    x : any

    Returns
    -------
    bool
    """
    return isinstance(value_of(x), (Interval, TM))


def bounds(x: Any) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) of x's value: the interval's (or model's range's) ends, or the float array twice.

    Parameters
    ----------
    x : any

    Returns
    -------
    tuple of numpy.ndarray
    """
    v = value_of(x)
    if isinstance(v, TM):
        v = v.range()
    if isinstance(v, Interval):
        return v.lo, v.hi
    a = np.asarray(v, dtype=float)
    return a, a


def _where(mask: np.ndarray, a: Any, b: Any) -> Any:
    """a where mask else b (floats, arrays, Intervals, models; the mask broadcast from the right)."""
    if isinstance(a, TM):
        return a.where(mask, b)
    if isinstance(b, TM):
        return b.where(~mask, a)
    if isinstance(a, Interval) or isinstance(b, Interval):
        A, B = as_interval(a), as_interval(b)
        return Interval._raw(np.where(mask, A.lo, B.lo), np.where(mask, A.hi, B.hi))
    return np.where(mask, a, b)


def _hull_where(mask: np.ndarray, a: Any, b: Any) -> Any:
    """The hull of a and b where mask, else b (for models: b's line, its remainder widened to hold a)."""
    if isinstance(a, TM) or isinstance(b, TM):
        A = a if isinstance(a, TM) else b.constant(a)
        return A.hull_into(mask, b)
    A, B = as_interval(a), as_interval(b)
    return Interval._raw(np.where(mask, np.minimum(A.lo, B.lo), B.lo), np.where(mask, np.maximum(A.hi, B.hi), B.hi))


def select(true: np.ndarray, false: np.ndarray, a: Any, b: Any) -> Any:
    """a where the test holds for the whole box, b where it fails for the whole box, else their hull.

    Parameters
    ----------
    true, false : numpy.ndarray of bool
        Where the test certainly holds and certainly fails (for floats: complements).
    a, b : float array, Interval or Jet
        The two branches' values.

    Returns
    -------
    float array, Interval or Jet
        Over floats only ``true``/``false`` are used (they must cover every entry).
    """
    if isinstance(a, Jet) or isinstance(b, Jet):
        A = a if isinstance(a, Jet) else type(b)(a, 0.0 * b.d)
        B = b if isinstance(b, Jet) else type(a)(b, 0.0 * a.d)
        return type(A)(select(true, false, A.v, B.v), select(true, false, A.d, B.d))
    out = _where(true, a, b)
    both = ~(true | false)
    if np.any(both):
        out = _hull_where(both, a, out)
    return out


def median(ws: Sequence[Any], force: np.ndarray | None = None) -> tuple[Any, np.ndarray]:
    """The median of m values (m odd) per entry, and which of them it may be.

    Over floats the median is the middle element of a stable sort (the kernel's choice), and
    exactly one value is selected per entry. Over intervals the value is the interval of the
    medians of the lower and of the upper ends (the median is nondecreasing in each argument),
    and the candidates are the values that can be the median for some point of the box; a
    jet's partials are the hull of the candidates' (the median's generalised gradient).

    Parameters
    ----------
    ws : sequence of float arrays, Intervals or Jets
        The m values, each of one shape S.
    force : numpy.ndarray of int, optional
        (S,): where >= 0, the value taken as the median (one of the candidates: the branch of a
        map whose selection the caller enumerates); -1 leaves the entry free.

    Returns
    -------
    value : float array, Interval or Jet
    candidates : numpy.ndarray of bool
        (m,) + S: which values may be the median (before ``force``).
    """
    m = len(ws)
    lo = np.stack([bounds(w)[0] for w in ws])
    hi = np.stack([bounds(w)[1] for w in ws])
    if not is_interval(ws[0]):
        idx = np.argsort(lo, axis=0, kind="stable")[m // 2]
        cand = np.arange(m).reshape((m,) + (1,) * idx.ndim) == idx
    elif isinstance(value_of(ws[0]), TM):  # the pairwise differences' models keep what moves together
        vals = [value_of(w) for w in ws]
        above = np.zeros((m,) + lo.shape[1:], dtype=int)
        below = np.zeros_like(above)
        for i in range(m):
            for j in range(i + 1, m):
                r = (vals[i] - vals[j]).range()
                above[j] += r.lo > 0   # w_i certainly above w_j
                below[i] += r.lo > 0
                above[i] += r.hi < 0
                below[j] += r.hi < 0
        cand = (above <= m // 2) & (below <= m // 2)
    else:
        above = (lo[None, :] > hi[:, None]).sum(axis=1)  # [j]: values certainly above w_j
        below = (hi[None, :] < lo[:, None]).sum(axis=1)
        cand = (above <= m // 2) & (below <= m // 2)
    use = cand
    if force is not None:
        f = np.broadcast_to(np.asarray(force), cand.shape[1:])
        one = np.arange(m).reshape((m,) + (1,) * f.ndim) == f
        use = np.where(f >= 0, one, cand)
    return _pick(ws, use, interval=is_interval(ws[0])), cand


def _pick(ws: Sequence[Any], cand: np.ndarray, interval: bool) -> Any:
    """Over floats the one candidate; over intervals the hull of all candidates."""
    if isinstance(ws[0], Jet):
        v = _pick([w.v for w in ws], cand, interval)
        d = _pick([w.d for w in ws], cand, interval)
        return type(ws[0])(v, d)
    first = np.argmax(cand, axis=0)  # a candidate of each entry
    out = ws[0]
    for j in range(1, len(ws)):
        out = _where(first == j, ws[j], out)
    if interval:
        for j in range(len(ws)):
            out = _hull_where(cand[j], ws[j], out)
    return out
