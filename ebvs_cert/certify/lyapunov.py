"""Periodic Lyapunov certificates P(t) by SDP, proved for every t and verified independently.

P(theta), theta = 2 pi t / T, is a real symmetric trigonometric polynomial of
degree N. The SDP asks, for every theta (exactly, by the Gram constraints of
:mod:`ebvs_cert.trigsdp`),

    -(Pdot + A^T P + P A + 2 alpha P) >= margin I,    I <= P <= gamma I,

and minimises gamma, so kappa = sqrt(gamma) bounds the transient:
||x(t)|| <= kappa e^{-alpha (t - s)} ||x(s)||. A constant P cannot certify
any positive rate for the paper's system (A(t) e1 = 0 where cos(wt) = 0);
a periodic P(t) reaches any alpha < alpha_star = -ln rho(M) / T as N grows.

Nothing is called certified on the solver's word. The returned P is checked
(1) on a dense theta grid against A(t) evaluated from the system itself, with
a Lipschitz bound on the minimum eigenvalue between grid points, and (2) by
the Gram residual: lambda_min(L) >= margin + (1 + m) lambda_min(X) - sum ||R_q||.
Both lower bounds must be positive.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import cvxpy as cp
import numpy as np

from ..exceptions import CertificationError
from .certificate import (
    VERIFY_GRID,
    LyapunovCertificate,
    decay_poly,
    periodic_matrix,
    solve_status,
    verify_lyapunov,
)
from .ltv import FloquetResult, PeriodicSystem, floquet, require_trig
from .trigsdp import MAX_SDP_COST, TrigPoly, check_sdp_size, gram_constraint, gram_side, sdp_cost

__all__ = [
    "LyapunovCertificate",
    "PeriodicLyapunovProblem",
    "RateSearch",
    "certify_rate",
    "max_certified_rate",
    "verify_lyapunov",
    "solve_status",
    "periodic_matrix",
    "check_lyapunov_size",
    "DEFAULT_DEGREE",
    "VERIFY_GRID",
]

#: Degree of P(theta) by default: certifies the paper's setup at 0.99 of the Floquet rate.
DEFAULT_DEGREE = 4
#: The decay inequality is asked with this margin times I.
DEFAULT_MARGIN = 1e-5


def check_lyapunov_size(n: int, degree: int, a_degree: int = 1, n_systems: int = 1) -> None:
    """Refuse a periodic-Lyapunov SDP too large to solve here (before building it).

    Parameters
    ----------
    n : int
        State dimension.
    degree : int
        Degree of P(theta).
    a_degree : int
        Degree of A(theta) (1 for the paper's linearisation).
    n_systems : int
        Systems sharing one P(t) (vertices of a box).

    Raises
    ------
    ConfigError
        If the estimated size exceeds :data:`~ebvs_cert.certify.trigsdp.MAX_SDP_COST`.
    """
    def sides(d: int) -> list[int]:
        return [gram_side(d + a_degree, n)] * n_systems + [gram_side(d, n)] * 2

    what = f"a periodic Lyapunov SDP of degree {degree} on {n} states" + (
        f" ({n_systems} systems)" if n_systems > 1 else "")
    if sdp_cost(sides(degree), n) > MAX_SDP_COST:
        fits = max((d for d in range(degree) if sdp_cost(sides(d), n) <= MAX_SDP_COST), default=None)
        what += f" (degree <= {fits} fits here)" if fits is not None else " (no degree fits here)"
    check_sdp_size(sides(degree), n, what)


class PeriodicLyapunovProblem:
    """One compiled SDP for (system(s), degree); the rate alpha is a cvxpy Parameter.

    Re-solving at a new alpha reuses the compiled problem (DPP), so a rate
    search costs one compilation and a few clarabel solves. Given several
    systems of the same period and size (the vertices of a parameter box),
    one common P(t) is sought for all of them.

    Parameters
    ----------
    sys : PeriodicSystem or sequence of PeriodicSystem
        The system(s), each with exact Fourier coefficients.
    degree : int
        Degree N of P(theta).
    margin : float
        The decay inequality is asked with ``margin`` I.

    Raises
    ------
    CertificationError
        If the degree or margin is invalid, no system is given, the systems differ in size or
        period, or one is not a trigonometric polynomial.
    ConfigError
        If the SDP would be too large to solve here (see
        :func:`~ebvs_cert.certify.trigsdp.check_sdp_size`); checked before any cvxpy object is built.
    """

    def __init__(self, sys: PeriodicSystem | Sequence[PeriodicSystem], degree: int = DEFAULT_DEGREE,
                 margin: float = DEFAULT_MARGIN) -> None:
        if not isinstance(degree, (int, np.integer)) or degree < 0:
            raise CertificationError(f"degree must be a non-negative integer, got {degree!r}")
        if not margin > 0:
            raise CertificationError("margin must be positive")
        systems = [sys] if isinstance(sys, PeriodicSystem) else list(sys)
        if not systems:
            raise CertificationError("no system given")
        ref = systems[0]
        for other in systems[1:]:
            if other.n != ref.n or not math.isclose(other.period, ref.period, rel_tol=1e-12):
                raise CertificationError("a common P(t) needs systems of one size and one period")
        trigs = [require_trig(s) for s in systems]
        n = ref.n
        a_deg = max(t.degree for t in trigs)
        check_lyapunov_size(n, int(degree), a_deg, len(systems))
        self.systems = systems
        self.sys = ref
        self.degree = int(degree)
        self.margin = float(margin)
        self.w = 2 * math.pi / ref.period
        self.alpha = cp.Parameter(name="alpha")
        self.Pvars = {i: cp.Variable((n, n), symmetric=True, name=f"P{i}")
                      for i in range(2 * self.degree + 1)}
        P = TrigPoly(dict(self.Pvars), (n, n))
        self.gamma = cp.Variable(name="gamma")
        I = np.eye(n)
        cons: list[cp.Constraint] = []
        self.X_dec: list[tuple[cp.Variable, int]] = []
        for tm in trigs:
            A = TrigPoly.from_trig_matrix(tm)
            L = decay_poly(A, P, self.w, self.alpha).add_constant(-self.margin * I)
            X, c, m = gram_constraint(L, n)
            self.X_dec.append((X, m))
            cons += c
        self.X_low, c2, self.m_low = gram_constraint(P.add_constant(-I), n)
        self.X_up, c3, self.m_up = gram_constraint((-P).add_constant(self.gamma * I), n)
        self.problem = cp.Problem(cp.Minimize(self.gamma), cons + c2 + c3)

    def solve(self, alpha: float, verify_grid: int = VERIFY_GRID) -> LyapunovCertificate:
        """Solve at rate ``alpha`` and verify the result independently.

        Parameters
        ----------
        alpha : float
            The exponential rate [1/s] to certify.
        verify_grid : int
            Points per period of the grid check.

        Returns
        -------
        LyapunovCertificate
            ``certified`` only when the solver says optimal and both checks pass; with
            several systems, the worst of their verifications.
        """
        self.alpha.value = float(alpha)
        t0 = time.perf_counter()
        status = solve_status(self.problem)
        solve_s = time.perf_counter() - t0
        if status != cp.OPTIMAL:
            why = ("infeasible at this rate and degree" if status.startswith("infeasible") else
                   "inaccurate solution is not a certificate" if "inaccurate" in status else status)
            return LyapunovCertificate(
                certified=False, rate=float(alpha), degree=self.degree, kappa=None, gamma=None,
                solver_status=status, margin_grid=None, margin_gram=None, p_min=None, p_max=None,
                solve_seconds=solve_s, verify_seconds=0.0,
                status=f"not certified at alpha = {alpha:.6g}: solver status '{status}' ({why})",
                period=self.sys.period,
            )
        P = TrigPoly({i: v.value for i, v in self.Pvars.items()}, (self.sys.n, self.sys.n)).value()
        certs = []
        gamma = float(np.asarray(self.gamma.value))
        for s, (X, m) in zip(self.systems, self.X_dec):
            grams = {"dec": (np.asarray(X.value), m), "low": (np.asarray(self.X_low.value), self.m_low),
                     "up": (np.asarray(self.X_up.value), self.m_up)}
            certs.append(verify_lyapunov(
                s, P, float(alpha), degree=self.degree, margin=self.margin,
                gamma=gamma, grams=grams, solver_status=status,
                solve_seconds=solve_s, n_grid=verify_grid,
            ))
        worst = min(certs, key=lambda c: (c.certified, c.margin_gram or -math.inf))
        if len(certs) > 1 and worst.certified:
            return dataclasses.replace(
                worst, status=worst.status + f"; common P(t) for all {len(certs)} vertex systems")
        return worst


def certify_rate(sys: PeriodicSystem, alpha: float, degree: int = DEFAULT_DEGREE,
                 margin: float = DEFAULT_MARGIN) -> LyapunovCertificate:
    """Smallest-kappa periodic certificate of rate ``alpha`` (one SDP, verified).

    Parameters
    ----------
    sys : PeriodicSystem
        The system.
    alpha : float
        The rate [1/s].
    degree : int
        Degree of P(theta).
    margin : float
        Margin of the decay inequality.

    Returns
    -------
    LyapunovCertificate
        The verified result.

    Raises
    ------
    CertificationError
        If alpha is not finite or the system has no Fourier coefficients.
    """
    if not math.isfinite(alpha):
        raise CertificationError(f"alpha must be finite, got {alpha}")
    return PeriodicLyapunovProblem(sys, degree, margin).solve(alpha)


@dataclass(frozen=True)
class RateSearch:
    """Largest certified rate found by :func:`max_certified_rate`.

    Attributes
    ----------
    best : LyapunovCertificate or None
        The certificate of the largest rate that passed (None if none did).
    floquet : FloquetResult
        The Floquet analysis the search started from.
    tried : tuple of (float, bool)
        Every rate tried and whether it was certified, in order.
    seconds : float
        Time taken.
    """

    best: LyapunovCertificate | None
    floquet: FloquetResult
    tried: tuple[tuple[float, bool], ...]
    seconds: float

    @property
    def certified(self) -> bool:
        """True when some rate was certified."""
        return self.best is not None and self.best.certified

    @property
    def rate(self) -> float | None:
        """The largest certified rate [1/s], None if none."""
        return self.best.rate if self.best is not None and self.best.certified else None

    def P(self, t: Any) -> np.ndarray:
        """P(t) of the best certificate, at times t in seconds.

        Parameters
        ----------
        t : float or array_like
            Times [s].

        Returns
        -------
        numpy.ndarray
            Shape (n, n) for a scalar t, (len(t), n, n) for an array.

        Raises
        ------
        CertificationError
            If no rate was certified.
        """
        if self.best is None:
            raise CertificationError(f"no P(t): {self.status}")
        return self.best.P(t)

    @property
    def status(self) -> str:
        """The verdict in words."""
        if self.best is not None and self.best.certified:
            return (f"{self.best.status}; {self.best.rate / self.floquet.rate:.4f} of the Floquet "
                    f"rate {self.floquet.rate:.6g}")
        if not self.floquet.stable:
            return f"not certified: {self.floquet.status} (no Lyapunov certificate can exist)"
        return "not certified: no rate in (0, alpha_star) passed the SDP and its verification"

    def to_dict(self) -> dict[str, Any]:
        """The search as plain numbers and lists, JSON-ready.

        Returns
        -------
        dict
            ``certified``, ``rate``, ``status``, the best certificate, the Floquet result and
            the rates tried; :meth:`from_dict` reads it back.
        """
        return {
            "certified": self.certified,
            "rate": self.rate,
            "status": self.status,
            "best": None if self.best is None else self.best.to_dict(),
            "floquet": self.floquet.to_dict(),
            "tried": [[a, ok] for a, ok in self.tried],
            "seconds": self.seconds,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RateSearch:
        """Read back :meth:`to_dict`.

        Parameters
        ----------
        data : mapping
            As :meth:`to_dict` returns it.

        Returns
        -------
        RateSearch
            Equal to the one written.
        """
        best = data.get("best")
        return cls(
            best=None if best is None else LyapunovCertificate.from_dict(best),
            floquet=FloquetResult.from_dict(data["floquet"]),
            tried=tuple((float(a), bool(ok)) for a, ok in data["tried"]),
            seconds=float(data["seconds"]),
        )


def max_certified_rate(
    sys: PeriodicSystem, degree: int = DEFAULT_DEGREE,
    fractions: Iterable[float] = (0.999, 0.99, 0.95, 0.8, 0.5, 0.2, 0.0),
    refine: int = 3, fl: FloquetResult | None = None, margin: float = DEFAULT_MARGIN,
) -> RateSearch:
    """Largest certifiable rate, searching down from the Floquet rate alpha_star.

    Tries alpha = f * alpha_star for the ``fractions`` (first success wins), then
    ``refine`` bisection steps between the best success and the failure above it.
    An unstable or marginal system (rho(M) >= 1) gets no SDP at all.

    Parameters
    ----------
    sys : PeriodicSystem
        The system (with exact Fourier coefficients).
    degree : int
        Degree of P(theta).
    fractions : iterable of float
        Fractions of alpha_star to try, largest first.
    refine : int
        Bisection steps after the first success.
    fl : FloquetResult, optional
        Floquet analysis of ``sys``, if already done.
    margin : float
        Margin of the decay inequality.

    Returns
    -------
    RateSearch
        The best certificate (``best.P(t)``), the Floquet result and every rate tried.

    Raises
    ------
    ConfigError
        If the SDP of this degree is too large to solve here.
    """
    t0 = time.perf_counter()
    fl = fl or floquet(sys)
    tried: list[tuple[float, bool]] = []
    if not fl.stable or not fl.rate > 0:
        return RateSearch(None, fl, (), time.perf_counter() - t0)
    prob = PeriodicLyapunovProblem(sys, degree, margin)
    best = None
    hi = fl.rate
    for f in fractions:
        a = f * fl.rate
        cert = prob.solve(a)
        tried.append((a, cert.certified))
        if cert.certified:
            best = cert
            break
        hi = a
    if best is not None:
        lo = best.rate
        for _ in range(refine if hi > lo else 0):
            mid = 0.5 * (lo + hi)
            cert = prob.solve(mid)
            tried.append((mid, cert.certified))
            if cert.certified:
                best, lo = cert, mid
            else:
                hi = mid
    return RateSearch(best, fl, tuple(tried), time.perf_counter() - t0)
