"""Event-rate estimator of Theorem 1 for any log-intensity profile f(u).

Under the ideal event model a pixel at column u emits (f(u + mu(t+dt)) -
f(u + mu(t))) / C net events over a window, where mu(t) = -(fx / Z) x(t) is the
pinhole image shift. Summing over the kernel and keeping the first-order part
gives the estimator (Theorem 1)

    M = -(N_u N_v fx / (C Z)) xdot f'(mu),

with the error bound |N_net - M dt| <= L_time dt^2 + L_space dt. This module
derives M, what it isolates, its lumped constant and the bounds symbolically
for any sympy f(u), and evaluates them numerically for a motion envelope.

Examples
--------
>>> from ebvs_cert.setup import Pattern
>>> d = derive_estimator(Pattern("-u**2/(2*sigma**2)", {"sigma": None}))
>>> d.isolates
x*xdot
>>> d.constant
-N_u*N_v*fx**2/(C*Z**2*sigma**2)
>>> derive_estimator(Pattern("k*u", {"k": None})).isolates
xdot
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np
import scipy.optimize
import sympy as sp
from sympy.calculus.util import continuous_domain

from ..exceptions import ProfileError
from ..setup import Camera, Kernel, Pattern, Setup, U

__all__ = [
    "X",
    "XDOT",
    "MotionEnvelope",
    "EstimatorDerivation",
    "EstimatorBounds",
    "derive_estimator",
    "estimator_bounds",
    "ideal_net_count",
    "first_order_rate",
    "estimator_function",
    "check_profile_smooth",
    "sup_abs",
    "RESERVED_NAMES",
]

X = sp.Symbol("x", real=True)
XDOT = sp.Symbol("xdot", real=True)
FX, ZS, CS = sp.symbols("fx Z C", positive=True)
NU, NV = sp.symbols("N_u N_v", positive=True)
S_U = sp.Symbol("S_u", real=True)  # first moment sum(w * u) of the kernel
W0 = sp.Symbol("W_0", positive=True)  # total weight sum(w)
DT, VMAX, AMAX = sp.symbols("dt v_max a_max", positive=True)
F1, F2, F3 = sp.symbols("F_1 F_2 F_3", nonnegative=True)

#: Names a profile's parameters may not take: they are the state, the time or
#: the camera/kernel symbols of the derivation.
RESERVED_NAMES = frozenset(
    {"x", "xdot", "t", "fx", "Z", "C", "N_u", "N_v", "S_u", "W_0", "dt", "v_max", "a_max"}
)

_NONSMOOTH = (sp.sign, sp.Heaviside, sp.DiracDelta, sp.floor, sp.ceiling, sp.frac, sp.Piecewise)


@dataclass(frozen=True)
class MotionEnvelope:
    """Motion the bounds are valid for: position range and speed/acceleration bounds."""

    x_min: float
    """Smallest position x [m]."""
    x_max: float
    """Largest position x [m]."""
    v_max: float
    """Bound on |xdot| [m/s]."""
    a_max: float
    """Bound on |xddot| [m/s^2]."""

    def __post_init__(self) -> None:
        for name in ("x_min", "x_max", "v_max", "a_max"):
            v = getattr(self, name)
            if not math.isfinite(v):
                raise ProfileError(f"MotionEnvelope.{name} must be finite, got {v}")
        if self.x_min > self.x_max:
            raise ProfileError(f"MotionEnvelope x_min={self.x_min} > x_max={self.x_max}")
        if self.v_max < 0 or self.a_max < 0:
            raise ProfileError("MotionEnvelope v_max and a_max must be >= 0")

    @classmethod
    def from_orbit(cls, a: float, omega: float, margin: float = 1.0) -> MotionEnvelope:
        """Envelope of x = a sin(omega t), scaled by ``margin``."""
        return cls(-margin * a, margin * a, margin * a * omega, margin * a * omega**2)


def _derivatives(f: sp.Expr, n: int = 3) -> list[sp.Expr]:
    out = [f]
    for _ in range(n):
        out.append(sp.diff(out[-1], U))
    return out


def _lambdify_u(expr: sp.Expr):
    """numpy function of u; DiracDelta terms are dropped (call after the smoothness check,
    which proves their arguments do not vanish on the range)."""
    expr = expr.replace(sp.DiracDelta, lambda *args: sp.S.Zero)
    fn = sp.lambdify(U, expr, "numpy")
    return lambda s: np.asarray(fn(s) + 0 * np.asarray(s), dtype=complex if expr.has(sp.I) else float)


def check_profile_smooth(f: sp.Expr, lo: float, hi: float, order: int = 3) -> None:
    """Raise :class:`ProfileError` unless f is real and C^order on [lo, hi].

    The check is symbolic (continuous domain of f, f', ..., f^(order) and the
    zero sets of any sign/step functions) and numeric (finite real values on a
    dense grid), so both poles and kinks are caught.
    """
    interval = sp.Interval(lo, hi)
    for n, d in enumerate(_derivatives(f, order)):
        for atom in d.atoms(*_NONSMOOTH):
            if isinstance(atom, (sp.floor, sp.ceiling, sp.frac, sp.Piecewise)):
                raise ProfileError(
                    f"profile {f} has a piecewise part ({atom.func.__name__}); the bounds of "
                    "Theorem 1 need f to be C^3 on the range the kernel sees"
                )
            zeros = sp.solveset(atom.args[0], U, domain=interval)
            if zeros != sp.EmptySet:
                raise ProfileError(
                    f"profile {f} is not C^3 on [{lo}, {hi}]: its derivative of order {n} "
                    f"jumps where {atom.args[0]} = 0 ({zeros}); move the kernel or the range"
                )
        try:
            dom = continuous_domain(d, U, interval)
        except (NotImplementedError, ValueError, TypeError):
            dom = interval
        if dom != interval:
            raise ProfileError(
                f"profile {f} is not C^3 on [{lo}, {hi}]: derivative of order {n} "
                f"is continuous only on {dom}"
            )
    grid = np.linspace(lo, hi, 2049)
    for n, d in enumerate(_derivatives(f, order)):
        fn = sp.lambdify(U, d.replace(sp.DiracDelta, lambda *a: sp.S.Zero), "numpy")
        with np.errstate(all="ignore"):
            vals = np.asarray(fn(grid.astype(complex)) + 0 * grid)
        if np.iscomplexobj(vals) and np.any(np.abs(vals.imag) > 0):
            raise ProfileError(f"profile {f} takes complex values on [{lo}, {hi}]")
        if not np.all(np.isfinite(vals.real)):
            bad = grid[~np.isfinite(vals.real)][0]
            raise ProfileError(
                f"profile {f} (derivative of order {n}) is not finite at u = {bad:g} "
                f"within [{lo}, {hi}]"
            )


def sup_abs(expr: sp.Expr, lo: float, hi: float, n_grid: int = 4097) -> float:
    """sup of |expr(u)| over [lo, hi].

    Dense grid followed by a bounded local maximisation around the five best
    grid points, plus the end points; exact for constants and monotone pieces.
    """
    if lo > hi:
        raise ValueError(f"empty interval [{lo}, {hi}]")
    if not expr.has(U):
        return abs(float(expr))
    fn = _lambdify_u(expr)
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


def _symbolic_sup_linear(d: sp.Expr, half_width: sp.Expr) -> sp.Expr | None:
    """sup |c1 u + c0| over |u| <= half_width when d is affine in u; else None."""
    poly = sp.Poly(d, U) if d.is_polynomial(U) else None
    if poly is None or poly.degree() > 1:
        return None
    c1 = poly.coeff_monomial(U)
    c0 = poly.coeff_monomial(1)
    return sp.Abs(c0) + sp.Abs(c1) * half_width


@dataclass(frozen=True)
class EstimatorDerivation:
    """Symbolic results of Theorem 1 for one profile (kernel sizes kept symbolic).

    Attributes
    ----------
    M : sympy.Expr
        Estimator -(N_u N_v fx/(C Z)) xdot f'(mu), mu = -fx x / Z, in x and xdot.
    constant, isolates : sympy.Expr
        ``M == constant * isolates`` with ``constant`` free of x and xdot.
    asymmetric_term : sympy.Expr
        Extra rate -(fx/(C Z)) xdot f''(mu) S_u of a kernel with first moment
        S_u = sum(w u) != 0; the paper's symmetric kernel has S_u = 0.
    weighted_M : sympy.Expr
        Estimator of a weighted kernel: W_0 = sum(w) replaces N_u N_v and the
        asymmetric term is added.
    L_time, L_space : sympy.Expr
        Theorem 1 bounds in F_1, F_2, F_3, v_max, a_max (paper form).
    eps_paper : sympy.Expr or None
        (L_time dt + L_space) / |constant| with F_n taken as sup |f^(n)| over
        |u| <= N_u (the convention that gives the paper's eps_q, F1 = N_u/sigma^2),
        when that sup is available in closed form.
    """

    profile: sp.Expr
    M: sp.Expr
    constant: sp.Expr
    isolates: sp.Expr
    asymmetric_term: sp.Expr
    weighted_M: sp.Expr
    L_time: sp.Expr
    L_space: sp.Expr
    eps_paper: sp.Expr | None
    F_paper: tuple[sp.Expr | None, sp.Expr | None, sp.Expr | None]

    def to_dict(self) -> dict[str, Any]:
        return {
            "profile": str(self.profile),
            "M": str(self.M),
            "constant": str(self.constant),
            "isolates": str(self.isolates),
            "asymmetric_term": str(self.asymmetric_term),
            "weighted_M": str(self.weighted_M),
            "L_time": str(self.L_time),
            "L_space": str(self.L_space),
            "eps_paper": None if self.eps_paper is None else str(self.eps_paper),
        }


@lru_cache(maxsize=128)
def derive_estimator(pattern: Pattern) -> EstimatorDerivation:
    """Derive the Theorem 1 estimator of ``pattern`` symbolically.

    Parameters of the pattern stay symbolic; the camera (fx, Z, C) and kernel
    (N_u, N_v) are the symbols ``fx, Z, C, N_u, N_v``.
    """
    f = pattern.expr
    bad = {s.name for s in f.free_symbols} & RESERVED_NAMES
    if bad:
        raise ProfileError(
            f"profile {f} must be a function of u alone; it uses the reserved name(s) "
            f"{sorted(bad)} (state, time or camera symbols)"
        )
    d1, d2, d3 = _derivatives(f)[1:]
    mu = -FX * X / ZS
    muf1 = sp.simplify(d1.subs(U, mu))
    muf2 = sp.simplify(d2.subs(U, mu))
    M = sp.simplify(-(NU * NV * FX / (CS * ZS)) * XDOT * muf1)
    if M == 0:
        raise ProfileError(f"profile {f} gives a zero estimator (f' vanishes identically)")
    constant, isolates = M.as_independent(X, XDOT, as_Add=False)
    asym = sp.simplify(-(FX / (CS * ZS)) * XDOT * muf2 * S_U)
    weighted = sp.simplify(-(FX / (CS * ZS)) * XDOT * (W0 * muf1 + S_U * muf2))
    L_time = (NU * NV / (2 * CS)) * (F2 * (FX * VMAX / ZS) ** 2 + F1 * (FX * AMAX / ZS))
    L_space = (NU * NV / CS) * (NU**2 / 8) * (FX * VMAX / ZS) * F3
    F_paper = tuple(_symbolic_sup_linear(d, NU) for d in (d1, d2, d3))
    eps = None
    if all(Fp is not None for Fp in F_paper):
        subs = {F1: F_paper[0], F2: F_paper[1], F3: F_paper[2]}
        eps = sp.simplify((L_time.subs(subs) * DT + L_space.subs(subs) * DT) / sp.Abs(constant))
        eps = sp.simplify(sp.expand(eps))
    return EstimatorDerivation(
        profile=f,
        M=M,
        constant=constant,
        isolates=isolates,
        asymmetric_term=asym,
        weighted_M=weighted,
        L_time=L_time,
        L_space=L_space,
        eps_paper=eps,
        F_paper=F_paper,
    )


@dataclass(frozen=True)
class EstimatorBounds:
    """Numeric Theorem 1 bounds of one kernel over one pattern for one envelope.

    ``L_time`` and ``L_space`` use F_n over the pixels the kernel actually sees;
    ``L_space_tight`` replaces N_u N_v N_u^2/8 by sum(|w| u^2)/2. ``eps`` is
    (L_time dt + L_space) / |constant|: the bound on the error of the isolated
    quantity (x xdot, xdot, ...). ``*_paper`` use the paper's simplified
    F_n = sup |f^(n)| over |u| <= N_u.
    """

    u_seen: tuple[float, float]
    F: tuple[float, float, float]
    F_paper: tuple[float, float, float]
    L_time: float
    L_space: float
    L_space_tight: float
    constant: float
    eps: float
    eps_paper: float
    first_moment: float
    total_weight: float
    dt: float
    status: str = field(default="ok")

    def bound(self, dt: float | None = None) -> float:
        """L_time dt^2 + L_space_tight dt: the bound on |N_net - M dt| per window."""
        dt = self.dt if dt is None else dt
        return self.L_time * dt**2 + self.L_space_tight * dt

    def to_dict(self) -> dict[str, Any]:
        return {
            "u_seen": list(self.u_seen),
            "F1": self.F[0], "F2": self.F[1], "F3": self.F[2],
            "F1_paper": self.F_paper[0], "F2_paper": self.F_paper[1], "F3_paper": self.F_paper[2],
            "L_time": self.L_time,
            "L_space": self.L_space,
            "L_space_tight": self.L_space_tight,
            "constant": self.constant,
            "eps": self.eps,
            "eps_paper": self.eps_paper,
            "first_moment": self.first_moment,
            "total_weight": self.total_weight,
            "dt": self.dt,
            "status": self.status,
        }


def _mu_range(camera: Camera, env: MotionEnvelope) -> tuple[float, float]:
    k = camera.fx / camera.Z
    return -k * env.x_max, -k * env.x_min


def _seen_interval(
    pattern: Pattern, kernel: Kernel, camera: Camera, env: MotionEnvelope
) -> tuple[float, float]:
    u = kernel.column_u()
    mu_lo, mu_hi = _mu_range(camera, env)
    lo, hi = float(u.min() + mu_lo), float(u.max() + mu_hi)
    plo, phi = pattern.u_range
    if lo < plo or hi > phi:
        raise ProfileError(
            f"over the motion envelope the kernel sees columns [{lo:.1f}, {hi:.1f}] px, "
            f"outside the pattern's range [{plo:.1f}, {phi:.1f}] px; widen the pattern, "
            "reduce the amplitude or increase Z"
        )
    return lo, hi


def _numeric_subs(camera: Camera, kernel: Kernel) -> dict[sp.Symbol, float]:
    return {FX: camera.fx, ZS: camera.Z, CS: camera.C, NU: kernel.nu, NV: kernel.nv}


def _param_subs(pattern: Pattern) -> dict[sp.Symbol, float]:
    values = pattern.param_dict
    return {sym: values[name] for name, sym in pattern.symbols().items() if values[name] is not None}


def estimator_bounds(
    pattern: Pattern,
    kernel: Kernel,
    camera: Camera,
    envelope: MotionEnvelope,
    dt: float,
) -> EstimatorBounds:
    """Evaluate Theorem 1's bounds and normalised error for a concrete setup.

    Raises
    ------
    KernelError
        If the kernel does not fit the sensor.
    ProfileError
        If the kernel sees columns outside the pattern, or f is not C^3 there.
    """
    if not (dt > 0 and math.isfinite(dt)):
        raise ProfileError(f"window dt must be positive, got {dt}")
    kernel.pixel_box(camera)
    f = pattern.numeric_expr()
    lo, hi = _seen_interval(pattern, kernel, camera, envelope)
    check_profile_smooth(f, lo, hi)
    d = _derivatives(f)
    F = tuple(sup_abs(d[n], lo, hi) for n in (1, 2, 3))
    F_paper = tuple(sup_abs(d[n], -kernel.nu, kernel.nu) for n in (1, 2, 3))
    wabs = np.abs(kernel.weight_array()).sum(axis=0)
    W_abs = float(wabs.sum())
    u = kernel.column_u()
    g = camera.fx / camera.Z

    def lt(Fs):
        return (W_abs / (2 * camera.C)) * (Fs[1] * (g * envelope.v_max) ** 2 + Fs[0] * g * envelope.a_max)

    def ls(Fs):
        return (W_abs / camera.C) * (kernel.nu**2 / 8) * (g * envelope.v_max) * Fs[2]

    ls_tight = float((wabs * u**2).sum() / 2 / camera.C * g * envelope.v_max * F[2])
    deriv = derive_estimator(pattern)
    const = deriv.constant.subs(_numeric_subs(camera, kernel)).subs(_param_subs(pattern))
    try:
        cval = float(const)
    except TypeError as exc:
        raise ProfileError(f"lumped constant {const} is not numeric: give every parameter a value") from exc
    status = "ok"
    if not kernel.symmetric:
        status = (
            f"kernel not symmetric: first moment sum(w u) = {kernel.first_moment:.4g} px adds "
            "the rate -(fx/(C Z)) xdot f''(mu) sum(w u) to the estimator (reported, not dropped)"
        )
    L_time = lt(F)
    return EstimatorBounds(
        u_seen=(lo, hi),
        F=F,
        F_paper=F_paper,
        L_time=L_time,
        L_space=ls(F),
        L_space_tight=ls_tight,
        constant=cval,
        eps=(L_time * dt + ls(F)) / abs(cval) if cval else math.inf,
        eps_paper=(lt(F_paper) * dt + ls(F_paper)) / abs(cval) if cval else math.inf,
        first_moment=kernel.first_moment,
        total_weight=kernel.total_weight,
        dt=dt,
        status=status,
    )


def _profile_fn(pattern: Pattern, order: int = 0):
    return _lambdify_u(_derivatives(pattern.numeric_expr(), order)[order])


def ideal_net_count(pattern: Pattern, kernel: Kernel, camera: Camera, x_start, x_end) -> np.ndarray:
    """Exact ideal net count over windows: (1/C) sum_K w [f(u + mu_end) - f(u + mu_start)].

    ``x_start`` and ``x_end`` are the positions [m] at the start and end of each
    window (arrays of equal shape).
    """
    f = _profile_fn(pattern)
    g = camera.fx / camera.Z
    u = kernel.column_u()
    w = kernel.column_weights()
    mu0 = -g * np.asarray(x_start, dtype=float)[..., None]
    mu1 = -g * np.asarray(x_end, dtype=float)[..., None]
    return ((f(u + mu1) - f(u + mu0)) * w).sum(axis=-1) / camera.C


def first_order_rate(pattern: Pattern, kernel: Kernel, camera: Camera, x, xdot) -> np.ndarray:
    """Exact first-order rate (mu_dot / C) sum_K w f'(u + mu): the limit of N/dt as dt -> 0."""
    f1 = _profile_fn(pattern, 1)
    g = camera.fx / camera.Z
    u = kernel.column_u()
    w = kernel.column_weights()
    mu = -g * np.asarray(x, dtype=float)[..., None]
    mudot = -g * np.asarray(xdot, dtype=float)
    return mudot * (f1(u + mu) * w).sum(axis=-1) / camera.C


def estimator_function(pattern: Pattern, kernel: Kernel, camera: Camera, include_asymmetric: bool = True):
    """Numeric M(x, xdot) of Theorem 1 for this kernel (weighted, with the asymmetric term)."""
    deriv = derive_estimator(pattern)
    expr = deriv.weighted_M if include_asymmetric else deriv.M
    subs = _numeric_subs(camera, kernel)
    subs.update({W0: kernel.total_weight, S_U: kernel.first_moment})
    subs.update(_param_subs(pattern))
    e = expr.subs(subs)
    if not include_asymmetric:
        e = e * kernel.total_weight / (kernel.nu * kernel.nv)
    fn = sp.lambdify((X, XDOT), e, "numpy")
    return lambda x, xdot: np.asarray(fn(np.asarray(x, float), np.asarray(xdot, float)) + 0.0 * np.asarray(x, float), dtype=float)


def theoretical_alphas(setup: Setup) -> tuple[float, float]:
    """alpha_q = 1 / (C_q dt), alpha_l = 1 / (C_l dt) from Theorem 1's lumped constants.

    Parameters
    ----------
    setup : Setup
        Patterns, kernels, camera and window of the loop.

    Returns
    -------
    tuple of float
        (alpha_q [m^2/s per count], alpha_l [m/s per count]): the counts of one window
        times these give the estimates of x xdot and xdot.
    """
    env = MotionEnvelope.from_orbit(setup.orbit.a, setup.orbit.omega)
    dt = setup.control.dt
    bq = estimator_bounds(setup.pattern_q, setup.kernel_q, setup.camera, env, dt)
    bl = estimator_bounds(setup.pattern_l, setup.kernel_l, setup.camera, env, dt)
    return 1.0 / (bq.constant * dt), 1.0 / (bl.constant * dt)


def resolve_alphas(setup: Setup, alpha_q: float | None = None, alpha_l: float | None = None,
                   fallback: Callable[[], tuple[float, float]] | None = None) -> tuple[float, float]:
    """The count-to-estimate constants of a loop: given, calibrated in the setup, or derived.

    Parameters
    ----------
    setup : Setup
        Its ``control.alpha_q`` / ``alpha_l`` are used where ``alpha_q`` / ``alpha_l`` are None.
    alpha_q, alpha_l : float, optional
        Explicit values, which win.
    fallback : callable, optional
        Gives (alpha_q, alpha_l) for what is still missing (e.g. a calibration run);
        by default :func:`theoretical_alphas` (Theorem 1).

    Returns
    -------
    tuple of float
        (alpha_q, alpha_l).
    """
    aq = alpha_q if alpha_q is not None else setup.control.alpha_q
    al = alpha_l if alpha_l is not None else setup.control.alpha_l
    if aq is None or al is None:
        tq, tl = (fallback or (lambda: theoretical_alphas(setup)))()
        aq = tq if aq is None else aq
        al = tl if al is None else al
    return aq, al
