"""One design candidate judged by the certification engine, and its limits checked.

A candidate is an orbit (a, omega), a gain K, a window dt, a median length and the law's
switch. :func:`evaluate` certifies its ``sampled`` loop (the loop the simulator and the
robot run) at the running phase, computes the certified ISS radius for the estimator's
error bound over the candidate's own motion envelope (Theorem 1 per window plus the count
quantisation, :func:`~ebvs_cert.certify.loop_models.window_error_bounds`), and measures
on the periodic orbit what each limit of ``setup.limits`` bounds: the duty cycle (with
the feedback's worst case inside the certified tube), the travel, the speed and the
acceleration, the DVS dead zone after a reversal and the event rate of each kernel.

Patterns need not be polynomial: the law takes K1's estimate for x xdot and K2's for xdot
(:func:`~ebvs_cert.model.estimator.estimate_target` must say so, else the candidate is refused),
and where the profile only approximates them (a Gaussian bump, a tanh ramp) the error bound
carries the approximation error over the envelope (``approx_q``, ``approx_l``).

Examples
--------
>>> from ebvs_cert.setup import paper_setup
>>> ev = evaluate(paper_setup(), iss=False)
>>> ev.certified, round(ev.peak_duty_orbit, 3)
(True, 0.148)
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import sympy as sp

from ..certify.between import orbit_position_peak
from ..certify.loop_models import ENVELOPE_MARGIN, RUNNING_PHASE, certify_sampled_loop
from ..certify.sampled import SampledLoop, SampledOrbit
from ..exceptions import CertificationError, ProfileError
from ..model.estimator import XDOT, X, estimate_target
from ..setup import Kernel, Pattern, Plant, Setup, U

__all__ = ["Candidate", "Evaluation", "evaluate", "default_x_max", "dead_zone", "pattern_problem", "LIMIT_NAMES"]

#: The limits :func:`evaluate` checks, in the order a report names them.
LIMIT_NAMES = ("u_max", "x_max", "v_max", "a_max", "event_rate_max", "dead_zone_max", "alpha_min")


@dataclass(frozen=True)
class Candidate:
    """The design variables of one candidate."""

    a: float
    """Orbit amplitude [m]."""
    omega: float
    """Orbit angular frequency [rad/s] (the window must divide the period 2 pi / omega)."""
    K: float
    """Gain of law (8)."""
    dt: float
    """Counting window [s]."""
    median: int
    """Windows in the median filter."""
    switch: str
    """What switches the law's constants: ``reference`` or ``v_hat``."""

    @classmethod
    def of(cls, setup: Setup) -> Candidate:
        """The candidate a setup runs.

        Parameters
        ----------
        setup : Setup
            The setup.

        Returns
        -------
        Candidate
        """
        c = setup.control
        return cls(setup.orbit.a, setup.orbit.omega, c.K, c.dt, c.median, c.switch)

    def apply(self, setup: Setup) -> Setup:
        """``setup`` with this candidate's orbit, gain, window, median and switch.

        Parameters
        ----------
        setup : Setup
            The base setup (camera, patterns, kernels, plant, limits).

        Returns
        -------
        Setup
        """
        return setup.replace(orbit={"a": self.a, "omega": self.omega},
                             control={"K": self.K, "dt": self.dt, "median": self.median, "switch": self.switch})


@dataclass(frozen=True)
class Evaluation:
    """A candidate's certificate, radius and the quantities its limits bound."""

    candidate: Candidate
    """The design variables."""
    certified: bool
    """The sampled loop's certificate holds (at the running phase)."""
    floquet_rate: float
    """Exact rate of the sampled loop at the running phase [1/s] (nan: no orbit)."""
    certified_rate: float | None
    """Proved rate [1/s], None when not certified."""
    radius: float | None
    """Certified bound on limsup ||(x, v) - orbit|| for the error bound below (state_upper), None if not computed."""
    radius_position: float | None
    """Certified bound on limsup |x - x_orbit| [m]."""
    eps_q: float | None
    """Theorem 1's per-window error bound of the x xdot estimate used [m^2/s]."""
    eps_l: float | None
    """Theorem 1's per-window error bound of the xdot estimate used [m/s]."""
    peak_duty_orbit: float
    """max |u| along the periodic orbit [-]."""
    peak_duty: float
    """That plus the feedback's worst case inside the certified tube (or the errors alone without a radius)."""
    x_extent: float
    """max |x| over the orbit plus the position radius, both at every instant (inside the
    windows too: :func:`~ebvs_cert.certify.between.orbit_position_peak` and the certificate's
    ``between["position_upper"]``) [m]."""
    v_peak: float
    """max |xdot| on the orbit [m/s]."""
    a_peak: float
    """max |xddot| on the orbit [m/s^2]."""
    event_rate_q: float
    """Peak event rate of kernel K1 along the orbit [events/s] (ideal DVS)."""
    event_rate_l: float
    """Peak event rate of kernel K2 [events/s]."""
    dead_zone_fraction: float
    """The linear kernel's dead zone 2 C / (|f'| fx / Z) after a reversal, over a."""
    violations: tuple[tuple[str, float, float], ...]
    """(limit, value, bound) of each limit the candidate breaks."""
    status: str
    """The certificate's status, or why there is none."""
    notes: tuple[str, ...] = field(default=())
    """What the sampled model does not cover on this orbit."""
    orbit_amplitude: float = math.nan
    """Half the peak-to-peak position of the sampled loop's periodic orbit [m] (the tube's centre line)."""
    orbit_center: float = math.nan
    """Mid-range position of that orbit [m]."""
    approx_q: float | None = None
    """The part of ``eps_q`` that is the approximation error sup |estimate - x xdot| over the envelope
    [m^2/s] (0 for the quadratic), None when the certificate's error bound does not report it."""
    approx_l: float | None = None
    """The same for ``eps_l`` against xdot [m/s] (0 for the linear ramp)."""

    @property
    def feasible(self) -> bool:
        """Certified and within every limit."""
        return self.certified and not self.violations

    @property
    def radius_rel(self) -> float:
        """The certified radius over a (inf when there is none)."""
        return math.inf if self.radius is None else self.radius / self.candidate.a

    def to_dict(self) -> dict[str, Any]:
        """Plain data (JSON-ready).

        Returns
        -------
        dict
        """
        d = asdict(self)
        d["violations"] = [{"limit": n, "value": v, "bound": b} for n, v, b in self.violations]
        d["notes"] = list(self.notes)
        d["radius_rel"] = None if self.radius is None else self.radius_rel
        d["feasible"] = self.feasible
        return d


def _fprime(pattern: Pattern) -> Any:
    return sp.lambdify(U, sp.diff(pattern.numeric_expr(), U), "numpy")


def pattern_problem(setup: Setup) -> str | None:
    """Why the law cannot use the patterns' estimates, or None when K1's leads with x xdot and K2's with xdot.

    Parameters
    ----------
    setup : Setup
        The patterns.

    Returns
    -------
    str or None
        The reason, naming the kernel and what its estimate isolates.
    """
    for name, pattern, want in (("K1", setup.pattern_q, X * XDOT), ("K2", setup.pattern_l, XDOT)):
        try:
            got = estimate_target(pattern)
        except ProfileError as exc:
            return f"pattern: the law takes {name}'s estimate for {want}, but {exc}"
        if got != want:
            return (f"pattern: the law takes {name}'s estimate for {want}, but the pattern {pattern.expr} gives "
                    f"an estimate led by {got}")
    return None


def default_x_max(setup: Setup) -> float:
    """The travel that keeps both kernels on their patterns [m].

    Parameters
    ----------
    setup : Setup
        Camera (fx, Z), kernels and the patterns' ``u_range``.

    Returns
    -------
    float
        The largest |x| for which every kernel column u + mu(x), mu = -(fx / Z) x, stays in
        the pattern's columns.
    """
    out = math.inf
    scale = setup.camera.Z / setup.camera.fx
    for pattern, kernel in ((setup.pattern_q, setup.kernel_q), (setup.pattern_l, setup.kernel_l)):
        u = kernel.column_u()
        lo, hi = pattern.u_range
        out = min(out, scale * min(hi - float(u.max()), float(u.min()) - lo))
    return max(out, 0.0)


def dead_zone(setup: Setup) -> float:
    """Travel after a reversal before the linear kernel's first event, 2 C / (|f'| fx / Z) [m].

    Parameters
    ----------
    setup : Setup
        Camera and the linear kernel's pattern.

    Returns
    -------
    float
        With |f'| the mean slope over the kernel's columns at x = 0 (k for f = k u).
    """
    slope = float(np.mean(np.abs(np.broadcast_to(_fprime(setup.pattern_l)(setup.kernel_l.column_u()),
                                                 (setup.kernel_l.nu,)))))
    if slope == 0:
        return math.inf
    return 2 * setup.camera.C / (slope * setup.camera.fx / setup.camera.Z)


def _event_rate(pattern: Pattern, kernel: Kernel, setup: Setup, x: np.ndarray, v: np.ndarray) -> float:
    """Peak of (1/C) sum over the kernel's pixels |f'(u + mu)| |mu_dot| along the orbit."""
    cam = setup.camera
    g = cam.fx / cam.Z
    fp = _fprime(pattern)
    u = kernel.column_u()
    slopes = np.abs(np.broadcast_to(fp(u[None, :] - g * x[:, None]), (len(x), len(u)))).sum(1)
    return float(np.max(kernel.nv * slopes * g * np.abs(v) / cam.C))


def _orbit_acceleration(setup: Setup, orb: SampledOrbit) -> np.ndarray:
    pl = setup.plant
    v, u = orb.z[:, 1], orb.u
    return np.where(v > 0, -pl.p1_fwd * v + pl.p2_fwd * u - pl.p3_fwd, -pl.p1_bwd * v + pl.p2_bwd * u - pl.p3_bwd)


def _feedback_worst(setup: Setup, orb: SampledOrbit, eps_q: float, eps_l: float, r: float,
                    law: Plant | None = None) -> float:
    """Worst extra |u| from the feedback: estimates off by the errors, state off by r inside the tube."""
    x, v = np.abs(orb.z[:, 0]), np.abs(orb.z[:, 1])
    h = x * v
    dh = (x + v) * r + r * r
    extra = (h + eps_q + dh) * (v + eps_l + r) - h * v
    lp = setup.plant if law is None else law  # the law divides its feedback by its own p2
    p2 = min(lp.p2_fwd, lp.p2_bwd)
    return float(np.max(np.abs(orb.u) + setup.control.K * extra / p2))


def evaluate(setup: Setup, iss: bool = True, phases: int = 1, law_plant: Plant | None = None) -> Evaluation:
    """Certify one candidate's sampled loop and measure what its limits bound.

    Parameters
    ----------
    setup : Setup
        The candidate (orbit, control) with its camera, patterns, plant and ``limits``.
    iss : bool
        Also the certified radius for Theorem 1's error bound over the candidate's envelope
        (about 1-2 s; the rate alone takes about 0.1 s).
    phases : int
        Phases of the window grid certified (1: the running phase only, what the search
        screens with; more: equally spaced phases and the refined worst, as ``certify`` does,
        the radius at the worst phase).
    law_plant : Plant, optional
        The plant constants law (8) is built with, when the true plant (``setup.plant``) differs
        from them (a plant-parameter error); None: the law uses ``setup.plant``.

    Returns
    -------
    Evaluation
        Never raises for a bad candidate: no periodic orbit, a pattern too narrow for the
        envelope and the like come back as an uncertified evaluation with the reason.
    """
    cand = Candidate.of(setup)
    lim = setup.limits
    nan = math.nan
    pattern_note: tuple[str, ...] = ()
    problem = pattern_problem(setup)
    if problem is not None:
        return Evaluation(cand, False, nan, None, None, None, None, None, nan, nan, nan, nan, nan, nan, nan,
                          nan, (("pattern", nan, nan),), f"not certified: {problem}")
    try:
        loop = SampledLoop(setup, median=setup.control.median, law_plant=law_plant)
        orb = loop.analyse(RUNNING_PHASE)
        try:
            cert = certify_sampled_loop(setup, phases=phases, refine=phases > 1, iss=iss, error_bound="theorem1",
                                        law_plant=law_plant)
        except ProfileError as exc:  # the error bound's envelope leaves a pattern: no radius
            cert = certify_sampled_loop(setup, phases=phases, refine=phases > 1, iss=False, law_plant=law_plant)
            pattern_note = (f"no radius: {exc}",)
    except (CertificationError, ProfileError) as exc:
        return Evaluation(cand, False, nan, None, None, None, None, None, nan, nan, nan, nan, nan, nan, nan,
                          nan, (("orbit", nan, nan),), f"not certified: {exc}")
    x, v = orb.z[:, 0], orb.z[:, 1]
    radius = radius_pos = eps_q = eps_l = approx_q = approx_l = None
    if cert.iss is not None:
        radius, radius_pos = float(cert.iss["state_upper"]), float(cert.iss["position_upper"])
        bound = cert.iss["error_bound"]
        eps_q, eps_l = float(bound["eps_q"]), float(bound["eps_l"])
        approx_q, approx_l = bound.get("approx_q"), bound.get("approx_l")
    peak_orbit = float(np.max(np.abs(orb.u)))
    peak = (_feedback_worst(setup, orb, eps_q or 0.0, eps_l or 0.0, radius or 0.0, law_plant) if iss
            else peak_orbit)
    # at every instant, not only the window instants: the orbit inside its windows, and the radius
    # inside them (the certificate's, at the phase of its radii; the instants' where it has none)
    pos_every = (cert.between or {}).get("position_upper") if cert.iss is not None else None
    x_ext = orbit_position_peak(loop, orb) + (pos_every if pos_every is not None else (radius_pos or 0.0))
    v_peak, a_peak = float(np.max(np.abs(v))), float(np.max(np.abs(_orbit_acceleration(setup, orb))))
    try:
        rq = _event_rate(setup.pattern_q, setup.kernel_q, setup, x, v)
        rl = _event_rate(setup.pattern_l, setup.kernel_l, setup, x, v)
    except (ValueError, TypeError, ZeroDivisionError):  # a profile numpy cannot evaluate there
        rq = rl = nan
    dz = dead_zone(setup) / cand.a
    x_max = default_x_max(setup) if lim.x_max is None else lim.x_max
    checks = [("u_max", peak, lim.u_max), ("x_max", x_ext, x_max), ("v_max", v_peak, lim.v_max),
              ("a_max", a_peak, lim.a_max), ("event_rate_max", max(rq, rl), lim.event_rate_max),
              ("dead_zone_max", dz, lim.dead_zone_max)]
    bad = [(n, float(val), float(b)) for n, val, b in checks if b is not None and not val <= b]
    if pattern_note and not any(n == "x_max" for n, _, _ in bad):
        bad.append(("x_max", x_ext * ENVELOPE_MARGIN, x_max))
    rate = cert.certified_rate if cert.certified else None
    if rate is None or rate < lim.alpha_min:
        bad.append(("alpha_min", nan if rate is None else float(rate), float(lim.alpha_min)))
    return Evaluation(cand, bool(cert.certified), float(cert.floquet_rate), rate, radius, radius_pos, eps_q, eps_l,
                      peak_orbit, peak, x_ext, v_peak, a_peak, rq, rl, dz, tuple(bad), cert.status, tuple(cert.notes) + pattern_note,
                      orb.amplitude, orb.center, approx_q, approx_l)
