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
from collections.abc import Callable, Iterable, Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np
import scipy.integrate

from ..exceptions import CertificationError
from ..executor import ExecutorSpec, ProgressCallback, as_progress, map_tasks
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
    """A common periodic P(t) for every vertex of a (p1, K) box.

    ``box.P(t)`` is the common P at time t [s].

    Attributes
    ----------
    p1_range, K_range : tuple of float
        The box.
    vertex_rates : tuple of float
        Floquet rate of each vertex.
    certificate : LyapunovCertificate or None
        The common certificate (None if none was found).
    tried : tuple of (float, bool)
        Rates tried and whether they were certified.
    status : str
        The verdict in words.
    """

    p1_range: tuple[float, float]
    K_range: tuple[float, float]
    vertex_rates: tuple[float, ...]
    certificate: LyapunovCertificate | None
    tried: tuple[tuple[float, bool], ...]
    status: str

    @property
    def certified(self) -> bool:
        """True when one P(t) was certified for every vertex."""
        return self.certificate is not None and self.certificate.certified

    def P(self, t: Any) -> np.ndarray:
        """The common P(t), at times t in seconds.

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
            If no certificate was found.
        """
        if self.certificate is None:
            raise CertificationError(f"no P(t): {self.status}")
        return self.certificate.P(t)

    def to_dict(self) -> dict[str, Any]:
        """The box certificate, JSON-ready.

        Returns
        -------
        dict
            The summary keys and the full ``certificate``; :meth:`from_dict` reads it back.
        """
        c = self.certificate
        ok = c is not None and c.certified
        return {
            "p1_range": list(self.p1_range),
            "K_range": list(self.K_range),
            "vertex_floquet_rates": list(self.vertex_rates),
            "certified": self.certified,
            "certified_rate": c.rate if c is not None and ok else None,
            "kappa": c.kappa if c is not None and ok else None,
            "status": self.status,
            "certificate": None if c is None else c.to_dict(),
            "tried": [[a, t] for a, t in self.tried],
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> BoxCertificate:
        """Read back :meth:`to_dict`.

        Parameters
        ----------
        data : mapping
            As :meth:`to_dict` returns it.

        Returns
        -------
        BoxCertificate
            Equal to the one written.
        """
        lo, hi = data["p1_range"]
        klo, khi = data["K_range"]
        c = data.get("certificate")
        return cls(
            p1_range=(float(lo), float(hi)), K_range=(float(klo), float(khi)),
            vertex_rates=tuple(float(r) for r in data["vertex_floquet_rates"]),
            certificate=None if c is None else LyapunovCertificate.from_dict(c),
            tried=tuple((float(a), bool(t)) for a, t in data.get("tried", ())),
            status=str(data["status"]),
        )


def box_certificate(
    setup: Setup,
    p1_range: tuple[float, float] | None = None,
    K_range: tuple[float, float] | None = None,
    degree: int = DEFAULT_DEGREE,
    fractions: Iterable[float] = (0.99, 0.95, 0.9, 0.75, 0.5, 0.25, 0.0),
) -> BoxCertificate:
    """Largest rate with one P(t) for all four vertices of the box.

    The linearisation is affine in (p1, delta), so one P(t) at the vertices covers the
    whole box, even for parameters that vary in time inside it.

    Parameters
    ----------
    setup : Setup
        Orbit, plant and gain.
    p1_range : tuple of float, optional
        [p1_lo, p1_hi]; between the forward and backward identified values by default.
    K_range : tuple of float, optional
        [K_lo, K_hi]; the setup's gain by default (a degenerate range).
    degree : int
        Degree of P(theta).
    fractions : iterable of float
        Fractions of the slowest vertex's Floquet rate to try, largest first.

    Returns
    -------
    BoxCertificate
        The common certificate (``box.P(t)``) or why none was found.

    Raises
    ------
    CertificationError
        If the box is empty or not positive.
    ConfigError
        If the SDP of this degree is too large to solve here.
    """
    p1_lo, p1_hi = p1_range or tuple(sorted((setup.plant.p1_fwd, setup.plant.p1_bwd)))
    K_lo, K_hi = K_range or (setup.control.K, setup.control.K)
    p1_box, K_box = (float(p1_lo), float(p1_hi)), (float(K_lo), float(K_hi))
    if not (0 < p1_lo <= p1_hi) or not (0 < K_lo <= K_hi):
        raise CertificationError(f"invalid box p1 {p1_box}, K {K_box}: need 0 < lo <= hi")
    a2 = setup.orbit.a**2
    vertices = [orbit_system(setup, p1=p, delta=k * a2)
                for p in sorted(set(p1_box)) for k in sorted(set(K_box))]
    rates = tuple(floquet(s).rate for s in vertices)
    top = min(rates)
    if not top > 0:
        return BoxCertificate(p1_box, K_box, rates, None, (),
                              f"not certified: a vertex is not stable (Floquet rates {rates})")
    prob = PeriodicLyapunovProblem(vertices, degree)
    tried = []
    for f in fractions:
        cert = prob.solve(f * top)
        tried.append((f * top, cert.certified))
        if cert.certified:
            return BoxCertificate(p1_box, K_box, rates, cert, tuple(tried),
                                  f"{cert.status}; rate {cert.rate:.6g} is {f:.2f} of the slowest "
                                  f"vertex's Floquet rate {top:.6g}")
    return BoxCertificate(p1_box, K_box, rates, None, tuple(tried),
                          "not certified: no common P(t) found at any tried rate; raise the degree")


@dataclass(frozen=True)
class RegionOfAttraction:
    """Certified neighbourhood of the orbit for the nonlinear closed loop of law (8).

    Attributes
    ----------
    rate_used : float
        Rate of the certificate P(t) used [1/s].
    r_star : float
        V' < 0 wherever ||xi|| < r_star.
    level : float
        The region is {xi : xi^T P(t) xi < level}.
    ball_radius : float
        Radius of the ball it contains.
    p_min, p_max, pb_max : float
        Bounds on lambda(P(t)) and ||P(t) b||.
    c1, c2 : float
        Constants of the nonlinearity bound |g| <= K (c1 r^2 + c2 r^3).
    status : str
        The verdict in words.
    """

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
        """Every field, JSON-ready.

        Returns
        -------
        dict
            ``{field: value}``; :meth:`from_dict` reads it back.
        """
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RegionOfAttraction:
        """Read back :meth:`to_dict`.

        Parameters
        ----------
        data : mapping
            As :meth:`to_dict` returns it.

        Returns
        -------
        RegionOfAttraction
            Equal to the one written.
        """
        return cls(**{f.name: data[f.name] for f in fields(cls)})


def certified_region_of_attraction(setup: Setup, degree: int = DEFAULT_DEGREE,
                                   fractions: Iterable[float] = (0.25, 0.5, 0.75),
                                   n_grid: int = 4096) -> RegionOfAttraction:
    """Largest certified ball around the orbit, over a few certificate rates.

    Parameters
    ----------
    setup : Setup
        Orbit, plant and gain.
    degree : int
        Degree of P(theta).
    fractions : iterable of float
        Fractions of the Floquet rate whose certificates are tried.
    n_grid : int
        Points per period for the bound on ||P(t) b||.

    Returns
    -------
    RegionOfAttraction
        The largest certified region found.

    Raises
    ------
    CertificationError
        If the orbit is not locally stable or no certificate is found.
    """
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
        if not cert.certified or cert.P_theta is None or cert.p_min is None or cert.p_max is None:
            continue
        Pg = cert.P_theta(theta)
        lip = cert.P_theta.derivative_norm_bound() * math.pi / n_grid
        pb = float(np.linalg.norm(Pg @ b, axis=1).max()) + lip * float(np.linalg.norm(b))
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
def _closed_loop_rhs(p1: float, a: float, w: float, K: float) -> Callable[[float, Any], list[float]]:
    def rhs(t: float, y: Any) -> list[float]:
        x, v = y
        xs, vs, acs = a * math.sin(w * t), a * w * math.cos(w * t), -a * w * w * math.sin(w * t)
        # law (8) with exact feedback, same parameters in plant and law (p2, p3 cancel)
        acc = -p1 * (v - vs) + acs - K * (x * v * v - xs * vs * vs)
        return [v, acc]

    return rhs


class _Blowup:
    """Terminal event of solve_ivp: the state left a box of size 50."""

    terminal = True

    def __call__(self, t: float, y: Any) -> float:
        return 50.0 - abs(y[0]) - abs(y[1])


def _converges(args: tuple[Any, ...]) -> bool:
    p1, a, w, K, e0, periods, tol = args
    T = math.pi / w
    rhs = _closed_loop_rhs(p1, a, w, K)
    blowup = _Blowup()
    sol = scipy.integrate.solve_ivp(rhs, (0.0, periods * T), [e0[0], a * w + e0[1]], method="LSODA",
                                    rtol=1e-8, atol=1e-10, events=blowup)
    if sol.status != 0:
        return False
    tf = sol.t[-1]
    err = np.hypot(sol.y[0, -1] - a * math.sin(w * tf), sol.y[1, -1] - a * w * math.cos(w * tf))
    return bool(err < tol)


@dataclass(frozen=True)
class SampledRegion:
    """Sampled region of attraction: per direction, the largest radius that converged.

    Attributes
    ----------
    angles : numpy.ndarray
        Directions of the initial error (xi_1, xi_2) [rad].
    radii : numpy.ndarray
        Radii tried.
    converged : numpy.ndarray
        (len(angles), len(radii)) booleans.
    radius_min : float
        Smallest star-shaped radius over the directions.
    seconds : float
        Time taken.
    """

    angles: np.ndarray
    radii: np.ndarray
    converged: np.ndarray
    radius_min: float
    seconds: float

    def to_dict(self) -> dict[str, Any]:
        """The sampled region, JSON-ready.

        Returns
        -------
        dict
            Directions, radius per direction, the minimum, and the raw grid (``radii``,
            ``converged``) so that :meth:`from_dict` reads it back.
        """
        return {"angles": self.angles.tolist(), "radius_per_direction": self.radius_by_direction().tolist(),
                "radius_min": self.radius_min, "seconds": self.seconds, "radii": self.radii.tolist(),
                "converged": self.converged.tolist()}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SampledRegion:
        """Read back :meth:`to_dict`.

        Parameters
        ----------
        data : mapping
            As :meth:`to_dict` returns it.

        Returns
        -------
        SampledRegion
            Equal to the one written.
        """
        return cls(np.asarray(data["angles"], dtype=float), np.asarray(data["radii"], dtype=float),
                   np.asarray(data["converged"], dtype=bool), float(data["radius_min"]),
                   float(data["seconds"]))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, SampledRegion):
            return NotImplemented
        return (np.array_equal(self.angles, other.angles) and np.array_equal(self.radii, other.radii)
                and np.array_equal(self.converged, other.converged)
                and (self.radius_min, self.seconds) == (other.radius_min, other.seconds))

    __hash__ = None  # type: ignore[assignment]  # arrays are not hashable

    def radius_by_direction(self) -> np.ndarray:
        """The largest radius before the first failure, per direction.

        Returns
        -------
        numpy.ndarray
            One radius per angle (0 where the smallest radius failed).
        """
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
    executor: ExecutorSpec = "processes", progress: bool | ProgressCallback | None = True,
    tol: float = 1e-3, store: str | os.PathLike[str] | None = None,
) -> SampledRegion:
    """Simulate the nonlinear closed loop from initial errors on a polar grid.

    One simulation per (direction, radius), run where ``executor`` says (see
    :mod:`ebvs_cert.executor`): local processes on every core by default.

    Parameters
    ----------
    setup : Setup
        Orbit, plant and gain.
    n_angles : int
        Directions of the initial error.
    radii : iterable of float, optional
        Radii to try, increasing (14 from 0.02 to 3 by default).
    periods : int
        Periods simulated per initial error.
    executor : str, concurrent.futures.Executor, dask.distributed.Client or Runner, optional
        Where the simulations run: ``"processes[:N]"`` (default), ``"serial"`` (or None),
        ``"dask-local[:N]"``, ``"dask:ADDRESS"``, or an executor or client.
    progress : bool or callable, optional
        True: a progress bar; or ``progress(done, total)``; None / False: nothing.
    tol : float
        Final orbit error below which a run has converged.
    store : str or pathlib.Path, optional
        Directory of finished simulations: a rerun computes only the missing ones.

    Returns
    -------
    SampledRegion
        The converged grid and the star-shaped radius per direction.

    Raises
    ------
    ExecutorError
        If the executor cannot be used.
    """
    t0 = time.perf_counter()
    rad = np.asarray(list(radii) if radii is not None else np.geomspace(0.02, 3.0, 14), dtype=float)
    angles = np.arange(n_angles) * (2 * math.pi / n_angles)
    p = (setup.plant.p1_fwd, setup.orbit.a, setup.orbit.omega, setup.control.K)
    jobs = [(*p, (r * math.cos(th), r * math.sin(th)), periods, tol) for th in angles for r in rad]
    results = map_tasks(_converges, jobs, executor=executor, store=store, chunksize=8,
                        progress=as_progress(progress, "region of attraction"))
    conv = np.array(results, dtype=bool).reshape(len(angles), len(rad))
    region = SampledRegion(angles, rad, conv, 0.0, 0.0)
    rmin = float(region.radius_by_direction().min())
    return SampledRegion(angles, rad, conv, rmin, time.perf_counter() - t0)
