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
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np
import sympy as sp

from ..exceptions import ProfileError
from ..setup import Camera, Kernel, Pattern, Setup, U
from .alphas import resolve_alphas  # noqa: F401  (its home before model.alphas)
from .profile import (
    MotionEnvelope,
    check_profile_smooth,
    derivatives,
    first_order_rate,
    ideal_net_count,
    proved_sup_abs,
    sup_abs,
    symbolic_sup_affine,
)

__all__ = ["X", "XDOT", "MotionEnvelope", "EstimatorDerivation", "EstimatorBounds", "derive_estimator",
           "estimate_target", "estimator_bounds", "ideal_net_count", "first_order_rate", "estimator_function",
           "check_profile_smooth", "sup_abs", "RESERVED_NAMES"]

X = sp.Symbol("x", real=True)
XDOT = sp.Symbol("xdot", real=True)
FX, ZS, CS = sp.symbols("fx Z C", positive=True)
NU, NV = sp.symbols("N_u N_v", positive=True)
S_U = sp.Symbol("S_u", real=True)  # first moment sum(w * u) of the kernel
W0 = sp.Symbol("W_0", positive=True)  # total weight sum(w)
DT, VMAX, AMAX = sp.symbols("dt v_max a_max", positive=True)
F1, F2, F3 = sp.symbols("F_1 F_2 F_3", nonnegative=True)

#: Symbols of the derivation by name, so that its text reads back to the same expressions.
DERIVATION_SYMBOLS: dict[str, sp.Symbol] = {
    s.name: s for s in (X, XDOT, FX, ZS, CS, NU, NV, S_U, W0, DT, VMAX, AMAX, F1, F2, F3, U)
}

#: A numeric function of (x, xdot) on scalars or arrays.
StateFunction = Callable[[Any, Any], np.ndarray]

#: Names a profile's parameters may not take: they are the state, the time or
#: the camera/kernel symbols of the derivation.
RESERVED_NAMES = frozenset(
    {"x", "xdot", "t", "fx", "Z", "C", "N_u", "N_v", "S_u", "W_0", "dt", "v_max", "a_max"}
)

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
    F_paper : tuple of (sympy.Expr or None)
        Those closed-form sups of the first three derivatives (None where not available).

    Examples
    --------
    >>> from ebvs_cert.setup import Pattern
    >>> d = derive_estimator(Pattern("k*u", {"k": None}))
    >>> EstimatorDerivation.from_dict(d.to_dict()) == d
    True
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
        """The derivation as text, JSON-ready.

        Returns
        -------
        dict
            Each expression as its sympy string; :meth:`from_dict` reads it back.
        """
        names = ("profile", "M", "constant", "isolates", "asymmetric_term", "weighted_M", "L_time", "L_space")
        return {**{k: str(getattr(self, k)) for k in names},
                "eps_paper": None if self.eps_paper is None else str(self.eps_paper),
                "F_paper": [None if e is None else str(e) for e in self.F_paper]}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> EstimatorDerivation:
        """Read back :meth:`to_dict`; the derivation's symbols keep their assumptions.

        Parameters
        ----------
        data : mapping
            As :meth:`to_dict` returns it.

        Returns
        -------
        EstimatorDerivation
            Equal to the one written (pattern parameters are positive symbols).
        """
        fp = list(data.get("F_paper", (None, None, None)))
        return cls(
            profile=_read_expr(data["profile"]), M=_read_expr(data["M"]),
            constant=_read_expr(data["constant"]), isolates=_read_expr(data["isolates"]),
            asymmetric_term=_read_expr(data["asymmetric_term"]),
            weighted_M=_read_expr(data["weighted_M"]), L_time=_read_expr(data["L_time"]),
            L_space=_read_expr(data["L_space"]), eps_paper=_read_optional(data.get("eps_paper")),
            F_paper=(_read_optional(fp[0]), _read_optional(fp[1]), _read_optional(fp[2])),
        )


def _read_expr(text: str) -> sp.Expr:
    """An expression of the derivation from its text: its own symbols, parameters positive."""
    names = set(re.findall(r"[A-Za-z_][A-Za-z_0-9]*", text))
    local: dict[str, Any] = {n: DERIVATION_SYMBOLS.get(n, sp.Symbol(n, positive=True)) for n in names}
    for fn in ("sin", "cos", "tan", "exp", "log", "sqrt", "Abs", "tanh", "sinh", "cosh", "atan", "pi", "E",
               "sign", "Heaviside", "DiracDelta", "I"):
        local.pop(fn, None)
    return sp.sympify(text, locals=local)


def _read_optional(text: str | None) -> sp.Expr | None:
    return None if text is None else _read_expr(text)


@lru_cache(maxsize=128)
def derive_estimator(pattern: Pattern) -> EstimatorDerivation:
    """Derive the Theorem 1 estimator of ``pattern`` symbolically.

    Parameters of the pattern stay symbolic; the camera (fx, Z, C) and kernel
    (N_u, N_v) are the symbols ``fx, Z, C, N_u, N_v``.

    Parameters
    ----------
    pattern : Pattern
        The profile f(u) (results are cached per pattern).

    Returns
    -------
    EstimatorDerivation
        M = -(N_u N_v fx / (C Z)) xdot f'(mu) of Theorem 1, what it isolates, its lumped
        constant and the error bounds.

    Raises
    ------
    ProfileError
        If the profile uses a reserved name or gives a zero estimator.
    """
    f = pattern.symbolic
    bad = {s.name for s in f.free_symbols} & RESERVED_NAMES
    if bad:
        raise ProfileError(
            f"profile {f} must be a function of u alone; it uses the reserved name(s) "
            f"{sorted(bad)} (state, time or camera symbols)"
        )
    d1, d2, d3 = derivatives(f)[1:]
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
    F_paper = (symbolic_sup_affine(d1, NU), symbolic_sup_affine(d2, NU), symbolic_sup_affine(d3, NU))
    eps = None
    if F_paper[0] is not None and F_paper[1] is not None and F_paper[2] is not None:
        subs = {F1: F_paper[0], F2: F_paper[1], F3: F_paper[2]}
        eps = sp.simplify((L_time.subs(subs) * DT + L_space.subs(subs) * DT) / sp.Abs(constant))
        eps = sp.simplify(sp.expand(eps))
    return EstimatorDerivation(profile=f, M=M, constant=constant, isolates=isolates, asymmetric_term=asym,
                               weighted_M=weighted, L_time=L_time, L_space=L_space, eps_paper=eps,
                               F_paper=F_paper)


#: The numeric fields of :class:`EstimatorBounds` written as they are.
_BOUND_FIELDS = ("L_time", "L_space", "L_space_tight", "constant", "eps", "eps_paper", "first_moment",
                 "total_weight", "dt")


@dataclass(frozen=True)
class EstimatorBounds:
    """Numeric Theorem 1 bounds of one kernel over one pattern for one envelope.

    ``L_time`` and ``L_space`` use F_n over the pixels the kernel actually sees;
    ``L_space_tight`` replaces N_u N_v N_u^2/8 by sum(|w| u^2)/2. ``eps`` is
    (L_time dt + L_space) / |constant| + ``approx``: the bound on the error of the
    estimate as the quantity the law takes it for (``target``: x xdot, xdot), where
    ``approx`` is the sup over the envelope of |isolates - target| (zero when the
    profile isolates its target exactly, as the paper's do). ``*_paper`` use the
    paper's simplified F_n = sup |f^(n)| over |u| <= N_u.

    Attributes
    ----------
    u_seen : tuple of float
        Columns [px] the kernel sees over the envelope.
    F, F_paper : tuple of float
        sup |f^(n)|, n = 1, 2, 3, over the seen columns, and over |u| <= N_u.
    L_time, L_space, L_space_tight : float
        Theorem 1's constants [counts/s^2 and counts/s].
    constant : float
        The lumped constant of M = constant * isolates.
    eps, eps_paper : float
        Normalised error bounds of the isolated quantity.
    first_moment, total_weight : float
        sum(w u) [px] and sum(w) of the kernel.
    dt : float
        Counting window [s].
    status : str
        "ok", or why the kernel's estimate carries an extra term.
    approx : float
        Proved bound on sup |isolates - target| over the envelope (target's units): a window's
        estimate errs against the target by at most bound(dt) / (|constant| dt) + approx.
    target : str
        What the law takes the estimate for (:func:`estimate_target`).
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
    approx: float = 0.0
    target: str = ""

    def bound(self, dt: float | None = None) -> float:
        """L_time dt^2 + L_space_tight dt: Theorem 1's bound on |N_net - M dt| per window.

        Parameters
        ----------
        dt : float, optional
            Window [s]; the one the bounds were computed for by default.

        Returns
        -------
        float
            The bound [counts].
        """
        dt = self.dt if dt is None else dt
        return self.L_time * dt**2 + self.L_space_tight * dt

    def to_dict(self) -> dict[str, Any]:
        """The bounds as plain numbers, JSON-ready.

        Returns
        -------
        dict
            One key per field, F and F_paper split into F1..F3 and F1_paper..F3_paper.
        """
        return {"u_seen": list(self.u_seen), **{f"F{i + 1}": self.F[i] for i in range(3)},
                **{f"F{i + 1}_paper": self.F_paper[i] for i in range(3)},
                **{k: getattr(self, k) for k in _BOUND_FIELDS + ("status", "approx", "target")}}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> EstimatorBounds:
        """Read back :meth:`to_dict`.

        Parameters
        ----------
        data : mapping
            As :meth:`to_dict` returns it.

        Returns
        -------
        EstimatorBounds
            Equal to the one written.
        """
        lo, hi = data["u_seen"]
        F = tuple(float(data[f"F{i}"]) for i in (1, 2, 3))
        Fp = tuple(float(data[f"F{i}_paper"]) for i in (1, 2, 3))
        return cls(u_seen=(float(lo), float(hi)), F=F, F_paper=Fp,  # type: ignore[arg-type]
                   **{k: float(data[k]) for k in _BOUND_FIELDS}, status=str(data.get("status", "ok")),
                   approx=float(data.get("approx", 0.0)), target=str(data.get("target", "")))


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
    out: dict[sp.Symbol, float] = {}
    for name, sym in pattern.symbols().items():
        v = values[name]
        if v is not None:
            out[sym] = v
    return out


def estimate_target(pattern: Pattern) -> sp.Expr:
    """What the law takes the pattern's estimate for: the monomial x^n xdot leading its isolates at x = 0.

    The estimate (counts over ``constant dt``) is ``isolates`` = xdot phi(x); the law uses it as
    x^n xdot, n the order of phi at x = 0, whatever phi's leading coefficient (so a gain error
    is part of the approximation error). x xdot for a Gaussian bump, xdot for a tanh ramp.

    Parameters
    ----------
    pattern : Pattern
        The profile f(u).

    Returns
    -------
    sympy.Expr
        ``x*xdot``, ``xdot`` or another x^n xdot.

    Raises
    ------
    ProfileError
        If phi has no leading power of x at x = 0 (e.g. |x| or a pole there).

    Examples
    --------
    >>> estimate_target(Pattern("A*exp(-u**2/(2*s**2))", {"A": 9.0, "s": 1e3}))
    x*xdot
    """
    phi = derive_estimator(pattern).isolates / XDOT  # M is xdot f'(mu(x)) times a constant
    phi = sp.simplify(phi) if phi.has(XDOT) else phi
    try:
        mono = phi.as_leading_term(X).as_independent(X, as_Add=False)[1]
    except (NotImplementedError, ValueError, TypeError):
        mono = None
    n = sp.degree(mono, X) if mono is not None and mono.is_polynomial(X) else None
    if n is None or mono != X**n:
        raise ProfileError(f"the estimate xdot*({phi}) has no leading power of x at x = 0 (got {mono})")
    return X**n * XDOT


@lru_cache(maxsize=128)
def _approx_expr(pattern: Pattern, camera: Camera, kernel: Kernel) -> tuple[sp.Expr | None, sp.Expr | None]:
    """(target, (isolates - target) / xdot in x in numbers), or (None, None) without a target."""
    try:
        target = estimate_target(pattern)
    except ProfileError:
        return None, None
    e = derive_estimator(pattern).isolates / XDOT - target / XDOT
    e = e.subs(_numeric_subs(camera, kernel)).subs(_param_subs(pattern))
    e = sp.simplify(e) if e.has(XDOT) else e
    return (target, e) if e.free_symbols <= {X} else (None, None)


def estimator_bounds(
    pattern: Pattern,
    kernel: Kernel,
    camera: Camera,
    envelope: MotionEnvelope,
    dt: float,
) -> EstimatorBounds:
    """Evaluate Theorem 1's bounds and normalised error for a concrete setup.

    Parameters
    ----------
    pattern : Pattern
        The profile f(u), every parameter with a value.
    kernel : Kernel
        The pixel kernel.
    camera : Camera
        Focal length, distance and contrast threshold.
    envelope : MotionEnvelope
        The motion the bounds hold for.
    dt : float
        Counting window [s].

    Returns
    -------
    EstimatorBounds
        F_n, L_time, L_space, the lumped constant, the approximation error of the estimate
        against what the law takes it for (sup over the envelope, proved by interval
        arithmetic) and the normalised error eps, which includes it.

    Raises
    ------
    KernelError
        If the kernel does not fit the sensor.
    ProfileError
        If the kernel sees columns outside the pattern, f is not C^3 there, or its
        approximation error has no interval extension (:func:`~.profile.proved_sup_abs`).
    """
    if not (dt > 0 and math.isfinite(dt)):
        raise ProfileError(f"window dt must be positive, got {dt}")
    kernel.pixel_box(camera)
    f = pattern.numeric_expr()
    lo, hi = _seen_interval(pattern, kernel, camera, envelope)
    check_profile_smooth(f, lo, hi)
    d = derivatives(f)
    F = (sup_abs(d[1], lo, hi), sup_abs(d[2], lo, hi), sup_abs(d[3], lo, hi))
    F_paper = (sup_abs(d[1], -kernel.nu, kernel.nu), sup_abs(d[2], -kernel.nu, kernel.nu),
               sup_abs(d[3], -kernel.nu, kernel.nu))
    wabs = np.abs(kernel.weight_array()).sum(axis=0)
    W_abs = float(wabs.sum())
    u = kernel.column_u()
    g = camera.fx / camera.Z

    def lt(Fs: tuple[float, float, float]) -> float:
        return (W_abs / (2 * camera.C)) * (Fs[1] * (g * envelope.v_max) ** 2 + Fs[0] * g * envelope.a_max)

    def ls(Fs: tuple[float, float, float]) -> float:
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
    target, err, x_range = *_approx_expr(pattern, camera, kernel), (envelope.x_min, envelope.x_max)
    if err is None:
        status = (("" if status == "ok" else status + "; ")
                  + "no x^n xdot leads the estimate at x = 0: the bounds are against what it isolates")
    approx = 0.0 if err is None or err == 0 else envelope.v_max * proved_sup_abs(err, X, *x_range)[1]
    return EstimatorBounds(
        u_seen=(lo, hi), F=F, F_paper=F_paper, L_time=L_time, L_space=ls(F), L_space_tight=ls_tight,
        constant=cval, eps=(L_time * dt + ls(F)) / abs(cval) + approx if cval else math.inf,
        eps_paper=(lt(F_paper) * dt + ls(F_paper)) / abs(cval) + approx if cval else math.inf,
        first_moment=kernel.first_moment, total_weight=kernel.total_weight, dt=dt, status=status,
        approx=approx, target="" if target is None else str(target))


def estimator_function(pattern: Pattern, kernel: Kernel, camera: Camera,
                       include_asymmetric: bool = True) -> StateFunction:
    """Numeric M(x, xdot) of Theorem 1 for this kernel (weighted, with the asymmetric term).

    Parameters
    ----------
    pattern : Pattern
        The profile f(u), every parameter with a value.
    kernel : Kernel
        The pixel kernel (its weights and first moment enter).
    camera : Camera
        Focal length, distance and contrast threshold.
    include_asymmetric : bool
        Add the rate of a kernel whose first moment sum(w u) is not zero.

    Returns
    -------
    callable
        ``M(x, xdot)`` [counts/s] on scalars or arrays.
    """
    deriv = derive_estimator(pattern)
    expr = deriv.weighted_M if include_asymmetric else deriv.M
    subs = _numeric_subs(camera, kernel)
    subs.update({W0: kernel.total_weight, S_U: kernel.first_moment})
    subs.update(_param_subs(pattern))
    e = expr.subs(subs)
    if not include_asymmetric:
        e = e * kernel.total_weight / (kernel.nu * kernel.nv)
    fn = sp.lambdify((X, XDOT), e, "numpy")

    def M(x: Any, xdot: Any) -> np.ndarray:
        xa = np.asarray(x, float)
        return np.asarray(fn(xa, np.asarray(xdot, float)) + 0.0 * xa, dtype=float)

    return M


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
