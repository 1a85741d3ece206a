"""ISS radius of the orbit under bounded estimation error, three ways side by side.

The estimation error enters the error dynamics as an acceleration disturbance
xi' = A(t) xi + b d, b = [0, 1]^T, |d| <= d_max = K (h_max eps_l + v_max eps_q
+ eps_q eps_l) (Corollary 2). Per unit of d_max:

* ``paper``: kappa / alpha (Corollary 2's constant-P route);
* ``certified``: an invariant ellipsoid with periodic P(t),
  [[A^T P + P A + Pdot + beta P, P b], [b^T P, -beta]] <= 0 for every t, gives
  limsup ||xi|| <= 1 / sqrt(min_t lambda_min(P(t))) (proved by Gram matrices and
  verified on a grid, like :mod:`ebvs_cert.lyapunov`);
* ``gamma_pp``: the exact asymptotic peak-to-peak gain
  sup_t max_{||c|| = 1} int_{-inf}^t |c^T Phi(t, s) b| ds: located by quadrature over one
  period plus a geometric tail, then refined and evaluated between the exact switching
  times of its bang-bang input (:func:`~ebvs_cert.certify.peak.refine_peak`); the bang-bang
  input at the quadrature's optimum, simulated, is the lower bound (``worst_case_lower``),
  so worst_case_lower <= gamma_pp <= certified radius always.

A certified radius below the simulated worst case would be a bug; it raises
:class:`~ebvs_cert.exceptions.CertificationError`.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import cvxpy as cp
import numpy as np

from ..exceptions import CertificationError
from .certificate import periodic_matrix, solve_status, system_on_grid
from .fourier import TrigMatrix
from .ltv import PeriodicSystem, floquet, require_trig
from .peak import PeakToPeak, peak_to_peak_gain, refine_peak, simulate_worst_case
from .trigsdp import TrigPoly, check_sdp_size, gram_constraint, gram_lower_bound, gram_side

__all__ = [
    "EllipsoidCertificate",
    "PeakToPeak",
    "IssResult",
    "invariant_ellipsoid",
    "check_ellipsoid_size",
    "peak_to_peak_gain",
    "simulate_worst_case",
    "iss_radius",
]

#: Margin of the ellipsoid's matrix inequality.
ELLIPSOID_MARGIN = 1e-6
#: Points per period of the ellipsoid's grid check.
ELLIPSOID_GRID = 2048


def _optional(v: Any) -> float | None:
    return None if v is None else float(v)


@dataclass(frozen=True)
class EllipsoidCertificate:
    """Periodic invariant ellipsoid {xi : xi^T P(t) xi <= 1} per unit disturbance.

    ``cert.P(t)`` is its P at time t [s] (``P_theta`` the coefficients in theta = 2 pi t / T).

    Attributes
    ----------
    certified : bool
        True when the SDP was optimal and the Gram proof and grid check passed.
    radius_per_unit : float or None
        limsup ||xi|| <= radius_per_unit * d_max.
    beta : float or None
        The S-procedure multiplier used.
    degree : int
        Degree of P(theta).
    p_min : float or None
        Proved lower bound of lambda_min(P(t)).
    margin_grid, margin_gram : float or None
        Verified margins of the matrix inequality.
    solver_status : str
        cvxpy's status.
    seconds : float
        Time taken.
    status : str
        The verdict in words.
    P_theta : TrigMatrix or None
        P as a polynomial in theta.
    period : float
        T [s] of the system.
    """

    certified: bool
    radius_per_unit: float | None
    beta: float | None
    degree: int
    p_min: float | None
    margin_grid: float | None
    margin_gram: float | None
    solver_status: str
    seconds: float
    status: str
    P_theta: TrigMatrix | None = field(default=None, repr=False)
    period: float = 1.0

    def P(self, t: Any) -> np.ndarray:
        """The ellipsoid's P(t) at times t in seconds.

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
            If the SDP returned no P.
        """
        return periodic_matrix(self.P_theta, self.period, t)

    def to_dict(self) -> dict[str, Any]:
        """The certificate as plain numbers and lists, JSON-ready.

        Returns
        -------
        dict
            Every field; ``P_theta`` as coefficient lists (None without a solution).
        """
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        out["P_theta"] = None if self.P_theta is None else self.P_theta.to_dict()
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> EllipsoidCertificate:
        """Read back :meth:`to_dict`.

        Parameters
        ----------
        data : mapping
            As :meth:`to_dict` returns it.

        Returns
        -------
        EllipsoidCertificate
            Equal to the one written.
        """
        P = data.get("P_theta")
        return cls(
            certified=bool(data["certified"]), radius_per_unit=_optional(data["radius_per_unit"]),
            beta=_optional(data["beta"]), degree=int(data["degree"]), p_min=_optional(data["p_min"]),
            margin_grid=_optional(data["margin_grid"]), margin_gram=_optional(data["margin_gram"]),
            solver_status=str(data["solver_status"]), seconds=float(data["seconds"]),
            status=str(data["status"]), P_theta=None if P is None else TrigMatrix.from_dict(P),
            period=float(data.get("period", 1.0)),
        )


def check_ellipsoid_size(n: int, degree: int, a_degree: int = 1) -> None:
    """Refuse an invariant-ellipsoid SDP too large to solve here (before building it).

    Parameters
    ----------
    n : int
        State dimension.
    degree : int
        Degree of P(theta).
    a_degree : int
        Degree of A(theta) (1 for the paper's linearisation).

    Raises
    ------
    ConfigError
        If the estimated size exceeds :data:`~ebvs_cert.certify.trigsdp.MAX_SDP_COST`.
    """
    check_sdp_size([gram_side(degree + a_degree, n + 1), gram_side(degree, n)], n,
                   f"an invariant-ellipsoid SDP of degree {degree} on {n} states")


class _EllipsoidProblem:
    def __init__(self, sys: PeriodicSystem, degree: int, b: np.ndarray) -> None:
        n = sys.n
        trig = require_trig(sys)
        check_ellipsoid_size(n, degree, trig.degree)
        self.sys, self.degree, self.n = sys, degree, n
        self.A = TrigPoly.from_trig_matrix(trig)
        self.w = 2 * math.pi / sys.period
        self.b = b.reshape(n, 1)
        self.beta = cp.Parameter(nonneg=True, name="beta")
        self.Pvars = {i: cp.Variable((n, n), symmetric=True) for i in range(2 * degree + 1)}
        self.p = cp.Variable(name="p")
        P = TrigPoly(dict(self.Pvars), (n, n))
        blocks = self._blocks(P, self.beta)
        self.X1, c1, self.m1 = gram_constraint(blocks, n + 1)
        self.X2, c2, self.m2 = gram_constraint(P.add_constant(-self.p * np.eye(n)), n)
        self.problem = cp.Problem(cp.Maximize(self.p), c1 + c2 + [self.p >= 0])

    def _blocks(self, P: TrigPoly, beta: Any, margin: float = ELLIPSOID_MARGIN) -> TrigPoly:
        """-[[A^T P + P A + w P' + beta P, P b], [b^T P, -beta]] - margin I."""
        n = self.n
        TL = -(self.A.T() @ P + P @ self.A + P.derivative().scale(self.w) + P.scale(beta))
        TR = -(P @ TrigPoly({0: self.b}, (n, 1)))
        keys = set(TL.coeffs) | set(TR.coeffs) | {0}
        numeric = all(isinstance(v, np.ndarray) for v in list(TL.coeffs.values()) + list(TR.coeffs.values()))
        coeffs: dict[int, Any] = {}
        for q in keys:
            tl = TL.coeffs.get(q, np.zeros((n, n)))
            tr = TR.coeffs.get(q, np.zeros((n, 1)))
            br: Any = np.zeros((1, 1))
            if q == 0:
                br = beta * np.ones((1, 1)) if numeric else cp.reshape(beta, (1, 1), order="C")
                tl = tl - margin * np.eye(n)
                br = br - margin * np.ones((1, 1))
            if numeric:
                coeffs[q] = np.block([[tl, tr], [tr.T, br]])
            else:
                coeffs[q] = cp.bmat([[tl, tr], [tr.T, br]])
        return TrigPoly(coeffs, (n + 1, n + 1))

    def solve(self, beta: float) -> EllipsoidCertificate:
        t0 = time.perf_counter()
        self.beta.value = float(beta)
        status = solve_status(self.problem)
        if status != cp.OPTIMAL or self.p.value is None or float(np.asarray(self.p.value)) <= 0:
            return EllipsoidCertificate(False, None, float(beta), self.degree, None, None, None, status,
                                        time.perf_counter() - t0,
                                        f"no invariant ellipsoid at beta = {beta:.4g} ({status})",
                                        period=self.sys.period)
        P = TrigPoly({i: v.value for i, v in self.Pvars.items()}, (self.n, self.n)).value()
        p = float(np.asarray(self.p.value))
        M = self._blocks(P, float(beta), margin=0.0)
        lb_dec = gram_lower_bound(M.add_constant(-ELLIPSOID_MARGIN * np.eye(self.n + 1)),
                                  np.asarray(self.X1.value), self.m1, self.n + 1) + ELLIPSOID_MARGIN
        lb_low = gram_lower_bound(P.add_constant(-p * np.eye(self.n)), np.asarray(self.X2.value), self.m2,
                                  self.n)
        p_min = p + min(lb_low, 0.0)
        # grid check with A(t) from the system itself
        th = np.arange(ELLIPSOID_GRID) * (2 * math.pi / ELLIPSOID_GRID)
        Pg = P.to_trig_matrix()(th)
        dPg = P.derivative().to_trig_matrix()(th) * self.w
        Ag = system_on_grid(self.sys, th / self.w)
        TL = -(np.transpose(Ag, (0, 2, 1)) @ Pg + Pg @ Ag + dPg + beta * Pg)
        TR = -(Pg @ self.b)
        BR = np.full((len(th), 1, 1), float(beta))
        G = np.concatenate([np.concatenate([TL, TR], 2),
                            np.concatenate([np.transpose(TR, (0, 2, 1)), BR], 2)], 1)
        margin_grid = float(np.linalg.eigvalsh(0.5 * (G + np.transpose(G, (0, 2, 1))))[:, 0].min())
        grid_pmin = float(np.linalg.eigvalsh(Pg)[:, 0].min())
        p_min = min(p_min, grid_pmin)
        ok = margin_grid >= 0 and lb_dec > 0 and p_min > 0
        sec = time.perf_counter() - t0
        Pm = P.to_trig_matrix()
        if not ok:
            return EllipsoidCertificate(False, None, float(beta), self.degree, p_min, margin_grid, lb_dec,
                                        status, sec, "invariant ellipsoid failed verification",
                                        P_theta=Pm, period=self.sys.period)
        r = 1.0 / math.sqrt(p_min)
        return EllipsoidCertificate(True, r, float(beta), self.degree, p_min, margin_grid, lb_dec, status,
                                    sec, f"certified: invariant ellipsoid, radius {r:.6g} per unit "
                                         f"disturbance (beta = {beta:.4g}, degree {self.degree})",
                                    P_theta=Pm, period=self.sys.period)


def invariant_ellipsoid(sys: PeriodicSystem, degree: int = 4, b: np.ndarray | None = None,
                        beta_range: tuple[float, float] | None = None, iters: int = 10
                        ) -> EllipsoidCertificate:
    """Smallest certified invariant-ellipsoid radius, golden-section search over beta.

    beta ranges over (0, 2 alpha_star) by default: a larger beta cannot be met.

    Parameters
    ----------
    sys : PeriodicSystem
        The error dynamics (with exact Fourier coefficients).
    degree : int
        Degree of P(theta).
    b : numpy.ndarray, optional
        Disturbance direction; the system's B by default.
    beta_range : tuple of float, optional
        Search interval of beta.
    iters : int
        Golden-section steps.

    Returns
    -------
    EllipsoidCertificate
        The smallest certified radius found (``P(t)`` its matrix), or why none was.

    Raises
    ------
    ConfigError
        If the SDP of this degree is too large to solve here.
    """
    b = sys.B[:, 0] if b is None else np.asarray(b, dtype=float)
    fl = floquet(sys)
    if not fl.stable:
        return EllipsoidCertificate(False, None, None, degree, None, None, None, "skipped", 0.0,
                                    f"not certified: {fl.status}", period=sys.period)
    prob = _EllipsoidProblem(sys, degree, b)
    lo, hi = beta_range or (0.02 * fl.rate, 1.98 * fl.rate)
    cache: dict[float, EllipsoidCertificate] = {}

    def radius(beta: float) -> float:
        if beta not in cache:
            cache[beta] = prob.solve(beta)
        c = cache[beta]
        return c.radius_per_unit if c.certified and c.radius_per_unit is not None else math.inf

    g = (math.sqrt(5) - 1) / 2
    a, d = lo, hi
    x1, x2 = d - g * (d - a), a + g * (d - a)
    for _ in range(iters):
        if radius(x1) <= radius(x2):
            d = x2
            x2 = x1
            x1 = d - g * (d - a)
        else:
            a = x1
            x1 = x2
            x2 = a + g * (d - a)
    certs = [c for c in cache.values() if c.certified]
    if not certs:
        first = next(iter(cache.values()))
        return dataclasses.replace(first, status=(
            f"no certified invariant ellipsoid for beta in [{lo:.4g}, {hi:.4g}] at degree {degree} "
            f"({len(cache)} solves, last status {first.solver_status}); raise the degree"))
    return min(certs, key=lambda c: math.inf if c.radius_per_unit is None else c.radius_per_unit)


@dataclass(frozen=True)
class IssResult:
    """The three ISS radii in the units of Corollary 2 (per unit: divide by d_max).

    The certified radius's ellipsoid is ``result.ellipsoid`` and its matrix
    ``result.ellipsoid.P(t)`` (t in seconds).

    Attributes
    ----------
    disturbance_bound : float
        d_max = K (h_max eps_l + v_max eps_q + eps_q eps_l) of Corollary 2.
    paper_bound : float or None
        (kappa / alpha) d_max: Corollary 2's bound.
    certified_radius : float or None
        The invariant ellipsoid's radius times d_max.
    gamma_pp : float
        Exact asymptotic peak-to-peak gain per unit disturbance.
    worst_case_lower : float
        Simulated lower bound of the radius (bang-bang disturbance).
    ellipsoid : EllipsoidCertificate
        The certificate behind ``certified_radius``.
    seconds : float
        Time taken.
    status : str
        The verdict in words.
    """

    disturbance_bound: float
    paper_bound: float | None
    certified_radius: float | None
    gamma_pp: float
    worst_case_lower: float
    ellipsoid: EllipsoidCertificate
    seconds: float
    status: str

    def to_dict(self) -> dict[str, Any]:
        """The radii, JSON-ready.

        Returns
        -------
        dict
            Every field, the exact-gain radius and the paper-to-certified ratio; the
            ellipsoid in full (its P(theta) coefficients included).
        """
        return {
            "disturbance_bound": self.disturbance_bound,
            "paper_bound": self.paper_bound,
            "certified_radius": self.certified_radius,
            "exact_gain_radius": self.gamma_pp * self.disturbance_bound,
            "worst_case_lower": self.worst_case_lower,
            "ratio_paper_to_certified": (self.paper_bound / self.certified_radius
                                         if self.paper_bound and self.certified_radius else None),
            "gamma_pp": self.gamma_pp,
            "ellipsoid": self.ellipsoid.to_dict(),
            "seconds": self.seconds,
            "status": self.status,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> IssResult:
        """Read back :meth:`to_dict`.

        Parameters
        ----------
        data : mapping
            As :meth:`to_dict` returns it.

        Returns
        -------
        IssResult
            Equal to the one written.
        """
        return cls(
            disturbance_bound=float(data["disturbance_bound"]), paper_bound=_optional(data["paper_bound"]),
            certified_radius=_optional(data["certified_radius"]), gamma_pp=float(data["gamma_pp"]),
            worst_case_lower=float(data["worst_case_lower"]),
            ellipsoid=EllipsoidCertificate.from_dict(data["ellipsoid"]), seconds=float(data["seconds"]),
            status=str(data["status"]),
        )


def iss_radius(sys: PeriodicSystem, d_max: float, paper_gain: float | None = None,
               degree: int = 4, b: np.ndarray | None = None) -> IssResult:
    """All three ISS radii for a disturbance bound ``d_max`` (Corollary 2 and beyond).

    Parameters
    ----------
    sys : PeriodicSystem
        The error dynamics xi' = A(t) xi + b d.
    d_max : float
        Bound on |d| (Corollary 2's K (h_max eps_l + v_max eps_q + eps_q eps_l)).
    paper_gain : float, optional
        kappa / alpha of Corollary 2 (None to omit the paper's bound).
    degree : int
        Degree of the ellipsoid's P(theta).
    b : numpy.ndarray, optional
        Disturbance direction; the system's B by default.

    Returns
    -------
    IssResult
        The paper's, the certified and the exact radii, and the simulated worst case.

    Raises
    ------
    CertificationError
        If the certified radius is below the simulated worst case (a soundness bug).
    ConfigError
        If the ellipsoid SDP of this degree is too large to solve here.
    """
    t0 = time.perf_counter()
    if not (math.isfinite(d_max) and d_max >= 0):
        raise CertificationError(f"disturbance bound must be >= 0, got {d_max}")
    ell = invariant_ellipsoid(sys, degree=degree, b=b)
    quad = peak_to_peak_gain(sys, b=b)
    # lower: the bang-bang input at the quadrature's optimum, simulated; exact: that point refined
    # (direction aligned, time searched), each value integrated between the switching times, so
    # lower <= exact by construction
    wc = simulate_worst_case(sys, quad, b=b) if math.isfinite(quad.gain) else math.inf
    pp = refine_peak(sys, quad, b=b)
    r_unit = ell.radius_per_unit if ell.certified else None
    cert = r_unit * d_max if r_unit is not None else None
    if r_unit is not None and r_unit < max(wc, pp.gain) * (1 - 1e-9):
        raise CertificationError(
            f"soundness bug: certified radius {ell.radius_per_unit:.6g} per unit is below the "
            f"attained worst case {max(wc, pp.gain):.6g}; please report this system"
        )
    status = ell.status if ell.certified else f"ISS radius not certified: {ell.status}"
    return IssResult(
        disturbance_bound=d_max,
        paper_bound=None if paper_gain is None else paper_gain * d_max,
        certified_radius=cert,
        gamma_pp=max(pp.gain, wc),  # both attained: the sup over (t, c) is at least either
        worst_case_lower=wc * d_max,
        ellipsoid=ell,
        seconds=time.perf_counter() - t0,
        status=status,
    )
