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
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
import sympy as sp

from ..model.control_law import SYM, T, linearisation
from ..setup import Setup
from .corollaries import ConstantPCertificate, corollary1_for_setup
from .iss import IssResult, iss_radius
from .ltv import FloquetResult, PeriodicSystem, floquet, kappa_star, trig_coefficients_symbolic
from .lyapunov import (
    DEFAULT_DEGREE,
    LyapunovCertificate,
    PeriodicLyapunovProblem,
    RateSearch,
    max_certified_rate,
)

__all__ = ["orbit_system", "SetupCertificate", "certify_setup"]


@lru_cache(maxsize=1)
def _orbit_fourier():
    """Fourier coefficients of A(t) in theta = 2 omega t, derived once, as numpy functions."""
    c0, cos, sin = trig_coefficients_symbolic(linearisation(), T, sp.pi / SYM.omega)
    args = (SYM.p1, SYM.delta, SYM.omega)
    return (sp.lambdify(args, c0, "numpy"), [sp.lambdify(args, c, "numpy") for c in cos],
            [sp.lambdify(args, c, "numpy") for c in sin])


def orbit_system(setup: Setup, p1: float | None = None, delta: float | None = None,
                 fast: bool = False):
    """The linearisation A(t) of ``setup`` as a :class:`~ebvs_cert.certify.ltv.PeriodicSystem`.

    Built from the symbolic derivation, period pi / omega, disturbance input
    b = [0, 1]^T (an acceleration). By default A(t) is the lambdified symbolic
    matrix and its trig coefficients are extracted separately, so the grid
    verification evaluates A(t) independently of the SDP's coefficients;
    ``fast=True`` builds the system from the (once-derived) coefficients alone,
    for sweeps.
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
    """Everything ``ebvs-cert certify`` reports for a setup."""

    floquet: FloquetResult
    rate_search: RateSearch
    kappa_alpha: float
    kappa_cert: LyapunovCertificate
    kappa_star: float
    constant_P: ConstantPCertificate
    iss: IssResult | None
    seconds: dict[str, float]

    @property
    def certified(self) -> bool:
        return self.rate_search.certified

    def to_dict(self) -> dict[str, Any]:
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
        }


def certify_setup(setup: Setup, degree: int | None = None, iss: bool = True,
                  iss_degree: int = 2) -> SetupCertificate:
    """Floquet, the largest certified rate, kappa at the paper's rate and the ISS radii."""
    degree = DEFAULT_DEGREE if degree is None else degree
    sec: dict[str, float] = {}
    t0 = time.perf_counter()
    sys = orbit_system(setup)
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
                                 None, 0.0, 0.0, f"not certified: {fl.status}")
    sec["sdp"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    ks = kappa_star(sys, alpha_k) if fl.stable else math.inf
    sec["kappa_star"] = time.perf_counter() - t0
    res_iss = None
    if iss and fl.stable:
        t0 = time.perf_counter()
        gain = c1.kappa / c1.alpha if c1.certified else None
        res_iss = iss_radius(sys, setup.iss.disturbance_bound(setup.control.K), paper_gain=gain,
                             degree=iss_degree)
        sec["iss"] = time.perf_counter() - t0
    return SetupCertificate(fl, rs, alpha_k, kc, ks, c1, res_iss, sec)
