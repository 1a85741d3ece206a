"""A profile f(u) in numbers: smoothness, sups of its derivatives, the exact ideal counts.

These are the pieces of Theorem 1 that do not depend on the estimator's derivation:
the motion envelope its bounds hold for, the C^3 check on the columns a kernel sees,
sup |f^(n)|, and the exact ideal net count and first-order rate of a kernel, the
independent reference the estimator is tested against.

Examples
--------
>>> import sympy as sp
>>> from ebvs_cert.setup import U
>>> round(sup_abs(sp.sin(U), 0.0, 3.0), 9)
1.0
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import lru_cache
from typing import Any

import numpy as np
import sympy as sp
from sympy.calculus.util import continuous_domain

from ..exceptions import ProfileError
from ..setup import Camera, Kernel, Pattern, U
from .envelope import MotionEnvelope

__all__ = ["MotionEnvelope", "derivatives", "lambdify_u", "check_profile_smooth", "sup_abs", "proved_sup_abs",
           "symbolic_sup_affine", "profile_function", "ideal_net_count", "first_order_rate"]

_NONSMOOTH = (sp.sign, sp.Heaviside, sp.DiracDelta, sp.floor, sp.ceiling, sp.frac, sp.Piecewise)
#: Boxes of the interval bisection in :func:`proved_sup_abs` at most (the bound stays valid when hit).
MAX_BOXES = 4000


def derivatives(f: sp.Expr, n: int = 3) -> list[sp.Expr]:
    """f and its first ``n`` derivatives in u.

    Parameters
    ----------
    f : sympy.Expr
        A profile f(u).
    n : int
        Highest order.

    Returns
    -------
    list of sympy.Expr
        [f, f', ..., f^(n)].
    """
    return list(_derivatives(f, n))


@lru_cache(maxsize=256)
def _derivatives(f: sp.Expr, n: int) -> tuple[sp.Expr, ...]:
    out = [f]
    for _ in range(n):
        out.append(sp.diff(out[-1], U))
    return tuple(out)


def lambdify_u(expr: sp.Expr) -> Callable[[Any], np.ndarray]:
    """A numpy function of u; DiracDelta terms are dropped.

    Call it after :func:`check_profile_smooth`, which proves their arguments do not
    vanish on the range.

    Parameters
    ----------
    expr : sympy.Expr
        A function of u alone.

    Returns
    -------
    callable
        u (array) -> values (complex if ``expr`` has I).
    """
    return _lambdified_u(expr)


@lru_cache(maxsize=256)
def _lambdified_u(expr: sp.Expr) -> Callable[[Any], np.ndarray]:
    """:func:`lambdify_u`, generated once per expression (the design search asks again and again)."""
    expr = expr.replace(sp.DiracDelta, lambda *args: sp.S.Zero)
    fn = sp.lambdify(U, expr, "numpy")
    return lambda s: np.asarray(fn(s) + 0 * np.asarray(s), dtype=complex if expr.has(sp.I) else float)


def check_profile_smooth(f: sp.Expr, lo: float, hi: float, order: int = 3) -> None:
    """Raise :class:`ProfileError` unless f is real and C^order on [lo, hi].

    The check is symbolic (continuous domain of f, f', ..., f^(order) and the
    zero sets of any sign/step functions) and numeric (finite real values on a
    dense grid), so both poles and kinks are caught. Theorem 1's bounds need C^3.

    Parameters
    ----------
    f : sympy.Expr
        The profile f(u), numeric apart from u.
    lo, hi : float
        The columns [px] the kernel sees.
    order : int
        Smoothness required.

    Raises
    ------
    ProfileError
        If f or one of its derivatives has a pole, a kink or a jump in [lo, hi], or is complex.
    """
    problem = _smoothness_problem(f, float(lo), float(hi), int(order))
    if problem is not None:
        raise ProfileError(problem)


@lru_cache(maxsize=256)
def _smoothness_problem(f: sp.Expr, lo: float, hi: float, order: int) -> str | None:
    """Why f is not C^order on [lo, hi] (None if it is); checked once per profile and range."""
    interval = sp.Interval(lo, hi)
    for n, d in enumerate(derivatives(f, order)):
        for atom in d.atoms(*_NONSMOOTH):
            if isinstance(atom, (sp.floor, sp.ceiling, sp.frac, sp.Piecewise)):
                return (f"profile {f} has a piecewise part ({atom.func.__name__}); the bounds of "
                        "Theorem 1 need f to be C^3 on the range the kernel sees")
            zeros = sp.solveset(atom.args[0], U, domain=interval)
            if zeros != sp.EmptySet:
                return (f"profile {f} is not C^3 on [{lo}, {hi}]: its derivative of order {n} "
                        f"jumps where {atom.args[0]} = 0 ({zeros}); move the kernel or the range")
        try:
            dom = continuous_domain(d, U, interval)
        except (NotImplementedError, ValueError, TypeError):
            dom = interval
        if dom != interval:
            return (f"profile {f} is not C^3 on [{lo}, {hi}]: derivative of order {n} "
                    f"is continuous only on {dom}")
    grid = np.linspace(lo, hi, 2049)
    for n, d in enumerate(derivatives(f, order)):
        fn = sp.lambdify(U, d.replace(sp.DiracDelta, lambda *a: sp.S.Zero), "numpy")
        with np.errstate(all="ignore"):
            vals = np.asarray(fn(grid.astype(complex)) + 0 * grid)
        if np.iscomplexobj(vals) and np.any(np.abs(vals.imag) > 0):
            return f"profile {f} takes complex values on [{lo}, {hi}]"
        if not np.all(np.isfinite(vals.real)):
            bad = grid[~np.isfinite(vals.real)][0]
            return (f"profile {f} (derivative of order {n}) is not finite at u = {bad:g} "
                    f"within [{lo}, {hi}]")
    return None


def sup_abs(expr: sp.Expr, lo: float, hi: float, n_grid: int = 4097) -> float:
    """sup of |expr(u)| over [lo, hi].

    Dense grid followed by a bounded local maximisation around the five best
    grid points, plus the end points; exact for constants and monotone pieces.

    Parameters
    ----------
    expr : sympy.Expr
        A function of u alone.
    lo, hi : float
        The interval.
    n_grid : int
        Points of the dense grid.

    Returns
    -------
    float
        The supremum (a tight lower estimate of it).

    Raises
    ------
    ProfileError
        If the interval is empty.
    """
    if lo > hi:
        raise ProfileError(f"empty interval [{lo}, {hi}]: the lower end must not exceed the upper")
    if not expr.has(U):
        return abs(float(expr))
    import scipy.optimize  # lazily: its import is slow and few commands need it

    fn = lambdify_u(expr)
    grid = np.linspace(lo, hi, n_grid)
    vals = np.abs(fn(grid))
    best = float(max(vals[0], vals[-1], vals.max()))
    h = (hi - lo) / (n_grid - 1)
    for i in np.argsort(vals)[-5:]:
        a, b = max(lo, grid[i] - h), min(hi, grid[i] + h)
        if b <= a:
            continue
        res = scipy.optimize.minimize_scalar(
            lambda s: -abs(float(fn(np.array([s]))[0])), bounds=(a, b), method="bounded",
            options={"xatol": 1e-10 * max(1.0, abs(b))},
        )
        best = max(best, -float(res.fun))
    return best


@lru_cache(maxsize=256)
def _interval_function(expr: sp.Expr, var: sp.Symbol) -> Callable[[Any], Any]:
    """expr as a function of mpmath intervals: hyperbolic functions rewritten in exp, constants exact."""
    import mpmath  # lazily, as scipy above

    iv = mpmath.iv
    e = expr.rewrite(sp.exp) if expr.has(sp.cosh, sp.sinh, sp.tanh, sp.sech, sp.csch, sp.coth) else expr
    ns = {"exp": iv.exp, "log": iv.log, "sqrt": iv.sqrt, "sin": iv.sin, "cos": iv.cos, "tan": iv.tan,
          "pi": iv.pi, "E": iv.e, "mpf": lru_cache(maxsize=None)(lambda t: iv.mpf(mpmath.mpf(t)))}
    return sp.lambdify(var, e, modules=[ns, "mpmath"])


def proved_sup_abs(expr: sp.Expr, var: sp.Symbol, lo: float, hi: float, rel_tol: float = 1e-3
                   ) -> tuple[float, float]:
    """Bounds on sup |expr| over [lo, hi] by interval arithmetic: lower <= sup <= upper, proved.

    Branch and bound: the interval [lo, hi] is cut into boxes; on each the enclosure of expr is
    the hull of its end points where the enclosure of expr' excludes 0 (monotone there), else the
    tighter of the natural and the mean-value enclosures (mpmath's outward-rounded intervals, the
    expression's constants exact). The box of the largest upper bound is halved until that bound
    is within ``rel_tol`` of the largest value found.

    Parameters
    ----------
    expr : sympy.Expr
        A function of ``var`` alone, built from +, *, powers, exp, log, sqrt, sin, cos, tan and
        the hyperbolic functions.
    var : sympy.Symbol
        Its variable.
    lo, hi : float
        The interval.
    rel_tol : float
        Relative gap between the bounds at which the bisection stops.

    Returns
    -------
    tuple of float
        (lower, upper): lower is attained at a point of [lo, hi] (up to rounding); upper is proved.

    Raises
    ------
    ProfileError
        If the interval is empty, or expr uses a function without an interval extension or is
        not finite on the interval.

    Examples
    --------
    >>> x = sp.Symbol("x")
    >>> low, up = proved_sup_abs(x * sp.exp(-x**2) - x, x, -1.0, 2.0)
    >>> bool(low <= 2 - 2 * math.exp(-4) <= up <= low * 1.001)
    True
    """
    import heapq

    import mpmath

    if lo > hi:
        raise ProfileError(f"empty interval [{lo}, {hi}]: the lower end must not exceed the upper")
    if not expr.has(var):
        return abs(float(expr)), abs(float(expr))
    iv = mpmath.iv

    def enc(a: float, b: float) -> tuple[float, float]:
        """(|expr| at the midpoint, a lower bound; sup |expr| over [a, b], an upper bound)."""
        m = 0.5 * (a + b)
        fm = f(iv.mpf(m))
        mid = float(mpmath.mpf(min(abs(fm.a), abs(fm.b))))
        dbox = df(iv.mpf([a, b]))
        if dbox.a > 0 or dbox.b < 0:  # monotone on the box: the end points bound it
            ends = [f(iv.mpf(a)), f(iv.mpf(b))]
            return max(mid, *(float(mpmath.mpf(min(abs(e.a), abs(e.b)))) for e in ends)), \
                max(float(mpmath.mpf(max(abs(e.a), abs(e.b)))) for e in ends)
        box = iv.mpf([a, b])
        nat, mv = f(box), fm + dbox * (box - m)
        up = min(max(abs(nat.a), abs(nat.b)), max(abs(mv.a), abs(mv.b)))
        return mid, float(up)

    try:
        f, df = _interval_function(expr, var), _interval_function(sp.diff(expr, var), var)
        edges = np.linspace(lo, hi, 9)
        heap: list[tuple[float, float, float]] = []
        best = 0.0
        for a, b in zip(edges[:-1], edges[1:]):
            low, up = enc(float(a), float(b))
            best = max(best, low)
            heapq.heappush(heap, (-up, float(a), float(b)))
        while len(heap) < MAX_BOXES and -heap[0][0] > best * (1 + rel_tol) + 1e-300:
            _, a, b = heapq.heappop(heap)
            m = 0.5 * (a + b)
            if not a < m < b:  # a box of one float: its bound is what it is
                heapq.heappush(heap, (-enc(a, b)[1], a, b))
                break
            for s, t in ((a, m), (m, b)):
                low, up = enc(s, t)
                best = max(best, low)
                heapq.heappush(heap, (-up, s, t))
    except (TypeError, ValueError, NotImplementedError, AttributeError, ZeroDivisionError) as exc:
        raise ProfileError(f"cannot bound |{expr}| on [{lo}, {hi}] by interval arithmetic: {exc}") from exc
    upper = -heap[0][0]
    if not math.isfinite(upper):
        raise ProfileError(f"|{expr}| is not bounded on [{lo}, {hi}] (interval enclosure {upper})")
    return best, upper


def symbolic_sup_affine(d: sp.Expr, half_width: sp.Expr) -> sp.Expr | None:
    """sup |c1 u + c0| over |u| <= half_width when d is affine in u.

    Parameters
    ----------
    d : sympy.Expr
        A derivative of the profile.
    half_width : sympy.Expr
        The half width of the interval (N_u in the paper's convention).

    Returns
    -------
    sympy.Expr or None
        |c0| + |c1| half_width; None when d is not affine in u.
    """
    poly = sp.Poly(d, U) if d.is_polynomial(U) else None
    if poly is None or poly.degree() > 1:
        return None
    c1 = poly.coeff_monomial(U)
    c0 = poly.coeff_monomial(1)
    return sp.Abs(c0) + sp.Abs(c1) * half_width


def profile_function(pattern: Pattern, order: int = 0) -> Callable[[Any], np.ndarray]:
    """The numeric f^(order)(u) of a pattern with every parameter valued.

    Parameters
    ----------
    pattern : Pattern
        The profile.
    order : int
        Derivative order.

    Returns
    -------
    callable
        u (array) -> f^(order)(u).
    """
    return lambdify_u(derivatives(pattern.numeric_expr(), order)[order])


def ideal_net_count(pattern: Pattern, kernel: Kernel, camera: Camera, x_start: Any,
                    x_end: Any) -> np.ndarray:
    """Exact ideal net count over windows: (1/C) sum_K w [f(u + mu_end) - f(u + mu_start)].

    The independent reference that Theorem 1 is checked against.

    Parameters
    ----------
    pattern : Pattern
        The profile f(u).
    kernel : Kernel
        The pixel kernel.
    camera : Camera
        Focal length, distance and contrast threshold.
    x_start, x_end : array_like
        Positions [m] at the start and end of each window (equal shapes).

    Returns
    -------
    numpy.ndarray
        Net counts per window, the shape of ``x_start``.
    """
    f = profile_function(pattern)
    g = camera.fx / camera.Z
    u = kernel.column_u()
    w = kernel.column_weights()
    mu0 = -g * np.asarray(x_start, dtype=float)[..., None]
    mu1 = -g * np.asarray(x_end, dtype=float)[..., None]
    return ((f(u + mu1) - f(u + mu0)) * w).sum(axis=-1) / camera.C


def first_order_rate(pattern: Pattern, kernel: Kernel, camera: Camera, x: Any, xdot: Any) -> np.ndarray:
    """Exact first-order rate (mu_dot / C) sum_K w f'(u + mu): the limit of N/dt as dt -> 0.

    Parameters
    ----------
    pattern : Pattern
        The profile f(u).
    kernel : Kernel
        The pixel kernel.
    camera : Camera
        Focal length, distance and contrast threshold.
    x, xdot : array_like
        Position [m] and velocity [m/s] (equal shapes).

    Returns
    -------
    numpy.ndarray
        Net event rate [counts/s].
    """
    f1 = profile_function(pattern, 1)
    g = camera.fx / camera.Z
    u = kernel.column_u()
    w = kernel.column_weights()
    mu = -g * np.asarray(x, dtype=float)[..., None]
    mudot = -g * np.asarray(xdot, dtype=float)
    return mudot * (f1(u + mu) * w).sum(axis=-1) / camera.C
