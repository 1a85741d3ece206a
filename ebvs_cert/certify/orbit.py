"""The certificate of a setup's orbit: its periodic linearisation, Floquet, P(t), kappa, ISS.

Examples
--------
>>> from ebvs_cert.setup import paper_setup
>>> sys = orbit_system(paper_setup())
>>> sys.n, round(sys.period, 4)
(2, 0.75)
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
import sympy as sp

from ..exceptions import CertificationError, ConfigError
from ..model.control_law import SYM, T, linearisation
from ..setup import Setup
from .corollaries import ConstantPCertificate, corollary1_for_setup
from .iss import IssResult, check_ellipsoid_size, iss_radius
from .loop_models import DEFAULT_PHASES, LoopCertificate, certify_plant_loop, certify_sampled_loop
from .ltv import FloquetResult, PeriodicSystem, floquet, kappa_star, require_trig, trig_coefficients_symbolic
from .lyapunov import (
    DEFAULT_DEGREE,
    LyapunovCertificate,
    PeriodicLyapunovProblem,
    RateSearch,
    check_lyapunov_size,
    max_certified_rate,
)
from .lyapunov_ode import OdeCertificate, certify_lyapunov_ode

__all__ = ["orbit_system", "SetupCertificate", "certify_setup", "LOOP_MODELS"]

#: The models of the closed loop that ``certify_setup`` certifies.
LOOP_MODELS = ("paper", "plant", "sampled")


@lru_cache(maxsize=1)
def _orbit_fourier() -> tuple[Callable[..., Any], list[Callable[..., Any]], list[Callable[..., Any]]]:
    """Fourier coefficients of A(t) in theta = 2 omega t, derived once, as numpy functions."""
    coeffs = trig_coefficients_symbolic(linearisation(), T, sp.pi / SYM.omega)
    if coeffs is None:  # pragma: no cover - the linearisation of law (8) is a trig polynomial
        raise CertificationError("the linearisation is not a trigonometric polynomial in t")
    c0, cos, sin = coeffs
    args = (SYM.p1, SYM.delta, SYM.omega)
    return (sp.lambdify(args, c0, "numpy"), [sp.lambdify(args, c, "numpy") for c in cos],
            [sp.lambdify(args, c, "numpy") for c in sin])


def orbit_system(setup: Setup, p1: float | None = None, delta: float | None = None,
                 fast: bool = False) -> PeriodicSystem:
    """The linearisation A(t) of law (8) about the orbit, as a periodic system.

    Built from the symbolic derivation, period pi / omega, disturbance input
    b = [0, 1]^T (an acceleration). By default A(t) is the lambdified symbolic
    matrix and its trig coefficients are extracted separately, so the grid
    verification evaluates A(t) independently of the SDP's coefficients;
    ``fast=True`` builds the system from the (once-derived) coefficients alone,
    for sweeps.

    Parameters
    ----------
    setup : Setup
        Plant, orbit and gain.
    p1 : float, optional
        Velocity damping [1/s]; the forward value by default.
    delta : float, optional
        delta = K a^2; the setup's by default.
    fast : bool
        Build from the cached Fourier coefficients alone.

    Returns
    -------
    PeriodicSystem
        The error dynamics xi' = A(t) xi + b d, with exact Fourier coefficients.
    """
    vals = (setup.plant.p1_fwd if p1 is None else p1, setup.delta if delta is None else delta,
            setup.orbit.omega)
    if fast:
        f0, fc, fs = _orbit_fourier()
        return PeriodicSystem.from_fourier(
            np.asarray(f0(*vals), float), [np.asarray(f(*vals), float) for f in fc],
            [np.asarray(f(*vals), float) for f in fs], period=math.pi / vals[2], B=[[0.0], [1.0]],
            name="paper linearisation")
    A = linearisation().subs(dict(zip((SYM.p1, SYM.delta, SYM.omega), vals)))
    return PeriodicSystem.from_sympy(A, sp.pi / setup.orbit.omega, B=[[0.0], [1.0]],
                                     name="paper linearisation")


@dataclass(frozen=True)
class SetupCertificate:
    """Everything ``ebvs-cert certify`` reports for a setup.

    ``cert.P(t)`` is the P(t) of the largest certified rate (t in seconds); the ISS
    ellipsoid's is ``cert.iss.ellipsoid.P(t)``.

    Attributes
    ----------
    floquet : FloquetResult
        Floquet analysis of the linearisation (the exact rate alpha_star).
    rate_search : RateSearch
        The largest certified rate and its periodic P(t).
    kappa_alpha : float
        The rate at which kappa is certified (Corollary 1's alpha when it applies).
    kappa_cert : LyapunovCertificate
        The certificate at ``kappa_alpha``.
    kappa_star : float
        The exact transient constant at ``kappa_alpha`` (a lower bound for any certificate).
    constant_P : ConstantPCertificate
        Corollary 1's constant-P certificate.
    iss : IssResult or None
        The ISS radii of Corollary 2 and the certified ellipsoid (None when skipped).
    seconds : dict of str to float
        Time of each step.
    ode : OdeCertificate or None
        The Lyapunov-ODE route at 0.98 of the exact rate (tight by construction; P(t) proved
        for every t), beside the SDP's.
    """

    floquet: FloquetResult
    rate_search: RateSearch
    kappa_alpha: float
    kappa_cert: LyapunovCertificate
    kappa_star: float
    constant_P: ConstantPCertificate
    iss: IssResult | None
    seconds: dict[str, float]
    ode: OdeCertificate | None = None

    @property
    def certified(self) -> bool:
        """True when some rate was certified."""
        return self.rate_search.certified

    @property
    def status(self) -> str:
        """What was certified, or why not (the rate search's status, as in ``to_dict``)."""
        return self.rate_search.status

    def P(self, t: Any) -> np.ndarray:
        """P(t) of the largest certified rate, at times t in seconds.

        Parameters
        ----------
        t : float or array_like
            Times [s].

        Returns
        -------
        numpy.ndarray
            Shape (2, 2) for a scalar t, (len(t), 2, 2) for an array.

        Raises
        ------
        CertificationError
            If no rate was certified.
        """
        return self.rate_search.P(t)

    def to_dict(self) -> dict[str, Any]:
        """The report ``ebvs-cert certify --json`` prints.

        Returns
        -------
        dict
            The summary keys, plus ``rate_search``, ``floquet`` and ``kappa_certificate``
            in full so that :meth:`from_dict` reads it back.
        """
        fl = self.floquet.to_dict()
        rs = self.rate_search
        return {
            "floquet_multipliers": fl["floquet_multipliers"],
            "floquet_rate": fl["floquet_rate"],
            "liouville_rel_error": fl["liouville_rel_error"],
            "certified": rs.certified,
            "certified_rate": rs.rate,
            "certified_fraction_of_floquet": (rs.rate / fl["floquet_rate"]) if rs.certified else None,
            "certificate": rs.best.to_dict() if rs.best is not None else None,
            "status": rs.status,
            "kappa": {
                "alpha": self.kappa_alpha,
                "value": self.kappa_cert.kappa if self.kappa_cert.certified else None,
                "certified": self.kappa_cert.certified,
                "kappa_star": self.kappa_star,
                "paper_kappa": self.constant_P.kappa,
                "note": "alpha is the Corollary 1 rate of the setup; kappa_star is the exact "
                        "sup ||Phi(t,s)|| e^{alpha (t-s)}, a lower bound for any certificate",
            },
            "constant_P": self.constant_P.to_dict(),
            "iss": self.iss.to_dict() if self.iss is not None else None,
            "seconds": self.seconds,
            "ode_route": None if self.ode is None else self.ode.to_dict(),
            "model": "paper",
            "floquet": fl,
            "rate_search": rs.to_dict(),
            "kappa_certificate": self.kappa_cert.to_dict(),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SetupCertificate:
        """Read back :meth:`to_dict`.

        Parameters
        ----------
        data : mapping
            As :meth:`to_dict` returns it.

        Returns
        -------
        SetupCertificate
            Equal to the one written.
        """
        return cls(
            floquet=FloquetResult.from_dict(data["floquet"]),
            rate_search=RateSearch.from_dict(data["rate_search"]),
            kappa_alpha=float(data["kappa"]["alpha"]),
            kappa_cert=LyapunovCertificate.from_dict(data["kappa_certificate"]),
            kappa_star=float(data["kappa"]["kappa_star"]),
            constant_P=ConstantPCertificate.from_dict(data["constant_P"]),
            iss=None if data.get("iss") is None else IssResult.from_dict(data["iss"]),
            seconds={k: float(v) for k, v in data["seconds"].items()},
            ode=None if data.get("ode_route") is None else OdeCertificate.from_dict(data["ode_route"]),
        )


def certify_setup(setup: Setup, degree: int | None = None, iss: bool = True,
                  iss_degree: int = 2, model: str = "sampled", phases: int | str = DEFAULT_PHASES,
                  executor: Any = None) -> SetupCertificate | LoopCertificate:
    """Floquet, the largest certified rate, kappa at the paper's rate and the ISS radii.

    Parameters
    ----------
    setup : Setup
        The setup whose orbit is certified.
    model : str
        ``sampled`` (the default), ``paper`` (the paper's linearisation A(t), forward constants: Corollaries 1-2 and the
        periodic P(t) by SDP), ``plant`` (the continuous loop on the switched plant, saltation
        jumps at the reversals) or ``sampled`` (the loop as it runs: window averages, the
        median of ``setup.control.median`` windows, the held command, over the grid's phase).
    phases : int or "us"
        Phases of the window grid computed for ``sampled``: equally spaced, or ``"us"``, every
        whole microsecond of the window.
    executor : str, Executor or Runner, optional
        Where blocks of ``sampled``'s phases run (e.g. ``"processes"``); None: this process.
    degree : int, optional
        Degree of the periodic P(theta); :data:`~ebvs_cert.certify.lyapunov.DEFAULT_DEGREE`
        by default.
    iss : bool
        Also compute the ISS radii of Corollary 2 (the slow part).
    iss_degree : int
        Degree of the invariant ellipsoid's P(theta).

    Returns
    -------
    SetupCertificate or LoopCertificate
        For ``paper``: ``cert.certified``, ``cert.P(t)``, Corollary 1's certificate, kappa and
        the ISS radii; for ``plant`` and ``sampled``: the exact rate, the certified rate, kappa,
        the worst-case radii and what the certificate covers.

    Raises
    ------
    ConfigError
        If the model is unknown, a degree is given for a model other than ``paper``, or an SDP
        of the requested degree is too large to solve here (checked before any solve).

    Notes
    -----
    ``cert = certify_setup(paper_setup(), iss=False, model="paper")`` takes a few seconds; then
    ``cert.P(t)`` is the certified P at t seconds and ``cert.to_dict()`` the JSON report.
    """
    if model not in LOOP_MODELS:
        raise ConfigError(f"model must be one of {LOOP_MODELS}, got {model!r}")
    if model != "paper" and degree is not None:
        raise ConfigError(f"degree is the paper model's (the degree of P(t)); model {model!r} certifies a "
                          "lifted discrete system: drop degree or use model='paper'")
    if model == "plant":
        return certify_plant_loop(setup, iss=iss)
    if model == "sampled":
        return certify_sampled_loop(setup, phases=phases, iss=iss, executor=executor)
    degree = DEFAULT_DEGREE if degree is None else degree
    sec: dict[str, float] = {}
    t0 = time.perf_counter()
    sys = orbit_system(setup)
    a_degree = require_trig(sys).degree
    check_lyapunov_size(sys.n, degree, a_degree)  # refuse oversized SDPs before any long work
    if iss:
        check_ellipsoid_size(sys.n, iss_degree, a_degree)
    sec["build"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    fl = floquet(sys)
    sec["floquet"] = time.perf_counter() - t0
    c1 = corollary1_for_setup(setup)
    t0 = time.perf_counter()
    rs = max_certified_rate(sys, degree=degree, fl=fl)
    alpha_k = c1.alpha if (c1.alpha > 0 and c1.alpha < fl.rate) else 0.5 * max(fl.rate, 0.0)
    if fl.stable:
        kc = PeriodicLyapunovProblem(sys, degree).solve(alpha_k)
    else:
        kc = LyapunovCertificate(False, alpha_k, degree, None, None, "skipped", None, None, None,
                                 None, 0.0, 0.0, f"not certified: {fl.status}", period=sys.period)
    sec["sdp"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    ks = kappa_star(sys, alpha_k) if fl.stable else math.inf
    sec["kappa_star"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    ode = certify_lyapunov_ode(sys, floquet_result=fl) if fl.stable else None
    sec["ode_route"] = time.perf_counter() - t0
    res_iss = None
    if iss and fl.stable:
        t0 = time.perf_counter()
        gain = c1.kappa / c1.alpha if c1.certified else None
        res_iss = iss_radius(sys, setup.iss.disturbance_bound(setup.control.K), paper_gain=gain,
                             degree=iss_degree)
        sec["iss"] = time.perf_counter() - t0
    return SetupCertificate(fl, rs, alpha_k, kc, ks, c1, res_iss, sec, ode)
