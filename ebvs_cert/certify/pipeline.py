"""Certify any periodic linear system xdot = A(t) x: Floquet, a periodic P(t) by SDP, ISS gains.

:func:`certify_ltv` is what ``ebvs-cert certify-ltv`` runs: Floquet analysis of the
monodromy matrix, then (when A(t) is a trigonometric polynomial and the system is
stable) the largest rate alpha certified by a periodic Lyapunov matrix P(t) of degree
N, or a certificate at one given rate, Theorem 2's kappa against the exact kappa*, and
optionally the ISS radii per unit disturbance (Corollary 2's setting).

:func:`check_sdp_degree` refuses a degree whose SDP cannot fit the machine before any
SDP is built: ``--degree 100`` on a 2 x 2 system ran out of 24 GB.

Examples
--------
>>> res = certify_ltv("[[-1, 0], [0, -2]]", "pi", degree=0, alpha=0.5)
>>> res.certified, res.status.startswith("certified")
(True, True)
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from typing import Any

from ..exceptions import CertificationError, ConfigError
from .iss import IssResult, iss_radius
from .lifted import LiftedCertificate, certify_lifted
from .ltv import FloquetResult, PeriodicSystem, floquet, kappa_star
from .lyapunov import (
    DEFAULT_DEGREE,
    LyapunovCertificate,
    PeriodicLyapunovProblem,
    RateSearch,
    check_lyapunov_size,
    max_certified_rate,
)
from .lyapunov_ode import DEFAULT_FRACTION, OdeCertificate, certify_lyapunov_ode

__all__ = ["LtvCertificate", "certify_ltv", "check_sdp_degree", "ROUTES"]

#: The certificate routes of :func:`certify_ltv`.
ROUTES = ("ode", "sdp", "lifted", "both")
#: The lifted route runs first in the ``ode`` and ``both`` routes (it is cheap); when it proves at
#: least this fraction of the exact rate, the ODE route (for its smooth P(t) and tighter kappa)
#: gets one attempt with :data:`ODE_SIDE_BUDGET` sub-intervals instead of its fallback rates.
TIGHT_FRACTION = 0.95
#: Sub-interval budget of that one attempt (the battery's hardest proof needs 45,000).
ODE_SIDE_BUDGET = 60_000
#: Routes whose rates differ by less than this fraction count as tied (the smaller kappa wins).
RATE_TIE = 1e-3
#: The ``both`` route runs the SDP up to this many states (beyond, its SDP takes minutes while the
#: lifted and ODE routes take seconds); ``route="sdp"`` runs it at any size the machine fits.
BOTH_SDP_MAX_STATES = 4

def check_sdp_degree(sys: PeriodicSystem, degree: int) -> None:
    """Refuse a degree whose SDP would not fit in memory and time, before building it.

    The limit is the library's one (:func:`~ebvs_cert.certify.lyapunov.check_lyapunov_size`,
    measured on this project's 2-core, 24 GB machine), so the CLI refuses exactly what the
    library would.

    Parameters
    ----------
    sys : PeriodicSystem
        The system to certify (its size and the trig degree of A(t) set the SDP's size).
    degree : int
        Degree N of P(t).

    Raises
    ------
    ConfigError
        If ``degree`` is not a non-negative integer, or the SDP is too large.
    """
    if isinstance(degree, bool) or not isinstance(degree, int) or degree < 0:
        raise ConfigError(f"degree must be a non-negative integer, got {degree!r}")
    check_lyapunov_size(sys.n, degree, sys.trig.degree if sys.trig is not None else 0)


@dataclass(frozen=True)
class LtvCertificate:
    """What :func:`certify_ltv` found for one periodic system.

    Attributes
    ----------
    system : PeriodicSystem
        The system certified.
    floquet : FloquetResult
        Monodromy, multipliers and the exact rate alpha* = -ln rho(M) / T.
    certificate : LyapunovCertificate or None
        The periodic P(t) (at ``alpha`` or the best rate found); None when no SDP ran.
    rate_search : RateSearch or None
        The rate search (None when a rate was given or no SDP ran).
    alpha : float or None
        The rate asked for (None: the largest was searched).
    kappa_star : float or None
        Exact sup ||Phi(t, s)|| e^{alpha (t - s)} at the certified (or asked) rate, a lower
        bound on any certificate's kappa.
    iss : IssResult or None
        ISS radii per unit disturbance along ``system.B`` (Corollary 2's setting).
    solve_seconds : float
        Wall time of the SDP part.
    status : str
        What was certified, or why not.
    ode : OdeCertificate or None
        The Lyapunov-ODE route's certificate (tight by construction), when it ran.
    route : str
        The routes asked for: ``sdp``, ``ode``, ``lifted`` or ``both``.
    lifted : LiftedCertificate or None
        The lifted route's certificate (validated transition matrices and a periodic Lyapunov
        sequence), when it ran (every route but ``sdp``; a refusal with its reason when the system
        is unstable or A(t) is not a trigonometric polynomial).
    """

    system: PeriodicSystem
    floquet: FloquetResult
    certificate: LyapunovCertificate | None
    rate_search: RateSearch | None
    alpha: float | None
    kappa_star: float | None
    iss: IssResult | None
    solve_seconds: float
    status: str
    ode: OdeCertificate | None = None
    route: str = "sdp"
    lifted: LiftedCertificate | None = None

    @property
    def sdp_certified(self) -> bool:
        """Whether the SDP route's P(t) is verified."""
        if self.rate_search is not None:
            return self.rate_search.certified
        return self.certificate is not None and self.certificate.certified

    @property
    def certified(self) -> bool:
        """Whether a verified certificate (any route) proves exponential stability."""
        return self.proved_by is not None

    def _rates(self) -> dict[str, tuple[float, float | None]]:
        """Route -> (proved rate, kappa) of the routes that proved one."""
        out: dict[str, tuple[float, float | None]] = {}
        if self.sdp_certified and self.certificate is not None:
            out["sdp"] = (self.certificate.rate, self.certificate.kappa)
        if self.ode is not None and self.ode.certified:
            out["ode"] = (self.ode.alpha, self.ode.kappa)
        if self.lifted is not None and self.lifted.certified:
            out["lifted"] = (self.lifted.alpha, self.lifted.kappa)
        return out

    @property
    def proved_by(self) -> str | None:
        """The route of ``certified_rate``: ``ode``, ``lifted`` or ``sdp`` (None if not certified).

        The largest proved rate; among routes within ``RATE_TIE`` of it, the smallest kappa.
        """
        rates = self._rates()
        if not rates:
            return None
        best = max(r for r, _ in rates.values())
        near = [k for k, (r, _) in rates.items() if r >= best * (1 - RATE_TIE)]
        def kappa(route: str) -> float:
            k = rates[route][1]
            return math.inf if k is None else k

        return min(near, key=kappa)

    @property
    def certified_rate(self) -> float | None:
        """The largest proved rate alpha over the routes (None if not certified)."""
        route = self.proved_by
        return self._rates()[route][0] if route else None

    @property
    def kappa(self) -> float | None:
        """kappa of the certificate, ||x(t)|| <= kappa e^{-alpha (t - s)} ||x(s)|| (None if not certified)."""
        route = self.proved_by
        return self._rates()[route][1] if route else None

    @property
    def kappa_alpha(self) -> float | None:
        """The rate at which ``kappa`` and ``kappa_star`` are given."""
        return self.alpha if self.alpha is not None else self.certified_rate

    def to_dict(self) -> dict[str, Any]:
        """Everything as plain data (what ``ebvs-cert certify-ltv --json`` prints).

        Returns
        -------
        dict
            The Floquet results, ``certified``, ``certified_rate``, ``kappa``, ``status``,
            ``certificate``, ``solve_seconds``, and where they apply ``kappa_alpha``,
            ``tried``, ``kappa_star`` and ``iss_per_unit``.
        """
        out: dict[str, Any] = self.floquet.to_dict()
        out.update(certified=self.certified, certified_rate=self.certified_rate, kappa=self.kappa,
                   proved_by=self.proved_by, route=self.route)
        if self.system.trig is not None:
            out["kappa_alpha"] = self.kappa_alpha
        out["status"] = self.status
        if self.system.trig is not None:
            out["certificate"] = self.certificate.to_dict() if self.certificate is not None else None
        if self.rate_search is not None:
            out["tried"] = [list(x) for x in self.rate_search.tried]
        if self.ode is not None:
            ode = self.ode.to_dict()
            out["ode"] = {k: ode[k] for k in ("certified", "alpha", "solve_rate", "kappa", "pieces", "subintervals",
                                               "status", "seconds")}
        if self.lifted is not None:
            out["lifted"] = self.lifted.to_dict()
        out["solve_seconds"] = self.solve_seconds
        if self.kappa_star is not None:
            out["kappa_star"] = self.kappa_star
        if self.iss is not None:
            out["iss_per_unit"] = {"certified_radius": self.iss.certified_radius,
                                   "exact_gain": self.iss.gamma_pp,
                                   "worst_case_lower": self.iss.worst_case_lower,
                                   "status": self.iss.status}
        return out


def certify_ltv(system: Any, period: Any = None, B: Any = None, degree: int = DEFAULT_DEGREE,
                alpha: float | None = None, iss: bool = False, route: str = "both") -> LtvCertificate:
    """Floquet analysis and a periodic Lyapunov certificate of xdot = A(t) x.

    Parameters
    ----------
    system : PeriodicSystem or str or sympy.Matrix
        The system, or A(t) as a sympy matrix (or its string) in ``t``.
    period : str or float, optional
        The period (a sympy expression such as ``"pi"``); needed when ``system`` is a matrix.
    B : str or array_like, optional
        Disturbance input column(s) for the ISS gains (default: the last unit vector);
        only with a matrix ``system``.
    degree : int
        Degree N of the trigonometric polynomial P(t); refused by :func:`check_sdp_degree`
        when the SDP would not fit the machine.
    alpha : float, optional
        Certify this rate; None searches the largest certifiable rate below alpha*.
    iss : bool
        Also compute the ISS radii per unit disturbance along B.
    route : str
        ``lifted``: validated transition matrices and a periodic Lyapunov sequence
        (:func:`~ebvs_cert.certify.lifted.certify_lifted`, cheap and tight even where P(t)
        spans orders of magnitude); ``ode``: ``lifted``, then the periodic solution of the
        Lyapunov ODE, proved for every t
        (:func:`~ebvs_cert.certify.lyapunov_ode.certify_lyapunov_ode`: a smooth P(t) and a
        tighter kappa; one attempt with :data:`ODE_SIDE_BUDGET` when ``lifted`` already proved
        ``TIGHT_FRACTION`` of the exact rate); ``sdp``: the trigonometric P(t) of degree
        ``degree`` by SDP; ``both`` (default): ``ode`` and ``sdp`` (the SDP up to
        ``BOTH_SDP_MAX_STATES`` states).

    Returns
    -------
    LtvCertificate
        ``certified`` False (with the reason in ``status``) for an unstable or marginal
        system, a failed SDP, or an A(t) that is not a trigonometric polynomial (Floquet only).

    Raises
    ------
    PeriodicSystemError
        If the matrix or period is malformed.
    CertificationError
        If ``degree`` or ``alpha`` is invalid.
    """
    if isinstance(system, PeriodicSystem):
        if period is not None or B is not None:
            raise CertificationError("period and B come with the PeriodicSystem; give only the system")
        sys_ = system
    else:
        if period is None:
            raise CertificationError("a matrix A(t) needs its period")
        sys_ = PeriodicSystem.from_sympy(system, period, B=B)
    if alpha is not None and not math.isfinite(alpha):
        raise CertificationError(f"alpha must be finite, got {alpha}")
    if route not in ROUTES:
        raise CertificationError(f"route must be one of {ROUTES}, got {route!r}")
    skip_sdp = route == "both" and sys_.n > BOTH_SDP_MAX_STATES
    if sys_.trig is not None and (route == "sdp" or (route == "both" and not skip_sdp)):
        check_sdp_degree(sys_, degree)
    fl = floquet(sys_)
    # the lifted route refuses an unstable or non-trigonometric system itself, with the reason
    lifted = certify_lifted(sys_, alpha=alpha, floquet_result=fl) if route != "sdp" else None
    ode = None
    if route in ("ode", "both"):
        tight = lifted is not None and lifted.certified and lifted.alpha >= TIGHT_FRACTION * fl.rate
        if tight and alpha is None:
            ode = certify_lyapunov_ode(sys_, alpha=DEFAULT_FRACTION * fl.rate, floquet_result=fl,
                                       max_subintervals=ODE_SIDE_BUDGET)
        else:
            ode = certify_lyapunov_ode(sys_, alpha=alpha, floquet_result=fl)
    t0 = time.perf_counter()
    cert: LyapunovCertificate | None = None
    rs: RateSearch | None = None
    if route in ("ode", "lifted"):
        status = ""
    elif skip_sdp and sys_.trig is not None:
        status = (f"skipped: {sys_.n} states (the degree-{degree} SDP takes minutes beyond "
                  f"{BOTH_SDP_MAX_STATES} states; route 'sdp' runs it)")
    elif sys_.trig is None:
        status = (f"{fl.status}; A(t) is not a trigonometric polynomial in t, so only Floquet "
                  "analysis is available")
    elif alpha is not None:
        cert = PeriodicLyapunovProblem(sys_, degree).solve(alpha) if fl.stable else None
        status = cert.status if cert is not None else f"not certified: {fl.status}"
    else:
        rs = max_certified_rate(sys_, degree=degree, fl=fl)
        cert, status = rs.best, rs.status
    # the routes' results first: which proved what (certified_rate, proved_by) comes from them
    res = LtvCertificate(system=sys_, floquet=fl, certificate=cert, rate_search=rs, alpha=alpha, kappa_star=None,
                         iss=None, solve_seconds=time.perf_counter() - t0, status=status, ode=ode, route=route,
                         lifted=lifted)
    if ode is not None or lifted is not None:
        parts = "; ".join(f"{name} route: {text}" for name, text in
                          (("ode", ode.status if ode is not None else ""),
                           ("lifted", lifted.status if lifted is not None else ""), ("sdp", status)) if text)
        best, by = res.certified_rate, res.proved_by
        status = f"certified: rate {best:.6g}/s by the {by} route; {parts}" if by else f"not certified: {parts}"
    k_alpha = alpha if alpha is not None else (rs.rate if rs is not None else None)
    if k_alpha is None and res.certified:
        k_alpha = res.certified_rate
    ks = kappa_star(sys_, k_alpha) if (k_alpha is not None and fl.stable and sys_.trig is not None) else None
    res_iss = iss_radius(sys_, 1.0, degree=degree) if (iss and fl.stable and sys_.trig is not None) else None
    return replace(res, kappa_star=ks, iss=res_iss, status=status)
