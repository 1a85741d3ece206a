"""Certificates: periodic systems and Floquet, periodic P(t) by SDP, ISS radii, the paper's corollaries,
and the certificates of the loop that runs (plant and sampled models).

The names load on first use, so that ``ebvs_cert.certify.loop_models`` (the default
``certify``) starts without the SDP stack.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..lazy import lazy_exports

#: name -> module of this package that defines it.
_LAZY = {
    **dict.fromkeys(("ConstantPCertificate", "Corollary2Bound", "corollary1", "corollary2", "delta_dagger",
                     "eta_dagger"), "corollaries"),
    **dict.fromkeys(("IssResult", "iss_radius"), "iss"),
    **dict.fromkeys(("FloquetResult", "PeriodicSystem", "floquet", "kappa_star"), "ltv"),
    **dict.fromkeys(("LyapunovCertificate", "PeriodicLyapunovProblem", "RateSearch", "max_certified_rate"),
                    "lyapunov"),
    **dict.fromkeys(("StabilityMap", "plot_stability_map", "stability_map"), "maps"),
    **dict.fromkeys(("SetupCertificate", "certify_setup", "orbit_system"), "orbit"),
    **dict.fromkeys(("box_certificate", "certified_region_of_attraction", "sampled_region_of_attraction"),
                    "robust"),
    **dict.fromkeys(("LoopCertificate", "certify_plant_loop", "certify_sampled_loop"), "loop_models"),
    **dict.fromkeys(("RoaCertificate", "certify_region"), "roa"),
    **dict.fromkeys(("LiftedCertificate", "certify_lifted"), "lifted"),
    **dict.fromkeys(("OdeCertificate", "certify_lyapunov_ode"), "lyapunov_ode"),
    **dict.fromkeys(("LtvCertificate", "certify_ltv"), "pipeline"),
}

__all__ = list(_LAZY)

__getattr__, __dir__ = lazy_exports(__name__, _LAZY)


if TYPE_CHECKING:  # pragma: no cover
    from .corollaries import (  # noqa: F401
        ConstantPCertificate,
        Corollary2Bound,
        corollary1,
        corollary2,
        delta_dagger,
        eta_dagger,  # noqa: F401
    )
    from .iss import IssResult, iss_radius  # noqa: F401
    from .lifted import LiftedCertificate, certify_lifted  # noqa: F401
    from .loop_models import LoopCertificate, certify_plant_loop, certify_sampled_loop  # noqa: F401
    from .ltv import FloquetResult, PeriodicSystem, floquet, kappa_star  # noqa: F401
    from .lyapunov import LyapunovCertificate, PeriodicLyapunovProblem, RateSearch, max_certified_rate  # noqa: F401
    from .lyapunov_ode import OdeCertificate, certify_lyapunov_ode  # noqa: F401
    from .maps import StabilityMap, plot_stability_map, stability_map  # noqa: F401
    from .orbit import SetupCertificate, certify_setup, orbit_system  # noqa: F401
    from .pipeline import LtvCertificate, certify_ltv  # noqa: F401
    from .roa import RoaCertificate, certify_region  # noqa: F401
    from .robust import box_certificate, certified_region_of_attraction, sampled_region_of_attraction  # noqa: F401
