"""Periodic linear systems xdot = A(t) x + B d and their Floquet analysis.

A :class:`PeriodicSystem` takes A(t) as a sympy matrix in ``t`` or as a Python
callable with a stated period, of any dimension. When A(t) is a trigonometric
polynomial in theta = 2 pi t / T (the paper's linearisation, Mathieu, random
test systems) its exact Fourier coefficients are kept: the SDP certificate of
:mod:`ebvs_cert.certify.lyapunov` needs them (see :mod:`ebvs_cert.certify.fourier`) to prove its inequalities for every t.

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
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.integrate
import sympy as sp

from ..exceptions import CertificationError, PeriodicSystemError
from .fourier import TrigMatrix, trig_coefficients_symbolic, trig_matrix_from_sympy

__all__ = [
    "TrigMatrix",
    "PeriodicSystem",
    "FloquetResult",
    "floquet",
    "transition_grid",
    "kappa_star",
    "trig_coefficients_symbolic",
    "require_trig",
    "complex_pairs",
    "RTOL",
    "ATOL",
]

#: Relative tolerance of the transition-matrix integration (DOP853).
RTOL = 1e-11
#: Absolute tolerance of the transition-matrix integration (DOP853).
ATOL = 1e-13
#: The time symbol [s] of a sympy A(t).
T_SYM = sp.Symbol("t", real=True)


def complex_pairs(z: np.ndarray) -> list[list[float]]:
    """Complex numbers as JSON-ready [real, imag] pairs.

    Parameters
    ----------
    z : numpy.ndarray
        Complex values (1-D).

    Returns
    -------
    list of [float, float]
        One pair per value.
    """
    return [[float(v.real), float(v.imag)] for v in np.asarray(z)]


def _complex_array(pairs: Sequence[Sequence[float]]) -> np.ndarray:
    return np.array([complex(re, im) for re, im in pairs], dtype=complex)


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
    name : str
        A label for reports.

    Raises
    ------
    PeriodicSystemError
        If the period is not positive, A(t) is not square and finite, B has the wrong
        shape or a breakpoint lies outside (0, T).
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
        """From a sympy matrix (or nested list / string) in ``t``.

        When A(t) is a trigonometric polynomial its exact Fourier coefficients are kept
        (``trig``), which the every-t SDP proofs need.

        Parameters
        ----------
        A : sympy.Matrix, nested list or str
            A(t), numeric apart from t.
        period : float or sympy expression
            The period T [s].
        B : array_like, optional
            Disturbance input (default: the last unit vector).
        t : sympy.Symbol, optional
            The time symbol of ``A`` (found by name ``t`` by default).
        name : str
            A label (the matrix as text by default).

        Returns
        -------
        PeriodicSystem
            The system, A(t) lambdified.

        Raises
        ------
        PeriodicSystemError
            If A cannot be parsed, has other free symbols or is not T-periodic.
        """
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
        fn = sp.lambdify(T_SYM, A, "numpy", cse=True)  # each harmonic cos k t, sin k t once a call
        for t0 in (0.1234, 0.777, 1.5):
            a0 = np.asarray(fn(t0), dtype=float)
            a1 = np.asarray(fn(t0 + Tval), dtype=float)
            if not np.allclose(a0, a1, rtol=1e-9, atol=1e-9 * (1 + np.abs(a0).max())):
                raise PeriodicSystemError(f"A(t) is not periodic with period {Tval:g}")
        trig = trig_matrix_from_sympy(A, T_SYM, sp.sympify(period))
        if B is not None and isinstance(B, (str, list, tuple, sp.MatrixBase)):
            B = np.asarray(sp.Matrix(sp.sympify(B) if isinstance(B, str) else B), dtype=float)

        def A_num(tt: float) -> np.ndarray:
            return np.asarray(fn(tt), dtype=float)

        return cls(A_num, Tval, B=B, trig=trig, name=name or str(A.tolist()))

    @classmethod
    def from_fourier(cls, c0: Any, cos: Any = (), sin: Any = (), period: float = 2 * math.pi,
                     B: Any = None, name: str = "") -> PeriodicSystem:
        """From exact Fourier coefficients in theta = 2 pi t / T.

        Parameters
        ----------
        c0 : array_like
            Constant term (n, n).
        cos, sin : array_like
            Coefficients of cos k theta and sin k theta, (d, n, n) (padded with zeros).
        period : float
            T [s].
        B : array_like, optional
            Disturbance input.
        name : str
            A label.

        Returns
        -------
        PeriodicSystem
            The system with ``trig`` set.
        """
        c0 = np.asarray(c0, dtype=float)
        n = c0.shape[0]
        cc = np.asarray(cos, dtype=float).reshape(-1, n, n)
        ss = np.asarray(sin, dtype=float).reshape(-1, n, n)
        d = max(cc.shape[0], ss.shape[0])
        cc = np.concatenate([cc, np.zeros((d - cc.shape[0], n, n))])
        ss = np.concatenate([ss, np.zeros((d - ss.shape[0], n, n))])
        trig = TrigMatrix(c0, cc, ss)
        w = 2 * math.pi / period
        return cls(lambda tt: trig(w * tt), period, B=B, trig=trig, name=name)

    # ------------------------------------------------------------ evaluation
    def A(self, t: float) -> np.ndarray:
        """A(t).

        Parameters
        ----------
        t : float
            Time [s].

        Returns
        -------
        numpy.ndarray
            The (n, n) matrix.
        """
        return np.asarray(self._A(t), dtype=float)

    def A_grid(self, times: Any) -> np.ndarray:
        """A at many times.

        Parameters
        ----------
        times : array_like
            Times [s].

        Returns
        -------
        numpy.ndarray
            Shape (len(times), n, n).
        """
        ts = np.asarray(times, dtype=float)
        if self.trig is not None:
            return self.trig(2 * math.pi * ts / self.period)
        return np.stack([self.A(tt) for tt in ts])

    def segments(self, t0: float, t1: float) -> list[tuple[float, float]]:
        """The intervals of [t0, t1] between period starts and breakpoints.

        Parameters
        ----------
        t0, t1 : float
            The time span [s].

        Returns
        -------
        list of (float, float)
            Consecutive pieces on which A(t) is smooth.
        """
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


def require_trig(sys: PeriodicSystem) -> TrigMatrix:
    """The exact Fourier coefficients of ``sys``, which an every-t SDP proof needs.

    Parameters
    ----------
    sys : PeriodicSystem
        The system to certify.

    Returns
    -------
    TrigMatrix
        ``sys.trig``.

    Raises
    ------
    CertificationError
        If A(t) is not known as a trigonometric polynomial.
    """
    if sys.trig is None:
        raise CertificationError(
            "A(t) is not a trigonometric polynomial in t (or was given as a plain callable), "
            "so the every-t SDP proof is not available; build the system with "
            "PeriodicSystem.from_sympy / from_fourier, or use Floquet analysis only"
        )
    return sys.trig


def transition_grid(sys: PeriodicSystem, times: Sequence[float] | np.ndarray, t0: float = 0.0,
                    rtol: float = RTOL, atol: float = ATOL) -> np.ndarray:
    """Phi(t_i, t0) for increasing times t_i >= t0, integrated with DOP853.

    Parameters
    ----------
    sys : PeriodicSystem
        The system.
    times : array_like
        Increasing times [s], none before ``t0``.
    t0 : float
        Initial time [s].
    rtol, atol : float
        Integration tolerances.

    Returns
    -------
    numpy.ndarray
        Shape (len(times), n, n).

    Raises
    ------
    PeriodicSystemError
        If the times are not increasing or the integration fails.
    """
    times = np.asarray(times, dtype=float)
    if np.any(np.diff(times) < 0) or times[0] < t0:
        raise PeriodicSystemError("times must be increasing and start at or after t0")
    n = sys.n
    out = np.empty((len(times), n, n))
    y = np.eye(n).ravel()

    def rhs(tt: float, yy: np.ndarray) -> np.ndarray:
        return (sys.A(tt) @ yy.reshape(n, n)).ravel()

    idx = 0
    while idx < len(times) and times[idx] == t0:
        out[idx] = np.eye(n)
        idx += 1
    for a, b in sys.segments(t0, float(times[-1])):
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
    return out


@dataclass(frozen=True)
class FloquetResult:
    """Floquet analysis of a periodic system.

    ``rate`` is alpha_star = -ln rho(M) / T: positive for asymptotic stability,
    and the supremum of every certifiable exponential rate.

    Attributes
    ----------
    monodromy : numpy.ndarray
        M = Phi(T, 0).
    multipliers, exponents : numpy.ndarray
        Eigenvalues of M (largest modulus first) and ln(multiplier) / T.
    spectral_radius : float
        rho(M).
    rate : float
        alpha_star = -ln rho(M) / T [1/s].
    period : float
        T [s].
    liouville_det, liouville_exp_trace, liouville_rel_error : float
        det M, exp(int_0^T tr A) and their relative difference.
    seconds : float
        Time taken.
    status : str
        The verdict in words.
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
        """True when rho(M) < 1 (asymptotically stable)."""
        return self.spectral_radius < 1.0

    def to_dict(self) -> dict[str, Any]:
        """The result as plain numbers and lists, JSON-ready.

        Returns
        -------
        dict
            Complex values as [real, imag] pairs; :meth:`from_dict` reads it back.
        """
        return {
            "floquet_multipliers": complex_pairs(self.multipliers),
            "floquet_exponents": complex_pairs(self.exponents),
            "spectral_radius": self.spectral_radius,
            "floquet_rate": self.rate,
            "period": self.period,
            "liouville_rel_error": self.liouville_rel_error,
            "liouville_det": self.liouville_det,
            "liouville_exp_trace": self.liouville_exp_trace,
            "monodromy": self.monodromy.tolist(),
            "stable": self.stable,
            "seconds": self.seconds,
            "status": self.status,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> FloquetResult:
        """Read back :meth:`to_dict`.

        Parameters
        ----------
        data : mapping
            As :meth:`to_dict` returns it.

        Returns
        -------
        FloquetResult
            Equal to the one written.
        """
        return cls(
            monodromy=np.asarray(data["monodromy"], dtype=float),
            multipliers=_complex_array(data["floquet_multipliers"]),
            exponents=_complex_array(data["floquet_exponents"]),
            spectral_radius=float(data["spectral_radius"]), rate=float(data["floquet_rate"]),
            period=float(data["period"]), liouville_det=float(data["liouville_det"]),
            liouville_exp_trace=float(data["liouville_exp_trace"]),
            liouville_rel_error=float(data["liouville_rel_error"]), seconds=float(data["seconds"]),
            status=str(data["status"]),
        )

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, FloquetResult):
            return NotImplemented
        return all(np.array_equal(getattr(self, f), getattr(other, f), equal_nan=True)
                   if isinstance(getattr(self, f), np.ndarray) else getattr(self, f) == getattr(other, f)
                   for f in self.__dataclass_fields__)

    __hash__ = None  # type: ignore[assignment]  # arrays are not hashable


def floquet(sys: PeriodicSystem, rtol: float = RTOL, atol: float = ATOL) -> FloquetResult:
    """Monodromy, multipliers, exponents, exact rate alpha_star and the Liouville check.

    Parameters
    ----------
    sys : PeriodicSystem
        The system.
    rtol, atol : float
        Integration tolerances of the monodromy.

    Returns
    -------
    FloquetResult
        ``rate`` = -ln rho(M) / T, the supremum of every certifiable rate.

    Raises
    ------
    PeriodicSystemError
        If the monodromy is not finite.
    """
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
    sup any more. The grid makes this a (tight) lower estimate of the true sup:
    a valid certificate's kappa must not be below it.

    Parameters
    ----------
    sys : PeriodicSystem
        The system.
    alpha : float
        The rate [1/s].
    n_grid : int
        Initial times and offsets per period.
    max_periods : int
        Most periods k to follow.
    phi : numpy.ndarray, optional
        Phi(j T / n_grid, 0) for j = 0 .. 2 n_grid, if already computed.

    Returns
    -------
    float
        kappa_star; inf when alpha >= alpha_star.
    """
    T = sys.period
    h = T / n_grid
    if phi is None:
        phi = transition_grid(sys, np.arange(2 * n_grid + 1) * h)
    inv = np.linalg.inv(phi[:n_grid])                                   # Phi(s_i, 0)^-1
    idx = np.arange(n_grid)[:, None] + np.arange(n_grid)[None, :]       # s_i + r_j
    G: np.ndarray = phi[idx] @ inv[:, None] * np.exp(alpha * np.arange(n_grid) * h)[None, :, None, None]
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
