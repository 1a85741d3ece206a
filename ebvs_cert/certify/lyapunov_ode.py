"""The tight route: the periodic solution of the Lyapunov differential equation, proved for every t.

For xdot = A(t) x with A(t + T) = A(t) and a rate alpha_s below the exact rate alpha*, the
shifted system A + alpha_s I is stable and the equation

    Pdot + A^T P + P A + 2 alpha_s P = -Q

has exactly one T-periodic solution, P(t) = int_t^inf Phi_s(r, t)^T Q Phi_s(r, t) dr > 0. It is
computed from the transition matrix (P(0) from a Stein equation of the shifted monodromy,
then the equation integrated backwards over one period), and represented by Chebyshev
interpolants on sub-intervals, split until each interpolant's tail is small. Whatever is
represented is then *proved*, not trusted: at every t in [0, T]

    P~(t) > 0   and   R(t) = P~'(t) + A^T P~ + P~ A + 2 alpha P~ < 0    (alpha < alpha_s),

by bisection into sub-intervals I = [c - r, c + r]: with R(c + s) = R(c) + s R'(c) +
s^2/2 R''(c) + s^3/6 R'''(xi), the bound max(lambda_max(R(c) -+ r R'(c))) + r^2/2
max(lambda_max R''(c), 0) + r^3/6 sup_I |R'''| + a floating-point error bound must be
negative; R, R' and R'' at c are evaluated (their cancellations kept) and only sup_I |R'''|
is bounded entrywise, from the polynomial's finite Taylor sums at c and A's Fourier
coefficients, so the bound holds for every t of I, not at sample points only; P~ > 0
likewise. The exact solution satisfies R = -Q - 2 (alpha_s - alpha) P, a margin of at least
lambda_min(Q) for any alpha_s >= alpha, so the proof closes for any alpha < alpha* as far as
double precision resolves P: the route is tight by construction. The tiny jumps of the
interpolants at the junctions (float rounding) are charged to the rate.

This needs A(t) as a trigonometric polynomial (its exact derivative bounds);
:class:`~ebvs_cert.certify.ltv.PeriodicSystem` keeps one whenever A is given that way.

Examples
--------
>>> import numpy as np
>>> from ebvs_cert.certify.ltv import PeriodicSystem
>>> sys = PeriodicSystem.from_sympy([["-0.1 + 3*cos(t)"]], "2*pi")
>>> c = certify_lyapunov_ode(sys)
>>> c.certified, round(c.exact_rate, 6), c.alpha >= 0.95 * c.exact_rate
(True, 0.1, True)
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.polynomial import chebyshev as cheb

from ..exceptions import CertificationError
from .discrete import solve_stein
from .fourier import TrigMatrix
from .ltv import FloquetResult, PeriodicSystem, floquet

__all__ = ["OdeCertificate", "certify_lyapunov_ode", "periodic_lyapunov_solution", "DEFAULT_FRACTION",
           "CHEB_DEGREE", "TAIL_TOL", "MAX_PIECES", "MAX_SUBINTERVALS"]

#: Certified rate asked by default, as a fraction of the exact rate.
DEFAULT_FRACTION = 0.98
#: Degree of the Chebyshev interpolant on each piece.
CHEB_DEGREE = 20
#: A piece is split while its last two coefficients exceed this fraction of its largest.
TAIL_TOL = 1e-11
#: Largest number of pieces per period.
MAX_PIECES = 1024
#: Largest number of sub-intervals one attempt of the proof may use per period.
MAX_SUBINTERVALS = 150_000
#: Sub-intervals per piece the proof starts from.
START_SPLIT = 8
#: P's eigenvalue bounds on a sub-interval must lie within this fraction of the values at its
#: centre (so kappa is bounded tightly), else it is split.
KAPPA_SLACK = 0.25
#: Fractions of the exact rate tried, after ``fraction``, when the proof fails.
FALLBACK_FRACTIONS = (0.96, 0.95, 0.9, 0.8, 0.6, 0.4)
#: The equation is solved at alpha_s = alpha + SHIFT (alpha* - alpha): with Q = I the margin is
#: at least 1 for any alpha_s >= alpha, and a small shift keeps P (and kappa) small.
SHIFT = 0.05
#: Relative tolerance of the backward integration.
ODE_RTOL = 1e-12
#: Floating-point slack of evaluated bounds, in units of the round-off (n + degree) eps.
ROUNDING = 64.0


@dataclass(frozen=True)
class OdeCertificate:
    """A piecewise-Chebyshev periodic P(t), proved for every t, or why not."""

    certified: bool
    """True when the inequalities are proved on the whole period."""
    alpha: float
    """The proved rate [1/s]: ||x(t)|| <= kappa exp(-alpha (t - s)) ||x(s)|| (nan if not proved)."""
    exact_rate: float
    """alpha* = -ln rho(M) / T, the supremum of provable rates [1/s]."""
    solve_rate: float
    """alpha_s of the equation solved (alpha < alpha_s < alpha*)."""
    kappa: float | None
    """sqrt(sup lambda_max P / inf lambda_min P), both bounded over every t."""
    status: str
    """What was proved, or why not."""
    period: float
    """T [s]."""
    breaks: np.ndarray = field(repr=False)
    """Piece boundaries in [0, T]."""
    coeffs: tuple[np.ndarray, ...] = field(repr=False)
    """Per piece the Chebyshev coefficients of P, shape (degree + 1, n, n)."""
    subintervals: int = 0
    """Sub-intervals the proof needed."""
    margin: float = math.nan
    """The smallest proved -lambda_max(R) over the period, in the pieces' coordinates."""
    seconds: dict[str, float] = field(default_factory=dict)
    """Time of each step [s]."""

    def P(self, t: Any) -> np.ndarray:
        """The certified P at times t [s] (any t: the period is folded in).

        Parameters
        ----------
        t : float or array_like
            Times [s].

        Returns
        -------
        numpy.ndarray
            (n, n) for a scalar t, (len(t), n, n) for an array.

        Raises
        ------
        CertificationError
            If there is no certificate.
        """
        if not self.coeffs:
            raise CertificationError(f"no certificate: {self.status}")
        tt = np.mod(np.atleast_1d(np.asarray(t, dtype=float)), self.period)
        idx = np.clip(np.searchsorted(self.breaks, tt, side="right") - 1, 0, len(self.coeffs) - 1)
        out = np.empty((tt.size, *self.coeffs[0].shape[1:]))
        for i in np.unique(idx):
            sel = idx == i
            a, b = self.breaks[i], self.breaks[i + 1]
            x = (2 * tt[sel] - a - b) / (b - a)
            out[sel] = np.moveaxis(cheb.chebval(x, self.coeffs[i]), -1, 0)
        return out[0] if np.ndim(t) == 0 else out

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, OdeCertificate):
            return NotImplemented
        return self.to_dict() == other.to_dict()

    __hash__ = None  # type: ignore[assignment]  # arrays are not hashable

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> OdeCertificate:
        """Read back :meth:`to_dict`.

        Parameters
        ----------
        data : mapping
            As :meth:`to_dict` returns it.

        Returns
        -------
        OdeCertificate
        """
        return _ode_from_dict(data)

    def to_dict(self) -> dict[str, Any]:
        """The certificate as plain data (coefficients included).

        Returns
        -------
        dict
        """
        return {"route": "lyapunov_ode", "certified": self.certified,
                "alpha": None if math.isnan(self.alpha) else self.alpha, "exact_rate": self.exact_rate,
                "solve_rate": self.solve_rate, "kappa": self.kappa, "status": self.status, "period": self.period,
                "pieces": len(self.coeffs), "subintervals": self.subintervals,
                "margin": None if math.isnan(self.margin) else self.margin, "seconds": self.seconds,
                "breaks": self.breaks.tolist(), "coeffs": [c.tolist() for c in self.coeffs]}


def _ode_from_dict(data: Mapping[str, Any]) -> OdeCertificate:
    """Read back :meth:`OdeCertificate.to_dict`."""
    def num(v: Any) -> float:
        return math.nan if v is None else float(v)

    return OdeCertificate(
        certified=bool(data["certified"]), alpha=num(data["alpha"]), exact_rate=float(data["exact_rate"]),
        solve_rate=num(data["solve_rate"]), kappa=None if data["kappa"] is None else float(data["kappa"]),
        status=str(data["status"]), period=float(data["period"]), breaks=np.asarray(data["breaks"], dtype=float),
        coeffs=tuple(np.asarray(c, dtype=float) for c in data["coeffs"]), subintervals=int(data["subintervals"]),
        margin=num(data["margin"]), seconds={k: float(v) for k, v in data["seconds"].items()})


def _refused(status: str, exact: float, period: float, t0: float) -> OdeCertificate:
    return OdeCertificate(False, math.nan, exact, math.nan, None, f"not certified: {status}", period,
                          np.zeros(0), (), seconds={"total": time.perf_counter() - t0})


def _derivative(trig: TrigMatrix, w: float) -> TrigMatrix:
    """d/dt of M(w t): harmonic k maps (C_k, S_k) to w k (S_k, -C_k)."""
    k = w * np.arange(1, trig.degree + 1)[:, None, None]
    return TrigMatrix(np.zeros_like(trig.c0), k * trig.sin, -k * trig.cos)


def _abs_sum(trig: TrigMatrix) -> np.ndarray:
    """Entrywise sup over t of |M| from the coefficients."""
    return np.abs(trig.c0) + np.abs(trig.cos).sum(axis=0) + np.abs(trig.sin).sum(axis=0)


def periodic_lyapunov_solution(sys: PeriodicSystem, alpha_s: float, times: np.ndarray,
                               monodromy: np.ndarray, Q: np.ndarray | None = None) -> np.ndarray:
    """The T-periodic solution of Pdot + A^T P + P A + 2 alpha_s P = -Q at times in [0, T].

    Parameters
    ----------
    sys : PeriodicSystem
        The system.
    alpha_s : float
        The shift [1/s]; the shifted system must be stable (alpha_s below the exact rate).
    times : numpy.ndarray
        Times in [0, T] [s].
    monodromy : numpy.ndarray
        Phi(T, 0) of the unshifted system.
    Q : numpy.ndarray, optional
        The right-hand side (identity by default).

    Returns
    -------
    numpy.ndarray
        P at ``times``, shape (len(times), n, n), symmetric.

    Raises
    ------
    CertificationError
        If the shifted monodromy is not stable or the integration fails.
    """
    import scipy.integrate

    n, T = sys.n, sys.period
    Q = np.eye(n) if Q is None else np.asarray(Q, dtype=float)
    Ms = math.exp(alpha_s * T) * monodromy
    if np.max(np.abs(np.linalg.eigvals(Ms))) >= 1.0:
        raise CertificationError(f"the shifted system at alpha_s = {alpha_s:.6g} is not stable")

    def rhs(tt: float, y: np.ndarray) -> np.ndarray:
        P = y.reshape(n, n)
        As = sys.A(tt)
        G = As.T @ P
        return -(G + G.T + 2.0 * alpha_s * P + Q).ravel()

    def backwards(P_T: np.ndarray, t_eval: np.ndarray | None) -> Any:
        scale = max(1.0, float(np.abs(P_T).max()))
        sol = scipy.integrate.solve_ivp(rhs, (T, 0.0), P_T.ravel(), method="DOP853", rtol=ODE_RTOL,
                                        atol=1e-14 * scale, t_eval=t_eval)
        if not sol.success:
            raise CertificationError(f"the Lyapunov equation's integration failed: {sol.message}")
        return sol

    W = backwards(np.zeros((n, n)), None).y[:, -1].reshape(n, n)  # int_0^T Phi_s^T Q Phi_s
    W = 0.5 * (W + W.T)
    P0 = solve_stein(Ms.T, W)  # P(0) = Ms^T P(0) Ms + W
    P0 = 0.5 * (P0 + P0.T)
    uniq, inv = np.unique(times, return_inverse=True)
    sol = backwards(P0, uniq[::-1])
    out = np.moveaxis(sol.y.reshape(n, n, -1), -1, 0)[::-1][inv]
    out = 0.5 * (out + np.swapaxes(out, 1, 2))
    out[times == T] = P0
    out[times == 0.0] = P0  # the period's two ends carry the same matrix
    return out


def _fit(sys: PeriodicSystem, alpha_s: float, M: np.ndarray, degree: int, pieces: int,
         Q: np.ndarray | None) -> tuple[np.ndarray, list[np.ndarray]]:
    """Chebyshev interpolants of the periodic solution, pieces split until the tails are small."""
    T = sys.period
    breaks = np.linspace(0.0, T, pieces + 1)
    x = np.cos(np.pi * np.arange(degree + 1) / degree)[::-1]  # Chebyshev-Lobatto nodes, increasing
    while True:
        a, b = breaks[:-1, None], breaks[1:, None]
        nodes = (0.5 * (a + b) + 0.5 * (b - a) * x).ravel()
        nodes[:: degree + 1] = breaks[:-1]
        nodes[degree:: degree + 1] = breaks[1:]
        P = periodic_lyapunov_solution(sys, alpha_s, nodes, M, Q).reshape(len(breaks) - 1, degree + 1, sys.n,
                                                                          sys.n)
        coeffs, bad = [], []
        for i in range(len(breaks) - 1):
            c = cheb.chebfit(x, P[i].reshape(degree + 1, -1), degree).reshape(degree + 1, sys.n, sys.n)
            c = 0.5 * (c + np.swapaxes(c, 1, 2))
            coeffs.append(c)
            top = float(np.abs(c).max())
            if float(np.abs(c[-2:]).max()) > TAIL_TOL * top:
                bad.append(i)
        if not bad or len(breaks) - 1 + len(bad) > MAX_PIECES:
            return breaks, coeffs
        mids = 0.5 * (breaks[np.array(bad)] + breaks[np.array(bad) + 1])
        breaks = np.sort(np.concatenate([breaks, mids]))


def _piece_series(c: np.ndarray, half: float) -> list[np.ndarray]:
    """The interpolant and all its nonzero derivative series in t (a polynomial: finitely many)."""
    series = [c]
    while series[-1].shape[0] > 1:
        series.append(cheb.chebder(series[-1]) / half)
    return series


def _T(M: np.ndarray) -> np.ndarray:
    return np.swapaxes(M, 1, 2)


def _sym(M: np.ndarray) -> np.ndarray:
    return 0.5 * (M + _T(M))


def _lam_max_on_segment(R: np.ndarray, dR: np.ndarray, r: np.ndarray) -> np.ndarray:
    """max over |s| <= r of lambda_max(R + s dR): convex in s, so at an end."""
    rr = r[:, None, None]
    return np.maximum(np.linalg.eigvalsh(R - rr * dR)[:, -1], np.linalg.eigvalsh(R + rr * dR)[:, -1])


def _taylor_upper(M0: np.ndarray, M1: np.ndarray, M2: np.ndarray, rest: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Bound on lambda_max(M(c + s)) over |s| <= r from M = M0 + s M1 + s^2/2 M2 + O(s^3):
    lambda_max is subadditive, s^2 M2 / 2 <= r^2 / 2 max(lambda_max M2, 0), and ``rest``
    bounds the cubic remainder's norm (r^3 / 6 sup ||M'''||)."""
    return (_lam_max_on_segment(M0, M1, r) + 0.5 * r * r * np.maximum(np.linalg.eigvalsh(M2)[:, -1], 0.0)
            + rest)


def _prove_piece(c: np.ndarray, a: float, b: float, alpha: float, A0: TrigMatrix, w: float,
                 budget: int) -> tuple[bool, int, float, float, float, str]:
    """Bisect [a, b] until every sub-interval is proved; (ok, used, margin, lam_lo, lam_hi, why).

    On I = [c - r, c + r]: R(c + s) = R(c) + s R'(c) + s^2 / 2 R''(c) + s^3 / 6 R'''(xi). R(c), R'(c)
    and R''(c) are evaluated (their cancellations kept); only sup_I ||R'''|| is bounded, entrywise,
    from the interpolant's values at c and coefficient sums and A's values at c and Fourier
    coefficients. P's eigenvalues likewise.
    """
    half = 0.5 * (b - a)
    series = _piece_series(c, half)
    while len(series) < 6:
        series.append(np.zeros_like(c[:1]))
    dA = [A0]
    for _ in range(4):
        dA.append(_derivative(dA[-1], w))
    G4 = _abs_sum(dA[4])
    n = c.shape[1]
    fe = ROUNDING * (n + c.shape[0]) * np.finfo(float).eps
    centres = a + (np.arange(START_SPLIT) + 0.5) * (b - a) / START_SPLIT
    radius = np.full(START_SPLIT, 0.5 * (b - a) / START_SPLIT)
    used, margin, lam_lo, lam_hi = 0, math.inf, math.inf, 0.0
    al = abs(alpha)
    nrm = np.linalg.norm
    fact = (1.0, 1.0, 2.0, 6.0, 24.0)
    while centres.size:
        used += centres.size
        if used > budget:
            return False, used, margin, lam_lo, lam_hi, "the proof needs more sub-intervals than its budget"
        x = (2 * centres - a - b) / (b - a)
        P = [np.moveaxis(cheb.chebval(x, s), -1, 0) for s in series]  # every derivative at c
        r = radius[:, None, None]
        # sup over I of |P^(j)|, j = 0..4: P is a polynomial, so its Taylor series at c is finite and
        # sum_i |P^(j+i)(c)| r^i / i! bounds it exactly (up to rounding)
        absD = [np.abs(M) for M in P]
        sP = []
        for j in range(5):
            acc, term = np.zeros_like(absD[0]), 1.0
            for i in range(len(P) - j):
                acc = acc + absD[j + i] * (term if i == 0 else r ** i / math.factorial(i))
            sP.append(acc * (1 + 1e-12))
        th = w * centres
        Av = [d(th) for d in dA[:4]]  # A and 3 derivatives at c
        sA = [sum(np.abs(Av[j + i]) * r ** i / fact[i] for i in range(4 - j)) + r ** (4 - j) / fact[4 - j] * G4
              for j in range(4)]
        AT = [_T(M) for M in Av]
        R0 = _sym(P[1] + 2 * AT[0] @ P[0] + 2 * alpha * P[0])
        R1 = _sym(P[2] + 2 * (AT[1] @ P[0] + AT[0] @ P[1]) + 2 * alpha * P[1])
        R2 = _sym(P[3] + 2 * (AT[2] @ P[0] + 2 * AT[1] @ P[1] + AT[0] @ P[2]) + 2 * alpha * P[2])
        sAT = [_T(M) for M in sA]
        R3 = (sP[4] + 2 * _sym(sAT[3] @ sP[0] + 3 * sAT[2] @ sP[1] + 3 * sAT[1] @ sP[2] + sAT[0] @ sP[3])
              + 2 * al * sP[3])
        absP = [np.abs(M) for M in P]
        absAT = [np.abs(M) for M in AT]
        size = (absP[1] + 2 * absAT[0] @ absP[0] + 2 * al * absP[0]
                + r * (absP[2] + 2 * (absAT[1] @ absP[0] + absAT[0] @ absP[1]) + 2 * al * absP[1])
                + r * r * (absP[3] + 2 * (absAT[2] @ absP[0] + 2 * absAT[1] @ absP[1] + absAT[0] @ absP[2])
                           + 2 * al * absP[2]))
        err = fe * 2 * nrm(size, axis=(1, 2))
        lam_R = _taylor_upper(R0, R1, R2, radius ** 3 / 6 * nrm(R3, axis=(1, 2)) + err, radius)
        errP = fe * 2 * nrm(absP[0] + r * absP[1] + r * r * absP[2], axis=(1, 2))
        restP = radius ** 3 / 6 * nrm(sP[3], axis=(1, 2)) + errP
        lo_P = -_taylor_upper(-P[0], -P[1], -P[2], restP, radius)
        hi_P = _taylor_upper(P[0], P[1], P[2], restP, radius)
        if not np.all(np.isfinite(lam_R)) or not np.all(np.isfinite(lo_P)):
            return False, used, margin, lam_lo, lam_hi, "non-finite values in the interpolant or in A(t)"
        eigP = np.linalg.eigvalsh(P[0])
        hopeless = np.linalg.eigvalsh(R0)[:, -1] + err >= 0  # R itself is not negative at c
        if np.any(hopeless):
            i = int(np.argmax(hopeless))
            return False, used, margin, lam_lo, lam_hi, (
                f"R(t) is not negative definite at t = {float(centres[i]):.6g} s (lambda_max R = "
                f"{float(np.linalg.eigvalsh(R0[i])[-1]):.3g}, cond P = {eigP[i, -1] / eigP[i, 0]:.3g}): the "
                "interpolant is not accurate enough at this rate in double precision")
        # proved, and P's eigenvalue bounds within KAPPA_SLACK of the values at c (a tight kappa)
        ok = ((lam_R < 0) & (lo_P >= (1 - KAPPA_SLACK) * eigP[:, 0])
              & (hi_P <= (1 + KAPPA_SLACK) * eigP[:, -1]))
        if np.any(ok):
            margin = min(margin, float(np.min(-lam_R[ok])))
            lam_lo = min(lam_lo, float(np.min(lo_P[ok])))
            lam_hi = max(lam_hi, float(np.max(hi_P[ok])))
        bad = ~ok
        tiny = bad & (radius < 1e-12 * max(1.0, b))
        if np.any(tiny):
            i = int(np.argmax(tiny))
            return False, used, margin, lam_lo, lam_hi, (
                f"the inequality fails near t = {float(centres[i]):.6g} s (lambda_max R = "
                f"{float(np.linalg.eigvalsh(R0[i])[-1]):.3g}, lambda_min P = "
                f"{float(np.linalg.eigvalsh(P[0][i])[0]):.3g})")
        rb = radius[bad] / 2
        centres = np.concatenate([centres[bad] - rb, centres[bad] + rb])
        radius = np.concatenate([rb, rb])
    return True, used, margin, lam_lo, lam_hi, ""


def _jump_rate_loss(coeffs: list[np.ndarray], lows: list[float], T: float) -> float:
    """Rate charged for the interpolants' rounding jumps at the junctions (the period's end too):
    V may grow there by 1 + ||jump|| / lambda_min, once per junction and period."""
    n = coeffs[0].shape[1]
    fe = ROUNDING * (n + coeffs[0].shape[0]) * np.finfo(float).eps
    total = 0.0
    for i in range(len(coeffs)):
        j = (i + 1) % len(coeffs)
        left = cheb.chebval(1.0, coeffs[i])
        right = cheb.chebval(-1.0, coeffs[j])
        jump = float(np.linalg.norm(right - left, 2)) + fe * float(np.linalg.norm(left) + np.linalg.norm(right))
        total += math.log1p(jump / lows[i])
    return total / (2.0 * T)


def _certify_at(sys: PeriodicSystem, fl: FloquetResult, target: float, Q: np.ndarray | None, degree: int,
                pieces: int | None, progress: Callable[[str], None] | None,
                budget: int = MAX_SUBINTERVALS) -> OdeCertificate:
    """One attempt at rate ``target`` (below the exact rate)."""
    t0 = time.perf_counter()
    exact, T = fl.rate, sys.period
    assert sys.trig is not None
    alpha_s = target + SHIFT * (exact - target)
    w = 2 * math.pi / T
    sec: dict[str, float] = {}
    try:
        n0 = pieces or max(4, 2 * sys.trig.degree)
        breaks, coeffs = _fit(sys, alpha_s, fl.monodromy, degree, n0, Q)
    except CertificationError as exc:
        return _refused(str(exc), exact, T, t0)
    sec["solve"] = time.perf_counter() - t0
    if progress:
        progress(f"alpha {target:.6g}/s: P(t) on {len(coeffs)} pieces of degree {degree}")
    t2 = time.perf_counter()
    used, margin, lam_lo, lam_hi = 0, math.inf, math.inf, 0.0
    lows = []
    for i, c in enumerate(coeffs):
        ok, k, m, lo, hi, why = _prove_piece(c, breaks[i], breaks[i + 1], target, sys.trig, w,
                                             budget - used)
        used += k
        if not ok:
            sec["prove"] = time.perf_counter() - t2
            st = (f"not certified at alpha = {target:.6g}/s on piece {i} [{breaks[i]:.4g}, {breaks[i + 1]:.4g}] s: "
                  f"{why}")
            return OdeCertificate(False, math.nan, exact, alpha_s, None, st, T, breaks, (), used,
                                  seconds={**sec, "total": time.perf_counter() - t0})
        lows.append(lo)
        margin, lam_lo, lam_hi = min(margin, m), min(lam_lo, lo), max(lam_hi, hi)
    sec["prove"] = time.perf_counter() - t2
    proved = target - _jump_rate_loss(coeffs, lows, T)
    kappa = math.sqrt(lam_hi / lam_lo)
    status = (f"certified: rate {proved:.6g}/s for every t ({proved / exact:.4f} of the exact rate "
              f"{exact:.6g}/s), kappa {kappa:.4g}; P(t) on {len(coeffs)} Chebyshev pieces of degree {degree}, "
              f"proved on {used} sub-intervals")
    return OdeCertificate(True, proved, exact, alpha_s, kappa, status, T, breaks, tuple(coeffs), used,
                          margin, {**sec, "total": time.perf_counter() - t0})


def certify_lyapunov_ode(sys: PeriodicSystem, alpha: float | None = None, fraction: float = DEFAULT_FRACTION,
                         floquet_result: FloquetResult | None = None, Q: np.ndarray | None = None,
                         degree: int = CHEB_DEGREE, pieces: int | None = None,
                         progress: Callable[[str], None] | None = None,
                         max_subintervals: int = MAX_SUBINTERVALS) -> OdeCertificate:
    """Prove exponential stability with the periodic solution of the Lyapunov ODE, for every t.

    With ``alpha`` given, that rate is tried alone. Otherwise ``fraction`` of the exact rate is
    tried first, then the smaller fractions of ``FALLBACK_FRACTIONS`` (a defective or strongly
    non-normal monodromy makes P ill-conditioned near the exact rate, beyond what double
    precision resolves); the first proved is returned, with the attempts in its status.

    Parameters
    ----------
    sys : PeriodicSystem
        The system; A(t) must be a trigonometric polynomial (``sys.trig``).
    alpha : float, optional
        The rate to prove [1/s].
    fraction : float
        The first rate tried, as a fraction of the exact rate, in (0, 1).
    floquet_result : FloquetResult, optional
        The system's Floquet analysis, if already computed.
    Q : numpy.ndarray, optional
        Right-hand side of the equation (identity by default), symmetric positive definite.
    degree : int
        Degree of each piece's Chebyshev interpolant.
    pieces : int, optional
        Initial number of pieces (split further where the interpolant needs it).
    progress : callable, optional
        Called with a short text after each step.
    max_subintervals : int
        Budget of sub-intervals of the proof, per rate tried.

    Returns
    -------
    OdeCertificate
        ``certified`` with the proved rate, kappa and P(t); otherwise the reason.

    Raises
    ------
    CertificationError
        If ``fraction`` is not in (0, 1) or ``degree`` < 2.
    """
    t0 = time.perf_counter()
    if not 0.0 < fraction < 1.0:
        raise CertificationError(f"fraction must be in (0, 1), got {fraction}")
    if degree < 2:
        raise CertificationError(f"degree must be >= 2, got {degree}")
    fl = floquet_result or floquet(sys)
    exact, T = fl.rate, sys.period
    if sys.trig is None or sys.breakpoints:
        return _refused("the Lyapunov-ODE route needs A(t) as a trigonometric polynomial without "
                        "breakpoints (its derivative bounds come from the Fourier coefficients)", exact, T, t0)
    if not (math.isfinite(exact) and exact > 0):
        return _refused(f"the system is not exponentially stable (exact rate {exact:.6g}/s)", exact, T, t0)
    if alpha is not None:
        targets = [float(alpha)]
        if not math.isfinite(targets[0]) or targets[0] >= exact:
            return _refused(f"alpha = {targets[0]:.6g}/s is not below the exact rate {exact:.6g}/s", exact, T, t0)
    else:
        targets = [f * exact for f in (fraction, *FALLBACK_FRACTIONS) if f <= fraction]
    failed: list[str] = []
    cert = None
    for target in targets:
        cert = _certify_at(sys, fl, target, Q, degree, pieces, progress, max_subintervals)
        if cert.certified:
            break
        failed.append(f"{target / exact:.2f}")
    assert cert is not None
    status = cert.status
    if failed and cert.certified:
        status += f" (not provable at {', '.join(failed)} of the exact rate)"
    elif failed and len(failed) > 1:
        status += f" (also tried {', '.join(failed[:-1])} of the exact rate)"
    return dataclasses.replace(cert, status=status,
                               seconds={"floquet": fl.seconds, **cert.seconds, "total": time.perf_counter() - t0})
