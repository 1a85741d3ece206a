"""Simulated region of attraction of law (8)'s orbit: the oracle the certified region is compared with.

The closed loop is integrated in (x, xdot) from law (8)'s formula (paper eq. (8)), RK4
compiled by numba, independently of the symbolic deviation terms that
:mod:`ebvs_cert.certify.roa` proves with (numba cannot cache a lambdified function; the
tests check the certified region against these runs and against scipy's). On rays of initial
deviations over directions and initial times, each ray gets the largest radius that converged
(the deviation falls below ``tol``) before the first failure of a scan, refined by bisection;
then a finer search around the worst ray. The radius is the minimum over the rays: an upper
estimate of the largest converging ball.

Examples
--------
>>> from ebvs_cert.setup import paper_setup
>>> r = simulated_region(paper_setup(), n_directions=4, n_phases=1, n_bisect=2, periods=20)
>>> r.rays, r.radius > 0.5
(29, True)
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numba
import numpy as np

from ..setup import Setup

__all__ = ["SimulatedRegion", "simulated_region"]


@numba.njit(cache=True, inline="always")
def _acc(pf: np.ndarray, pb: np.ndarray, a: float, w: float, K: float, t: float, x: float, v: float) -> float:
    """xddot of the plant under law (8), paper eq. (8) as its formula; constants pb when v < 0."""
    c = pf if v >= 0.0 else pb
    s, co = math.sin(w * t), math.cos(w * t)
    u = (c[0] * a * w * co - a * w * w * s + c[2] - K * (x * v * v - a**3 * w * w * s * co * co)) / c[1]
    return -c[0] * v + c[1] * u - c[2]


@numba.njit(cache=True)
def _converges(pf: np.ndarray, pb: np.ndarray, a: float, w: float, K: float, t0: float, e1: float,
               e2: float, h: float, n_steps: int, tol: float, blow: float) -> bool:
    """RK4 from the deviation (e1, e2) at t0 until it falls below tol (True) or leaves blow."""
    x, v = a * math.sin(w * t0) + e1, a * w * math.cos(w * t0) + e2
    for n in range(n_steps):
        t = t0 + n * h
        k1x, k1v = v, _acc(pf, pb, a, w, K, t, x, v)
        k2x, k2v = v + 0.5 * h * k1v, _acc(pf, pb, a, w, K, t + 0.5 * h, x + 0.5 * h * k1x, v + 0.5 * h * k1v)
        k3x, k3v = v + 0.5 * h * k2v, _acc(pf, pb, a, w, K, t + 0.5 * h, x + 0.5 * h * k2x, v + 0.5 * h * k2v)
        k4x, k4v = v + h * k3v, _acc(pf, pb, a, w, K, t + h, x + h * k3x, v + h * k3v)
        x += h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
        v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
        tn = t + h
        d = math.hypot(x - a * math.sin(w * tn), v - a * w * math.cos(w * tn))
        if d < tol:
            return True
        if not d < blow:  # also NaN
            return False
    return False


@numba.njit(cache=True)
def _ray_radii(pf: np.ndarray, pb: np.ndarray, a: float, w: float, K: float, t0s: np.ndarray,
               angles: np.ndarray, radii: np.ndarray, n_bisect: int, h: float, n_steps: int, tol: float,
               blow: float) -> np.ndarray:
    """Per ray (t0, angle): the largest radius that converged before the first failure (bisected)."""
    out = np.empty(len(t0s))
    for k in range(len(t0s)):
        ca, sa = math.cos(angles[k]), math.sin(angles[k])
        lo, hi = 0.0, np.inf
        for r in radii:
            if _converges(pf, pb, a, w, K, t0s[k], r * ca, r * sa, h, n_steps, tol, blow):
                lo = r
            else:
                hi = r
                break
        if hi < np.inf:
            for _ in range(n_bisect):
                mid = 0.5 * (lo + hi)
                if _converges(pf, pb, a, w, K, t0s[k], mid * ca, mid * sa, h, n_steps, tol, blow):
                    lo = mid
                else:
                    hi = mid
        out[k] = lo
    return out


@dataclass(frozen=True)
class SimulatedRegion:
    """Largest converging radius found by simulation, over directions and phases.

    Attributes
    ----------
    radius : float
        Minimum over the rays of the largest radius that converged (the deviation below
        ``tol`` within ``horizon``) before the first failure.
    worst_angle : float
        Direction of the worst ray in the (xi_1, xi_2) plane [rad].
    worst_t0 : float
        Its initial time [s].
    rays : int
        Rays searched.
    tol : float
        Deviation that counts as converged.
    horizon : float
        Simulated time per run [s].
    switched : bool
        Plant and law switch p1, p2, p3 with the sign of the velocity.
    seconds : float
        Time taken.
    """

    radius: float
    worst_angle: float
    worst_t0: float
    rays: int
    tol: float
    horizon: float
    switched: bool
    seconds: float

    def to_dict(self) -> dict[str, Any]:
        """Every field, JSON-ready.

        Returns
        -------
        dict
            ``{field: value}``; :meth:`from_dict` reads it back.
        """
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SimulatedRegion:
        """Read back :meth:`to_dict`.

        Parameters
        ----------
        data : mapping
            As :meth:`to_dict` returns it.

        Returns
        -------
        SimulatedRegion
            Equal to the one written.
        """
        return cls(**{k: data[k] for k in cls.__dataclass_fields__})


def simulated_region(setup: Setup, n_directions: int = 24, n_phases: int = 8, switched: bool = False,
                     radii: Iterable[float] | None = None, n_bisect: int = 7, tol: float = 1e-2,
                     periods: int = 60, steps_per_period: int = 200, blow: float = 50.0) -> SimulatedRegion:
    """Search directions and phases for the smallest radius from which the loop fails to converge.

    Parameters
    ----------
    setup : Setup
        Orbit, plant and gain.
    n_directions, n_phases : int
        Directions of the initial deviation, and initial times over one period 2 pi / omega.
    switched : bool
        Plant and law use the backward constants while the velocity is negative.
    radii : iterable of float, optional
        Increasing radii scanned per ray before bisection (0.05 to 10 by default).
    n_bisect : int
        Bisection steps between the last converged and the first failed radius.
    tol : float
        Deviation |xi| below which a run has converged.
    periods : int
        Horizon, in periods 2 pi / omega.
    steps_per_period : int
        RK4 steps per period.
    blow : float
        Deviation above which a run has failed.

    Returns
    -------
    SimulatedRegion
        The radius, the worst ray and the settings.
    """
    t_start = time.perf_counter()
    a, w, K = setup.orbit.a, setup.orbit.omega, setup.control.K
    p = setup.plant
    pf = np.array([p.p1_fwd, p.p2_fwd, p.p3_fwd])
    pb = np.array([p.p1_bwd, p.p2_bwd, p.p3_bwd]) if switched else pf
    period = 2 * math.pi / w
    h, n_steps = period / steps_per_period, periods * steps_per_period
    rad = np.asarray(list(radii) if radii is not None else np.geomspace(0.05, 10.0, 16), dtype=float)
    da, dt = 2 * math.pi / n_directions, period / n_phases
    A, T0 = np.meshgrid(np.arange(n_directions) * da, np.arange(n_phases) * dt, indexing="ij")
    angles, t0s = A.ravel(), T0.ravel()
    args = (pf, pb, a, w, K)
    r = _ray_radii(*args, t0s, angles, rad, n_bisect, h, n_steps, tol, blow)
    k = int(np.argmin(r))
    # a finer search around the worst ray
    off = np.linspace(-0.5, 0.5, 5)
    A2, T2 = np.meshgrid(angles[k] + off * da, t0s[k] + off * dt, indexing="ij")
    r2 = _ray_radii(*args, T2.ravel(), A2.ravel(), rad, n_bisect, h, n_steps, tol, blow)
    j = int(np.argmin(r2))
    best = (r[k], angles[k], t0s[k]) if r[k] <= r2[j] else (r2[j], A2.ravel()[j], T2.ravel()[j])
    return SimulatedRegion(float(best[0]), float(best[1] % (2 * math.pi)), float(best[2] % period),
                           len(r) + len(r2), tol, periods * period, switched, time.perf_counter() - t_start)
