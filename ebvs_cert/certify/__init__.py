"""Certificates: periodic systems and Floquet, periodic P(t) by SDP, ISS radii, the paper's corollaries."""

from .corollaries import (
           ConstantPCertificate,
           Corollary2Bound,
           corollary1,
           corollary2,
           delta_dagger,
           eta_dagger,
)
from .iss import IssResult, iss_radius
from .ltv import FloquetResult, PeriodicSystem, floquet, kappa_star
from .lyapunov import LyapunovCertificate, PeriodicLyapunovProblem, RateSearch, max_certified_rate
from .maps import StabilityMap, plot_stability_map, stability_map
from .orbit import SetupCertificate, certify_setup, orbit_system
from .robust import box_certificate, certified_region_of_attraction, sampled_region_of_attraction

__all__ = ["ConstantPCertificate", "Corollary2Bound", "corollary1", "corollary2", "delta_dagger", "eta_dagger",
           "IssResult", "iss_radius", "FloquetResult", "PeriodicSystem", "floquet", "kappa_star",
           "LyapunovCertificate", "PeriodicLyapunovProblem", "RateSearch", "max_certified_rate", "StabilityMap",
           "plot_stability_map", "stability_map", "SetupCertificate", "certify_setup", "orbit_system",
           "box_certificate", "certified_region_of_attraction", "sampled_region_of_attraction"]
