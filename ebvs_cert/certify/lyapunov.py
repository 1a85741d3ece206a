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
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import cvxpy as cp
import numpy as np

from ..exceptions import CertificationError
from .ltv import FloquetResult, PeriodicSystem, TrigMatrix, floquet
from .trigsdp import TrigPoly, gram_constraint, gram_lower_bound

__all__ = [
    "LyapunovCertificate",
    "PeriodicLyapunovProblem",
    "certify_rate",
    "max_certified_rate",
    "verify_lyapunov",
    "DEFAULT_DEGREE",
    "VERIFY_GRID",
]

DEFAULT_DEGREE = 4
VERIFY_GRID = 4096
DEFAULT_MARGIN = 1e-5
SOLVER = "CLARABEL"


@dataclass(frozen=True)
class LyapunovCertificate:
    """Result of one periodic-Lyapunov SDP at a fixed rate, after verification."""

    certified: bool
    rate: float
    degree: int
    kappa: float | None
    gamma: float | None
    solver_status: str
    margin_grid: float | None
    margin_gram: float | None
    p_min: float | None
    p_max: float | None
    solve_seconds: float
    verify_seconds: float
    status: str
    P: TrigMatrix | None = field(default=None, repr=False)
    period: float = 1.0
    margin_lipschitz: float | None = None

    def P_of_t(self, t) -> np.ndarray:
        """P(t), shape (..., n, n)."""
        if self.P is None:
            raise CertificationError("no P(t): the SDP returned no solution")
        return self.P(2 * math.pi * np.asarray(t, dtype=float) / self.period)

    def to_dict(self) -> dict[str, Any]:
        return {
            "certified": self.certified,
            "rate": self.rate,
            "degree": self.degree,
            "kappa": self.kappa,
            "gamma": self.gamma,
            "solver_status": self.solver_status,
            "margin_grid": self.margin_grid,
            "margin_gram": self.margin_gram,
            "margin_lipschitz": self.margin_lipschitz,
            "p_min": self.p_min,
            "p_max": self.p_max,
            "solve_seconds": self.solve_seconds,
            "verify_seconds": self.verify_seconds,
            "status": self.status,
        }


def solve_status(problem: cp.Problem) -> str:
    """Solve with clarabel; the status as text ("optimal", "infeasible", "optimal_inaccurate",
    "solver_error: ..."). cvxpy's warning on inaccurate solutions is silenced: the status says it,
    and the callers turn anything but "optimal" into "not certified"."""
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Solution may be inaccurate")
            problem.solve(solver=SOLVER)
        return str(problem.status)
    except cp.error.SolverError as exc:
        return f"solver_error: {exc}"


def _require_trig(sys: PeriodicSystem) -> TrigMatrix:
    if sys.trig is None:
        raise CertificationError(
            "A(t) is not a trigonometric polynomial in t (or was given as a plain callable), "
            "so the every-t SDP proof is not available; build the system with "
            "PeriodicSystem.from_sympy / from_fourier, or use Floquet analysis only"
        )
    return sys.trig


def _decay_poly(A: TrigPoly, P: TrigPoly, w: float, alpha) -> TrigPoly:
    """-(A^T P + P A + w dP/dtheta + 2 alpha P)."""
    return -(A.T() @ P + P @ A + P.derivative().scale(w) + P.scale(2 * alpha))


class PeriodicLyapunovProblem:
    """One compiled SDP for (system(s), degree); the rate alpha is a cvxpy Parameter.

    Re-solving at a new alpha reuses the compiled problem (DPP), so a rate
    search costs one compilation and a few clarabel solves. Given several
    systems of the same period and size (the vertices of a parameter box),
    one common P(t) is sought for all of them.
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
        self.systems = systems
        self.sys = ref
        self.degree = int(degree)
        self.margin = float(margin)
        n = ref.n
        self.w = 2 * math.pi / ref.period
        self.alpha = cp.Parameter(name="alpha")
        self.Pvars = {i: cp.Variable((n, n), symmetric=True, name=f"P{i}")
                      for i in range(2 * self.degree + 1)}
        P = TrigPoly(dict(self.Pvars), (n, n))
        self.gamma = cp.Variable(name="gamma")
        I = np.eye(n)
        cons = []
        self.X_dec = []
        for s in systems:
            A = TrigPoly.from_trig_matrix(_require_trig(s))
            L = _decay_poly(A, P, self.w, self.alpha).add_constant(-self.margin * I)
            X, c, m = gram_constraint(L, n)
            self.X_dec.append((X, m))
            cons += c
        self.X_low, c2, self.m_low = gram_constraint(P.add_constant(-I), n)
        self.X_up, c3, self.m_up = gram_constraint((-P).add_constant(self.gamma * I), n)
        self.problem = cp.Problem(cp.Minimize(self.gamma), cons + c2 + c3)

    def solve(self, alpha: float, verify_grid: int = VERIFY_GRID) -> LyapunovCertificate:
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
        for s, (X, m) in zip(self.systems, self.X_dec):
            grams = {"dec": (X.value, m), "low": (self.X_low.value, self.m_low),
                     "up": (self.X_up.value, self.m_up)}
            certs.append(verify_lyapunov(
                s, P, float(alpha), degree=self.degree, margin=self.margin,
                gamma=float(self.gamma.value), grams=grams, solver_status=status,
                solve_seconds=solve_s, n_grid=verify_grid,
            ))
        worst = min(certs, key=lambda c: (c.certified, c.margin_gram or -math.inf))
        if len(certs) > 1 and worst.certified:
            return dataclasses.replace(
                worst, status=worst.status + f"; common P(t) for all {len(certs)} vertex systems")
        return worst


def verify_lyapunov(
    sys: PeriodicSystem, P: TrigPoly, alpha: float, degree: int | None = None,
    margin: float = 0.0, gamma: float | None = None, grams: dict | None = None,
    solver_status: str = "given", solve_seconds: float = 0.0, n_grid: int = VERIFY_GRID,
) -> LyapunovCertificate:
    """Check a periodic P(theta) independently of the solver.

    Two routes, both must give a positive margin:

    * grid: A(t) evaluated from ``sys.A`` itself (not from the trig coefficients
      the SDP used) at ``n_grid`` points per period; ``margin_grid`` is the
      minimum eigenvalue of -(Pdot + A^T P + P A + 2 alpha P) there;
    * proof for every t: with the solver's Gram matrices X, lambda_min(L(theta))
      >= margin + (1 + m) lambda_min(X) - sum_q ||L_q - G_q(X)||_2 (``margin_gram``);
      without them (a P from elsewhere), the grid minimum less a Lipschitz bound
      times half the grid spacing (``margin_lipschitz``) stands in for it.

    kappa = sqrt(p_max / p_min) uses the proved bounds on the eigenvalues of P.
    """
    t0 = time.perf_counter()
    n = sys.n
    Pm = P.to_trig_matrix()
    w = 2 * math.pi / sys.period
    theta = np.arange(n_grid) * (2 * math.pi / n_grid)
    Pg = Pm(theta)
    dPg = P.derivative().to_trig_matrix()(theta) * w
    Ag = np.stack([sys.A(th / w) for th in theta])
    Lg = -(np.transpose(Ag, (0, 2, 1)) @ Pg + Pg @ Ag + dPg + 2 * alpha * Pg)
    Lg = 0.5 * (Lg + np.transpose(Lg, (0, 2, 1)))
    margin_grid = float(np.linalg.eigvalsh(Lg)[:, 0].min())
    lam_P = np.linalg.eigvalsh(0.5 * (Pg + np.transpose(Pg, (0, 2, 1))))
    A_trig = TrigPoly.from_trig_matrix(_require_trig(sys))
    L = _decay_poly(A_trig, P, w, alpha)
    h = math.pi / n_grid  # half spacing in theta
    margin_lip = margin_grid - L.to_trig_matrix().derivative_norm_bound() * h
    lipP = Pm.derivative_norm_bound() * h
    p_min = float(lam_P[:, 0].min() - lipP)
    p_max = float(lam_P[:, -1].max() + lipP)
    margin_gram = None
    if grams is not None:
        I = np.eye(n)
        polys = {"dec": L.add_constant(-margin * I), "low": P.add_constant(-I),
                 "up": (-P).add_constant(gamma * I)}
        lb = {}
        for key, (X, m) in grams.items():
            lb[key] = gram_lower_bound(polys[key], X, m, n)
        margin_gram = margin + lb["dec"]
        p_min = max(p_min, 1.0 + lb["low"])   # P - I >= lb["low"] for every theta
        p_max = min(p_max, gamma - lb["up"])  # gamma I - P >= lb["up"] for every theta
    verify_s = time.perf_counter() - t0
    proof = margin_gram if margin_gram is not None else margin_lip
    ok_grid = math.isfinite(margin_grid) and margin_grid > 0
    ok_proof = math.isfinite(proof) and proof > 0
    ok_P = p_min > 0
    certified = ok_grid and ok_proof and ok_P and solver_status in (cp.OPTIMAL, "given")
    kappa = math.sqrt(p_max / p_min) if ok_P else None
    proof_name = "Gram" if margin_gram is not None else "Lipschitz"
    if certified:
        status = (f"certified: rate alpha = {alpha:.6g} with P(t) of degree {degree}, verified "
                  f"margins: grid {margin_grid:.3g} > 0, {proof_name} (every t) {proof:.3g} > 0; "
                  f"kappa = {kappa:.6g}")
    else:
        reasons = []
        if solver_status not in (cp.OPTIMAL, "given"):
            reasons.append(f"solver status {solver_status}")
        if not ok_grid:
            reasons.append(f"grid margin {margin_grid:.3g} <= 0")
        if not ok_proof:
            reasons.append(f"{proof_name} margin {proof:.3g} <= 0")
        if not ok_P:
            reasons.append("P(t) not verified positive definite")
        status = f"not certified at alpha = {alpha:.6g}: verification failed ({', '.join(reasons)})"
    return LyapunovCertificate(
        certified=certified, rate=float(alpha), degree=degree if degree is not None else P.degree,
        kappa=kappa, gamma=gamma, solver_status=solver_status, margin_grid=margin_grid,
        margin_gram=margin_gram, p_min=p_min, p_max=p_max, solve_seconds=solve_seconds,
        verify_seconds=verify_s, status=status, P=Pm, period=sys.period,
        margin_lipschitz=float(margin_lip),
    )


def certify_rate(sys: PeriodicSystem, alpha: float, degree: int = DEFAULT_DEGREE,
                 margin: float = DEFAULT_MARGIN) -> LyapunovCertificate:
    """Smallest-kappa periodic certificate of rate ``alpha`` (one SDP, verified)."""
    if not math.isfinite(alpha):
        raise CertificationError(f"alpha must be finite, got {alpha}")
    return PeriodicLyapunovProblem(sys, degree, margin).solve(alpha)


@dataclass(frozen=True)
class RateSearch:
    """Largest certified rate found by :func:`max_certified_rate`."""

    best: LyapunovCertificate | None
    floquet: FloquetResult
    tried: tuple[tuple[float, bool], ...]
    seconds: float

    @property
    def certified(self) -> bool:
        return self.best is not None and self.best.certified

    @property
    def rate(self) -> float | None:
        return self.best.rate if self.certified else None

    @property
    def status(self) -> str:
        if self.certified:
            return (f"{self.best.status}; {self.best.rate / self.floquet.rate:.4f} of the Floquet "
                    f"rate {self.floquet.rate:.6g}")
        if not self.floquet.stable:
            return f"not certified: {self.floquet.status} (no Lyapunov certificate can exist)"
        return "not certified: no rate in (0, alpha_star) passed the SDP and its verification"


def max_certified_rate(
    sys: PeriodicSystem, degree: int = DEFAULT_DEGREE, fractions=(0.999, 0.99, 0.95, 0.8, 0.5, 0.2, 0.0),
    refine: int = 3, fl: FloquetResult | None = None, margin: float = DEFAULT_MARGIN,
) -> RateSearch:
    """Largest certifiable rate, searching down from the Floquet rate alpha_star.

    Tries alpha = f * alpha_star for the ``fractions`` (first success wins), then
    ``refine`` bisection steps between the best success and the failure above it.
    An unstable or marginal system (rho(M) >= 1) gets no SDP at all.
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
