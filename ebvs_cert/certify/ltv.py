"""Periodic linear systems xdot = A(t) x + B d and their Floquet analysis.

A :class:`PeriodicSystem` takes A(t) as a sympy matrix in ``t`` or as a Python
callable with a stated period, of any dimension. When A(t) is a trigonometric
polynomial in theta = 2 pi t / T (the paper's linearisation, Mathieu, random
test systems) its exact Fourier coefficients are kept: the SDP certificate of
:mod:`ebvs_cert.lyapunov` needs them to prove its inequalities for every t.

Floquet analysis integrates the transition matrix with DOP853 at
``rtol = 1e-11, atol = 1e-13`` (segment by segment across declared
breakpoints), and checks Liouville's formula det M = exp(int_0^T tr A dt).

Examples
--------
>>> import sympy as sp
>>> t = sp.Symbol("t", real=True)
>>> sys = PeriodicSystem.from_sympy(sp.Matrix([[-1 + sp.cos(t), 0], [0, -2]]), 2 * sp.pi)
>>> fl = floquet(sys)
>>> round(fl.rate, 6)          # the slowest mode decays at the mean rate 1
1.0
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.integrate
import sympy as sp

from ..exceptions import PeriodicSystemError

__all__ = [
    "TrigMatrix",
    "PeriodicSystem",
    "FloquetResult",
    "floquet",
    "transition_grid",
    "kappa_star",
    "trig_coefficients_symbolic",
    "RTOL",
    "ATOL",
]

RTOL = 1e-11
ATOL = 1e-13
T_SYM = sp.Symbol("t", real=True)


@dataclass(frozen=True)
class TrigMatrix:
    """Real matrix trigonometric polynomial M(theta) = C0 + sum_k (Cc[k] cos k theta + Cs[k] sin k theta).

    ``cos`` and ``sin`` have shape (d, r, c) for harmonics 1..d.
    """

    c0: np.ndarray
    cos: np.ndarray
    sin: np.ndarray

    @property
    def degree(self) -> int:
        return self.cos.shape[0]

    def __call__(self, theta) -> np.ndarray:
        if np.ndim(theta) == 0:  # the integrator's hot path: one time at a time
            if self.degree == 0:
                return self.c0
            th = float(theta)
            out = self.c0 + math.cos(th) * self.cos[0] + math.sin(th) * self.sin[0]
            for k in range(2, self.degree + 1):
                out += math.cos(k * th) * self.cos[k - 1] + math.sin(k * th) * self.sin[k - 1]
            return out
        th = np.atleast_1d(np.asarray(theta, dtype=float))
        k = np.arange(1, self.degree + 1)
        c = np.cos(np.multiply.outer(th, k))
        s = np.sin(np.multiply.outer(th, k))
        return self.c0 + np.einsum("tk,kij->tij", c, self.cos) + np.einsum("tk,kij->tij", s, self.sin)

    def derivative_norm_bound(self) -> float:
        """Bound on sup_theta ||dM/dtheta||_2 from the coefficients."""
        k = np.arange(1, self.degree + 1)
        return float(sum(kk * (np.linalg.norm(a, 2) + np.linalg.norm(b, 2))
                         for kk, a, b in zip(k, self.cos, self.sin)))

    def sup_norm_bound(self) -> float:
        return float(np.linalg.norm(self.c0, 2) + sum(
            np.linalg.norm(a, 2) + np.linalg.norm(b, 2) for a, b in zip(self.cos, self.sin)))


def _trig_coefficients(entry: sp.Expr, theta: sp.Symbol, numeric: bool = True):
    """Coefficients c_k of entry = sum c_k exp(i k theta); None if not a trig polynomial.

    With ``numeric=False`` the coefficients stay sympy expressions (parameters kept).
    """
    e = sp.expand(sp.expand(entry.rewrite(sp.exp)), power_exp=True)
    coeffs: dict[int, Any] = {}
    for term in sp.Add.make_args(e):
        if term == 0:
            continue
        c, rest = term.as_independent(theta, as_Add=False)
        if rest == 1:
            k = 0
        else:
            rest = sp.powsimp(rest, combine="exp")
            if not isinstance(rest, sp.exp):
                return None
            ratio = sp.simplify(rest.args[0] / (sp.I * theta))
            if not (ratio.is_number and ratio.is_integer):
                try:
                    r = complex(ratio)
                except TypeError:
                    return None
                if abs(r.imag) > 1e-9 or abs(r.real - round(r.real)) > 1e-9:
                    return None
                ratio = int(round(r.real))
            k = int(ratio)
        if numeric:
            try:
                c = complex(c)
            except TypeError:
                return None
        coeffs[k] = coeffs.get(k, 0) + c
    return coeffs


def trig_coefficients_symbolic(A: sp.Matrix, t: sp.Symbol, period: sp.Expr):
    """Real Fourier coefficient matrices (C0, [Cc_k], [Cs_k]) of A in theta = 2 pi t / T,
    as sympy matrices in A's parameters; None if A is not a trig polynomial in t."""
    theta = sp.Symbol("theta", real=True)
    At = A.subs(t, theta * period / (2 * sp.pi))
    n, m = A.shape
    per = [[_trig_coefficients(sp.sympify(At[i, j]), theta, numeric=False) for j in range(m)]
           for i in range(n)]
    if any(c is None for row in per for c in row):
        return None
    deg = max((abs(k) for row in per for c in row for k in c), default=0)

    def mat(fn):
        return sp.Matrix(n, m, lambda i, j: sp.simplify(fn(per[i][j])))

    c0 = mat(lambda c: c.get(0, 0))
    cos = [mat(lambda c, k=k: c.get(k, 0) + c.get(-k, 0)) for k in range(1, deg + 1)]
    sin = [mat(lambda c, k=k: sp.I * (c.get(k, 0) - c.get(-k, 0))) for k in range(1, deg + 1)]
    return c0, cos, sin


def _trig_from_sympy(A: sp.Matrix, t: sp.Symbol, period: float) -> TrigMatrix | None:
    theta = sp.Symbol("theta", real=True)
    At = A.subs(t, theta * float(period) / (2 * sp.pi))
    n, m = A.shape
    per_entry = []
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


class PeriodicSystem:
    """xdot = A(t) x + B d with A(t + T) = A(t).

    Parameters
    ----------
    A : callable
        t -> (n, n) array.
    period : float
        T > 0 [s].
    B : array_like, optional
        (n, m) disturbance input; default the last unit vector (an acceleration
        input for a second-order system).
    trig : TrigMatrix, optional
        Exact Fourier coefficients of A in theta = 2 pi t / T, if known.
    breakpoints : sequence of float, optional
        Times in (0, T) where A is discontinuous (integration restarts there).
    """

    def __init__(
        self,
        A: Callable[[float], np.ndarray],
        period: float,
        B: Any = None,
        trig: TrigMatrix | None = None,
        breakpoints: Sequence[float] = (),
        name: str = "",
    ) -> None:
        if not (isinstance(period, (int, float, np.floating)) and math.isfinite(period) and period > 0):
            raise PeriodicSystemError(f"period must be a positive finite number, got {period!r}")
        self.period = float(period)
        A0 = np.asarray(A(0.0), dtype=float)
        if A0.ndim != 2 or A0.shape[0] != A0.shape[1] or A0.shape[0] < 1:
            raise PeriodicSystemError(f"A(t) must be a square matrix, got shape {A0.shape}")
        self.n = A0.shape[0]
        probe = np.asarray(A(0.37 * self.period), dtype=float)
        if not np.all(np.isfinite(A0)) or not np.all(np.isfinite(probe)):
            raise PeriodicSystemError("A(t) has non-finite entries")
        self._A = A
        if B is None:
            B = np.zeros((self.n, 1))
            B[-1, 0] = 1.0
        B = np.asarray(B, dtype=float)
        if B.ndim == 1:
            B = B[:, None]
        if B.shape[0] != self.n or not np.all(np.isfinite(B)):
            raise PeriodicSystemError(f"B must have {self.n} finite rows, got shape {B.shape}")
        self.B = B
        self.trig = trig
        bp = sorted(float(b) for b in breakpoints)
        if any(not 0 < b < self.period for b in bp):
            raise PeriodicSystemError("breakpoints must lie strictly inside (0, period)")
        self.breakpoints = tuple(bp)
        self.name = name

    # ------------------------------------------------------------ constructors
    @classmethod
    def from_sympy(cls, A: Any, period: Any, B: Any = None, t: sp.Symbol | None = None,
                   name: str = "") -> PeriodicSystem:
        """From a sympy matrix (or nested list / string) in ``t``."""
        if isinstance(A, str):
            try:
                A = sp.sympify(A, locals={"t": T_SYM})
            except (sp.SympifyError, SyntaxError, TypeError) as exc:
                raise PeriodicSystemError(f"cannot parse matrix {A!r}: {exc}") from exc
        A = sp.Matrix(A)
        t = t or next((s for s in A.free_symbols if s.name == "t"), T_SYM)
        A = A.subs(t, T_SYM)
        extra = {s.name for s in A.free_symbols} - {"t"}
        if extra:
            raise PeriodicSystemError(
                f"A(t) may depend on t only; substitute numbers for {sorted(extra)}"
            )
        try:
            Tval = float(sp.sympify(period))
        except (TypeError, sp.SympifyError) as exc:
            raise PeriodicSystemError(f"period {period!r} is not a number") from exc
        if not (math.isfinite(Tval) and Tval > 0):
            raise PeriodicSystemError(f"period must be positive, got {Tval}")
        # check periodicity symbolically-numerically at a few points
        fn = sp.lambdify(T_SYM, A, "numpy")
        for t0 in (0.1234, 0.777, 1.5):
            a0 = np.asarray(fn(t0), dtype=float)
            a1 = np.asarray(fn(t0 + Tval), dtype=float)
            if not np.allclose(a0, a1, rtol=1e-9, atol=1e-9 * (1 + np.abs(a0).max())):
                raise PeriodicSystemError(f"A(t) is not periodic with period {Tval:g}")
        trig = _trig_from_sympy(A, T_SYM, sp.sympify(period))
        if B is not None and isinstance(B, (str, list, tuple, sp.MatrixBase)):
            B = np.asarray(sp.Matrix(sp.sympify(B) if isinstance(B, str) else B), dtype=float)

        def A_num(tt: float) -> np.ndarray:
            return np.asarray(fn(tt), dtype=float)

        return cls(A_num, Tval, B=B, trig=trig, name=name or str(A.tolist()))

    @classmethod
    def from_fourier(cls, c0, cos=(), sin=(), period: float = 2 * math.pi, B: Any = None,
                     name: str = "") -> PeriodicSystem:
        """From exact Fourier coefficients in theta = 2 pi t / T."""
        c0 = np.asarray(c0, dtype=float)
        n = c0.shape[0]
        cos = np.asarray(cos, dtype=float).reshape(-1, n, n)
        sin = np.asarray(sin, dtype=float).reshape(-1, n, n)
        d = max(cos.shape[0], sin.shape[0])
        cos = np.concatenate([cos, np.zeros((d - cos.shape[0], n, n))])
        sin = np.concatenate([sin, np.zeros((d - sin.shape[0], n, n))])
        trig = TrigMatrix(c0, cos, sin)
        w = 2 * math.pi / period
        return cls(lambda tt: trig(w * tt), period, B=B, trig=trig, name=name)

    # ------------------------------------------------------------ evaluation
    def A(self, t: float) -> np.ndarray:
        return np.asarray(self._A(t), dtype=float)

    def A_grid(self, times) -> np.ndarray:
        """A at many times, shape (len(times), n, n)."""
        times = np.asarray(times, dtype=float)
        if self.trig is not None:
            return self.trig(2 * math.pi * times / self.period)
        return np.stack([self.A(tt) for tt in times])

    def _segments(self, t0: float, t1: float) -> list[tuple[float, float]]:
        T = self.period
        cuts = {t0, t1}
        k0, k1 = math.floor(t0 / T), math.ceil(t1 / T)
        for k in range(k0, k1 + 1):
            for b in (0.0, *self.breakpoints):
                tb = k * T + b
                if t0 < tb < t1:
                    cuts.add(tb)
        c = sorted(cuts)
        return list(zip(c[:-1], c[1:]))


def transition_grid(sys: PeriodicSystem, times: Sequence[float], t0: float = 0.0,
                    rtol: float = RTOL, atol: float = ATOL) -> np.ndarray:
    """Phi(t_i, t0) for increasing times t_i >= t0, shape (len(times), n, n)."""
    times = np.asarray(times, dtype=float)
    if np.any(np.diff(times) < 0) or times[0] < t0:
        raise PeriodicSystemError("times must be increasing and start at or after t0")
    n = sys.n
    out = np.empty((len(times), n, n))
    y = np.eye(n).ravel()
    t_cur = t0

    def rhs(tt, yy):
        return (sys.A(tt) @ yy.reshape(n, n)).ravel()

    idx = 0
    while idx < len(times) and times[idx] == t0:
        out[idx] = np.eye(n)
        idx += 1
    for a, b in sys._segments(t0, float(times[-1])):
        sel = np.nonzero((times > a) & (times <= b))[0]
        sol = scipy.integrate.solve_ivp(
            rhs, (a, b), y, method="DOP853", rtol=rtol, atol=atol,
            t_eval=np.unique(np.concatenate([times[sel], [b]])),
        )
        if not sol.success:
            raise PeriodicSystemError(f"integration of Phi failed on [{a}, {b}]: {sol.message}")
        for i in sel:
            j = int(np.searchsorted(sol.t, times[i]))
            out[i] = sol.y[:, j].reshape(n, n)
        y = sol.y[:, -1]
        t_cur = b
    del t_cur
    return out


@dataclass(frozen=True)
class FloquetResult:
    """Floquet analysis of a periodic system.

    ``rate`` is alpha_star = -ln rho(M) / T: positive for asymptotic stability,
    and the supremum of every certifiable exponential rate.
    """

    monodromy: np.ndarray
    multipliers: np.ndarray
    exponents: np.ndarray
    spectral_radius: float
    rate: float
    period: float
    liouville_det: float
    liouville_exp_trace: float
    liouville_rel_error: float
    seconds: float
    status: str = field(default="")

    @property
    def stable(self) -> bool:
        return self.spectral_radius < 1.0

    def to_dict(self) -> dict[str, Any]:
        return {
            "floquet_multipliers": [[float(z.real), float(z.imag)] for z in self.multipliers],
            "floquet_exponents": [[float(z.real), float(z.imag)] for z in self.exponents],
            "spectral_radius": self.spectral_radius,
            "floquet_rate": self.rate,
            "period": self.period,
            "liouville_rel_error": self.liouville_rel_error,
            "stable": self.stable,
            "seconds": self.seconds,
            "status": self.status,
        }


def floquet(sys: PeriodicSystem, rtol: float = RTOL, atol: float = ATOL) -> FloquetResult:
    """Monodromy, multipliers, exponents, exact rate and the Liouville check."""
    t0 = time.perf_counter()
    T = sys.period
    M = transition_grid(sys, [T], rtol=rtol, atol=atol)[0]
    if not np.all(np.isfinite(M)):
        raise PeriodicSystemError("monodromy matrix is not finite: the system grows too fast")
    mult = np.linalg.eigvals(M)
    order = np.argsort(-np.abs(mult))
    mult = mult[order]
    rho = float(np.abs(mult).max())
    with np.errstate(divide="ignore"):
        exps = np.log(mult.astype(complex)) / T
    rate = -math.log(rho) / T if rho > 0 else math.inf
    # Liouville: det M = exp(int tr A). For a trig polynomial the integral is exactly
    # T tr(C0); otherwise adaptive quadrature between breakpoints.
    if sys.trig is not None:
        tr_int = T * float(np.trace(sys.trig.c0))
    else:
        bps = [0.0, *sys.breakpoints, T]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", scipy.integrate.IntegrationWarning)
            tr_int = sum(
                scipy.integrate.quad(lambda tt: float(np.trace(sys.A(tt))), a, b, epsabs=1e-12,
                                     epsrel=1e-12, limit=400)[0]
                for a, b in zip(bps[:-1], bps[1:])
            )
    det = float(np.linalg.det(M))
    expt = math.exp(tr_int)
    rel = abs(det - expt) / max(abs(expt), 1e-300)
    status = "asymptotically stable" if rho < 1 else ("marginal" if rho == 1 else "unstable")
    status += f": rho(M) = {rho:.10g}, rate alpha_star = {rate:.6g}"
    if rel > 1e-6:
        status += f"; WARNING Liouville check off by {rel:.2e}: tighten the tolerances"
    return FloquetResult(
        monodromy=M, multipliers=mult, exponents=exps, spectral_radius=rho, rate=rate,
        period=T, liouville_det=det, liouville_exp_trace=expt, liouville_rel_error=rel,
        seconds=time.perf_counter() - t0, status=status,
    )


def kappa_star(sys: PeriodicSystem, alpha: float, n_grid: int = 200, max_periods: int = 100000,
               phi: np.ndarray | None = None) -> float:
    """Exact transient constant sup_{t >= s} ||Phi(t, s)|| e^{alpha (t - s)}.

    Computed from one period: Phi(s + kT + r, s) = Phi(s + r, s) M_s^k with
    M_s = Phi(s + T, s), on a grid of ``n_grid`` initial times s and offsets r
    per period, and k up to where ||G|| ||(e^{alpha T} M_s)^k|| cannot raise the
    sup any more. Returns inf when alpha >= alpha_star. The grid makes this a
    (tight) lower estimate of the true sup: a valid certificate's kappa must
    not be below it.
    """
    T = sys.period
    h = T / n_grid
    if phi is None:
        phi = transition_grid(sys, np.arange(2 * n_grid + 1) * h)
    inv = np.linalg.inv(phi[:n_grid])                                   # Phi(s_i, 0)^-1
    idx = np.arange(n_grid)[:, None] + np.arange(n_grid)[None, :]       # s_i + r_j
    G = phi[idx] @ inv[:, None] * np.exp(alpha * np.arange(n_grid) * h)[None, :, None, None]
    step = phi[n_grid:2 * n_grid] @ inv * math.exp(alpha * T)           # e^{aT} M_{s_i}
    if np.abs(np.linalg.eigvals(step)).max() >= 1.0:
        return math.inf
    G = G.reshape(-1, sys.n, sys.n)                                     # pairs (s_i, r_j)
    owner = np.repeat(np.arange(n_grid), n_grid)
    gnorm = np.linalg.norm(G, 2, axis=(1, 2))
    gmax = gnorm.reshape(n_grid, n_grid).max(axis=1)
    best = max(1.0, float(gnorm.max()))
    Mk = np.broadcast_to(np.eye(sys.n), step.shape).copy()
    running = np.ones(n_grid)                                           # max_{j<=k} ||M^j||
    for _ in range(max_periods):
        Mk = Mk @ step
        mnorm = np.linalg.norm(Mk, 2, axis=(1, 2))
        running = np.maximum(running, mnorm)
        cand = np.nonzero(gnorm * mnorm[owner] > best)[0]               # ||G M^k|| <= ||G|| ||M^k||
        if cand.size:
            best = max(best, float(np.linalg.norm(G[cand] @ Mk[owner[cand]], 2, axis=(1, 2)).max()))
        # for k' > k, M^k' = (M^k)^m M^j with j < k, so ||M^k'|| <= ||M^k|| max_j ||M^j||
        if np.all(mnorm < 1) and np.all(mnorm * running * gmax <= best):
            break
    return best
