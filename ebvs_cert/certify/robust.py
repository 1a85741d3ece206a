"""Robustness beyond the paper: a box of plant parameters, and the region of attraction.

Parameter box
-------------
The linearisation A(t; p1, delta) = A_0(t) - p1 E_22 + delta A_delta(t) is affine
in (p1, delta) (p2 and p3 cancel between plant and law when the law uses the
plant's parameters). For a fixed P(t) the decay inequality
-(Pdot + A^T P + P A + 2 alpha P) >= 0 is affine in A, so if one P(t) satisfies
it at the four vertices of [p1_lo, p1_hi] x [delta_lo, delta_hi] it holds at
every point of the box, and pointwise in t: it then also covers parameters that
vary in time inside the box, such as p1 switching between the forward and the
backward value with the sign of the velocity (the car's asymmetry).

Region of attraction
--------------------
With xi = (x - x*, xdot - x*dot), the full closed loop under law (8) with exact
feedback is xi' = A(t) xi + b g(t, xi),
g = -K (2 v* e1 e2 + x* e2^2 + e1 e2^2). On the unit circle
|2 v* e1 e2 + x* e2^2| <= |x*|/2 + sqrt(x*^2/4 + v*^2) <= a/2 + a sqrt(1/4 + w^2) = c1
and |e1 e2^2| <= 2/(3 sqrt 3) = c2, so |g| <= K (c1 r^2 + c2 r^3) with r = ||xi||.
With a periodic certificate P(t) of rate alpha, p_min I <= P <= p_max I and
||P(t) b|| <= pb, V = xi^T P xi satisfies V' < 0 whenever
K pb (c1 r + c2 r^2) < alpha p_min. The largest such r = r* makes the
time-varying ellipsoid {xi^T P(t) xi < p_min r*^2} a certified region of
attraction; it contains the ball of radius r* sqrt(p_min / p_max).
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Iterable
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.integrate

from ..exceptions import CertificationError
from ..setup import Setup
from .ltv import floquet
from .lyapunov import DEFAULT_DEGREE, LyapunovCertificate, PeriodicLyapunovProblem
from .orbit import orbit_system

__all__ = [
    "BoxCertificate",
    "box_certificate",
    "RegionOfAttraction",
    "certified_region_of_attraction",
    "SampledRegion",
    "sampled_region_of_attraction",
]


@dataclass(frozen=True)
class BoxCertificate:
    """A common periodic P(t) for every vertex of a (p1, K) box."""

    p1_range: tuple[float, float]
    K_range: tuple[float, float]
    vertex_rates: tuple[float, ...]
    certificate: LyapunovCertificate | None
    tried: tuple[tuple[float, bool], ...]
    status: str

    @property
    def certified(self) -> bool:
        return self.certificate is not None and self.certificate.certified

    def to_dict(self) -> dict[str, Any]:
        return {
            "p1_range": list(self.p1_range),
            "K_range": list(self.K_range),
            "vertex_floquet_rates": list(self.vertex_rates),
            "certified": self.certified,
            "certified_rate": self.certificate.rate if self.certified else None,
            "kappa": self.certificate.kappa if self.certified else None,
            "status": self.status,
        }


def box_certificate(
    setup: Setup,
    p1_range: tuple[float, float] | None = None,
    K_range: tuple[float, float] | None = None,
    degree: int = DEFAULT_DEGREE,
    fractions: Iterable[float] = (0.99, 0.95, 0.9, 0.75, 0.5, 0.25, 0.0),
) -> BoxCertificate:
    """Largest rate with one P(t) for all four vertices of the box.

    Defaults: p1 between the forward and backward identified values, K = the
    setup's gain (a degenerate K range).
    """
    p1_range = p1_range or tuple(sorted((setup.plant.p1_fwd, setup.plant.p1_bwd)))
    K_range = K_range or (setup.control.K, setup.control.K)
    if not (0 < p1_range[0] <= p1_range[1]) or not (0 < K_range[0] <= K_range[1]):
        raise CertificationError(f"invalid box p1 {p1_range}, K {K_range}: need 0 < lo <= hi")
    a2 = setup.orbit.a**2
    vertices = [orbit_system(setup, p1=p, delta=k * a2)
                for p in sorted(set(p1_range)) for k in sorted(set(K_range))]
    rates = tuple(floquet(s).rate for s in vertices)
    top = min(rates)
    if not top > 0:
        return BoxCertificate(p1_range, K_range, rates, None, (),
                              f"not certified: a vertex is not stable (Floquet rates {rates})")
    prob = PeriodicLyapunovProblem(vertices, degree)
    tried = []
    for f in fractions:
        cert = prob.solve(f * top)
        tried.append((f * top, cert.certified))
        if cert.certified:
            return BoxCertificate(p1_range, K_range, rates, cert, tuple(tried),
                                  f"{cert.status}; rate {cert.rate:.6g} is {f:.2f} of the slowest "
                                  f"vertex's Floquet rate {top:.6g}")
    return BoxCertificate(p1_range, K_range, rates, None, tuple(tried),
                          "not certified: no common P(t) found at any tried rate; raise the degree")


@dataclass(frozen=True)
class RegionOfAttraction:
    """Certified neighbourhood of the orbit for the nonlinear closed loop."""

    rate_used: float
    r_star: float
    level: float
    ball_radius: float
    p_min: float
    p_max: float
    pb_max: float
    c1: float
    c2: float
    status: str

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def certified_region_of_attraction(setup: Setup, degree: int = DEFAULT_DEGREE,
                                   fractions: Iterable[float] = (0.25, 0.5, 0.75),
                                   n_grid: int = 4096) -> RegionOfAttraction:
    """Largest certified ball around the orbit, over a few certificate rates."""
    sys = orbit_system(setup)
    fl = floquet(sys)
    if not fl.stable:
        raise CertificationError(f"the orbit is not locally stable: {fl.status}")
    a, w, K = setup.orbit.a, setup.orbit.omega, setup.control.K
    c1 = a / 2 + a * math.sqrt(0.25 + w**2)
    c2 = 2 / (3 * math.sqrt(3))
    prob = PeriodicLyapunovProblem(sys, degree)
    best: RegionOfAttraction | None = None
    b = sys.B[:, 0]
    theta = np.arange(n_grid) * (2 * math.pi / n_grid)
    for f in fractions:
        cert = prob.solve(f * fl.rate)
        if not cert.certified:
            continue
        Pg = cert.P(theta)
        lip = cert.P.derivative_norm_bound() * math.pi / n_grid
        pb = float(np.linalg.norm(Pg @ b, axis=1).max()) + lip * np.linalg.norm(b)
        p_min, p_max = cert.p_min, cert.p_max
        rhs = cert.rate * p_min / (K * pb)
        # K pb (c1 r + c2 r^2) = alpha p_min  ->  c2 r^2 + c1 r - rhs = 0
        r_star = (-c1 + math.sqrt(c1**2 + 4 * c2 * rhs)) / (2 * c2)
        ball = r_star * math.sqrt(p_min / p_max)
        cand = RegionOfAttraction(cert.rate, r_star, p_min * r_star**2, ball, p_min, p_max, pb, c1, c2,
                                  f"certified: every xi with xi^T P(t) xi < {p_min * r_star**2:.4g} "
                                  f"converges to the orbit; contains the ball ||xi|| < {ball:.4g} "
                                  f"(certificate rate {cert.rate:.4g})")
        if best is None or cand.ball_radius > best.ball_radius:
            best = cand
    if best is None:
        raise CertificationError("no Lyapunov certificate found for the region of attraction")
    return best


# ------------------------------------------------------------------ sampled estimate
def _closed_loop_rhs(p1: float, a: float, w: float, K: float):
    def rhs(t, y):
        x, v = y
        xs, vs, acs = a * math.sin(w * t), a * w * math.cos(w * t), -a * w * w * math.sin(w * t)
        # law (8) with exact feedback, same parameters in plant and law (p2, p3 cancel)
        acc = -p1 * (v - vs) + acs - K * (x * v * v - xs * vs * vs)
        return [v, acc]

    return rhs


def _converges(args: tuple) -> bool:
    p1, a, w, K, e0, periods, tol = args
    T = math.pi / w
    rhs = _closed_loop_rhs(p1, a, w, K)

    def blowup(t, y):
        return 50.0 - abs(y[0]) - abs(y[1])

    blowup.terminal = True
    sol = scipy.integrate.solve_ivp(rhs, (0.0, periods * T), [e0[0], a * w + e0[1]], method="LSODA",
                                    rtol=1e-8, atol=1e-10, events=blowup)
    if sol.status != 0:
        return False
    tf = sol.t[-1]
    err = np.hypot(sol.y[0, -1] - a * math.sin(w * tf), sol.y[1, -1] - a * w * math.cos(w * tf))
    return bool(err < tol)


@dataclass(frozen=True)
class SampledRegion:
    """Sampled region of attraction: per direction, the largest radius that converged."""

    angles: np.ndarray
    radii: np.ndarray
    converged: np.ndarray
    radius_min: float
    seconds: float

    def to_dict(self) -> dict[str, Any]:
        return {"angles": self.angles.tolist(), "radius_per_direction": self.radius_by_direction().tolist(),
                "radius_min": self.radius_min, "seconds": self.seconds}

    def radius_by_direction(self) -> np.ndarray:
        out = np.zeros(len(self.angles))
        for i in range(len(self.angles)):
            ok = self.converged[i]
            # the first failure bounds the star-shaped estimate
            fail = np.nonzero(~ok)[0]
            out[i] = self.radii[fail[0] - 1] if len(fail) and fail[0] > 0 else (
                0.0 if len(fail) else self.radii[-1])
        return out


def sampled_region_of_attraction(
    setup: Setup, n_angles: int = 16, radii: Iterable[float] | None = None, periods: int = 60,
    executor: Executor | None = None, progress: bool = True, tol: float = 1e-3,
) -> SampledRegion:
    """Simulate the nonlinear closed loop from initial errors on a polar grid.

    ``executor`` is any :class:`concurrent.futures.Executor` (a
    ``dask.distributed.Client().get_executor()`` runs it on a cluster); by
    default a local :class:`~concurrent.futures.ProcessPoolExecutor`.
    """
    t0 = time.perf_counter()
    radii = np.asarray(list(radii) if radii is not None else np.geomspace(0.02, 3.0, 14))
    angles = np.arange(n_angles) * (2 * math.pi / n_angles)
    p = (setup.plant.p1_fwd, setup.orbit.a, setup.orbit.omega, setup.control.K)
    jobs = [(*p, (r * math.cos(th), r * math.sin(th)), periods, tol) for th in angles for r in radii]
    own = executor is None
    ex = executor or ProcessPoolExecutor(max_workers=max(1, (os.cpu_count() or 1)))
    try:
        it = ex.map(_converges, jobs, chunksize=8) if isinstance(ex, ProcessPoolExecutor) else ex.map(
            _converges, jobs)
        if progress:
            from tqdm.auto import tqdm

            it = tqdm(it, total=len(jobs), desc="region of attraction", leave=False)
        results = np.fromiter(it, dtype=bool, count=len(jobs))
    finally:
        if own:
            ex.shutdown()
    conv = results.reshape(len(angles), len(radii))
    region = SampledRegion(angles, radii, conv, 0.0, 0.0)
    rmin = float(region.radius_by_direction().min())
    return SampledRegion(angles, radii, conv, rmin, time.perf_counter() - t0)
