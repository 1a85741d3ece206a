"""Open-loop motions shown to the simulated camera: the paper's protocol and a random oscillation.

The paper's Table 1 runs (Sec. V) drive the robot through "a stochastic oscillatory
motion": successive forward and backward phases, each with a randomised peak velocity
(at most v_max, set through the motor commands) and a randomised target position, the
acceleration limited by the actuators (a_max). :func:`protocol_motion` draws such a run
as rest-to-rest trapezoidal velocity profiles (:class:`PhaseMotion`);
:func:`random_oscillation` draws the smooth sum of sinusoids the study used before
(:class:`Motion`). Both give x, xdot, xddot and the envelope Theorem 1's bounds take.

Examples
--------
>>> m = protocol_motion(0.45, 2.0, np.random.default_rng(0), duration=5.0)
>>> env = m.envelope(5.0)
>>> env.v_max <= 0.45 and env.a_max == 2.0
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..exceptions import ConfigError
from ..model.envelope import MotionEnvelope
from ..setup import Setup, paper_setup

__all__ = ["Motion", "PhaseMotion", "random_oscillation", "protocol_motion", "pattern_travel", "MOTIONS",
           "PROTOCOL_TRAVEL", "PROTOCOL_V_MIN", "PROTOCOL_MIN_STROKE", "PROTOCOL_RAMP_TIME", "make_motion"]

#: Samples per second of the grid on which a motion's position range is evaluated.
ENVELOPE_RATE = 2000
#: Margin added to a motion's position range [m].
ENVELOPE_MARGIN = 1e-4
#: The motions :func:`ebvs_cert.sim.study.estimator_study` runs.
MOTIONS = ("protocol", "oscillation")
#: Fraction of the pattern's travel (see :func:`pattern_travel`) the protocol's targets are drawn in.
PROTOCOL_TRAVEL = 0.8
#: Lowest peak velocity of a phase, relative to v_max (peaks are uniform in [PROTOCOL_V_MIN, 1] v_max).
PROTOCOL_V_MIN = 0.5
#: Shortest stroke of a phase [m] (a target is at least this far from the phase's start).
PROTOCOL_MIN_STROKE = 0.05
#: Without a given a_max, the protocol accelerates to v_max in this time [s] (Table 1's
#: approximate a_max: 2 m/s^2 at 0.45 m/s and 3 m/s^2 at 0.65 m/s, about 0.22 s both).
PROTOCOL_RAMP_TIME = 0.22


@dataclass(frozen=True, eq=False)
class Motion:
    """x(t) = sum A_i sin(w_i t + phi_i) with exact speed and acceleration bounds."""

    A: np.ndarray
    """Amplitudes [m]."""
    w: np.ndarray
    """Angular frequencies [rad/s]."""
    phi: np.ndarray
    """Phases [rad]."""

    def x(self, t: Any) -> Any:
        """Position.

        Parameters
        ----------
        t : float or numpy.ndarray
            Times [s].

        Returns
        -------
        float or numpy.ndarray
            x(t) [m], shaped like ``t``.
        """
        return (self.A * np.sin(np.multiply.outer(np.asarray(t, float), self.w) + self.phi)).sum(-1)

    def v(self, t: Any) -> Any:
        """Velocity.

        Parameters
        ----------
        t : float or numpy.ndarray
            Times [s].

        Returns
        -------
        float or numpy.ndarray
            xdot(t) [m/s], shaped like ``t``.
        """
        return (self.A * self.w * np.cos(np.multiply.outer(np.asarray(t, float), self.w) + self.phi)).sum(-1)

    def a(self, t: Any) -> Any:
        """Acceleration.

        Parameters
        ----------
        t : float or numpy.ndarray
            Times [s].

        Returns
        -------
        float or numpy.ndarray
            xddot(t) [m/s^2], shaped like ``t``.
        """
        return -(self.A * self.w**2 * np.sin(np.multiply.outer(np.asarray(t, float), self.w) + self.phi)).sum(-1)

    def envelope(self, duration: float) -> MotionEnvelope:
        """The motion's range and exact bounds, as Theorem 1's error bound takes them.

        Parameters
        ----------
        duration : float
            Length of the run [s] over which the position range is taken.

        Returns
        -------
        MotionEnvelope
            Position range (sampled, with a small margin), speed bound sum |A_i w_i| and
            acceleration bound sum |A_i w_i^2|.
        """
        tg = np.linspace(0, duration, int(duration * ENVELOPE_RATE) + 1)
        xs = self.x(tg)
        vm = float(np.abs(self.A * self.w).sum())
        return MotionEnvelope(float(xs.min()) - ENVELOPE_MARGIN, float(xs.max()) + ENVELOPE_MARGIN, vm,
                              float(np.abs(self.A * self.w**2).sum()))


def random_oscillation(v_max: float, rng: np.random.Generator, omega: float = 2 * math.pi / 1.5,
                       n_modes: int = 3, spread: float = 0.3) -> Motion:
    """A smooth random oscillation around omega whose peak speed bound is exactly v_max.

    Parameters
    ----------
    v_max : float
        The speed bound sum |A_i w_i| [m/s].
    rng : numpy.random.Generator
        Draws frequencies, amplitudes and phases.
    omega : float
        Centre angular frequency [rad/s] (the paper's 1.5 s period by default).
    n_modes : int
        Number of sinusoids.
    spread : float
        Frequencies are drawn in omega (1 +- spread).

    Returns
    -------
    Motion
        The oscillation.

    Examples
    --------
    >>> m = random_oscillation(0.45, np.random.default_rng(0))
    >>> round(m.envelope(1.0).v_max, 12)
    0.45
    """
    if not v_max > 0:
        raise ConfigError(f"v_max must be positive, got {v_max}")
    w = omega * rng.uniform(1 - spread, 1 + spread, n_modes)
    A = rng.uniform(0.3, 1.0, n_modes)
    A *= v_max / float((A * w).sum())
    return Motion(A, w, rng.uniform(0, 2 * math.pi, n_modes))


@dataclass(frozen=True, eq=False)
class PhaseMotion:
    """Rest-to-rest phases with trapezoidal velocity: accelerate at a_max, cruise, brake at a_max.

    Phase i starts at ``t0[i]`` at rest in ``x0[i]`` and stops at rest in ``x1[i]``; its
    peak speed is ``v_peak[i]`` (the commanded peak, or sqrt(stroke a_max) when the
    stroke is too short to reach it: a triangular profile). After the last phase the
    robot rests at its last target.
    """

    t0: np.ndarray
    """Start time of each phase [s], increasing, ``t0[0] = 0``."""
    x0: np.ndarray
    """Start position of each phase [m]."""
    x1: np.ndarray
    """Target position of each phase [m]."""
    v_peak: np.ndarray
    """Peak speed reached in each phase [m/s]."""
    a_max: float
    """Acceleration limit [m/s^2]."""

    def __post_init__(self) -> None:
        n = len(self.t0)
        if n == 0 or not (len(self.x0) == len(self.x1) == len(self.v_peak) == n):
            raise ConfigError("a PhaseMotion needs t0, x0, x1 and v_peak of one common, non-zero length")
        if not self.a_max > 0 or np.any(self.v_peak <= 0):
            raise ConfigError(f"a PhaseMotion needs a_max > 0 and positive peaks, got a_max = {self.a_max}")
        if np.any(np.diff(self.t0) <= 0) or np.any(self.x0 == self.x1):
            raise ConfigError("a PhaseMotion's phases must start in increasing order and move")

    @property
    def direction(self) -> np.ndarray:
        """+1 for a forward phase, -1 for a backward one."""
        return np.sign(self.x1 - self.x0)

    @property
    def ramp_time(self) -> np.ndarray:
        """Time [s] each phase accelerates (and brakes): v_peak / a_max."""
        return self.v_peak / self.a_max

    @property
    def phase_duration(self) -> np.ndarray:
        """Length [s] of each phase: 2 ramps plus the cruise at v_peak."""
        stroke = np.abs(self.x1 - self.x0)
        return self.ramp_time + stroke / self.v_peak

    def _state(self, t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        tt = np.asarray(t, dtype=float)
        i = np.clip(np.searchsorted(self.t0, tt, side="right") - 1, 0, len(self.t0) - 1)
        tau = np.clip(tt - self.t0[i], 0.0, None)
        a, vp, ta, T = self.a_max, self.v_peak[i], self.ramp_time[i], self.phase_duration[i]
        D = np.abs(self.x1[i] - self.x0[i])
        rest = np.clip(T - tau, 0.0, None)  # time left in the phase
        accel, brake = tau < ta, rest < ta
        s = np.where(accel, 0.5 * a * tau**2, np.where(brake, D - 0.5 * a * rest**2, a * ta**2 / 2 + vp * (tau - ta)))
        v = np.where(accel, a * tau, np.where(brake, a * rest, vp))
        acc = np.where(accel, a, np.where(brake & (rest > 0), -a, 0.0))
        d = self.direction[i]
        return self.x0[i] + d * s, d * v, d * acc

    def x(self, t: Any) -> Any:
        """Position.

        Parameters
        ----------
        t : float or numpy.ndarray
            Times [s].

        Returns
        -------
        float or numpy.ndarray
            x(t) [m], shaped like ``t``.
        """
        return self._state(t)[0]

    def v(self, t: Any) -> Any:
        """Velocity.

        Parameters
        ----------
        t : float or numpy.ndarray
            Times [s].

        Returns
        -------
        float or numpy.ndarray
            xdot(t) [m/s], shaped like ``t``.
        """
        return self._state(t)[1]

    def a(self, t: Any) -> Any:
        """Acceleration (+-a_max on the ramps, 0 cruising or at rest).

        Parameters
        ----------
        t : float or numpy.ndarray
            Times [s].

        Returns
        -------
        float or numpy.ndarray
            xddot(t) [m/s^2], shaped like ``t``.
        """
        return self._state(t)[2]

    def phases_in(self, duration: float) -> np.ndarray:
        """Indices of the phases that start before ``duration``.

        Parameters
        ----------
        duration : float
            Length of the run [s].

        Returns
        -------
        numpy.ndarray
            The indices, in order.
        """
        return np.flatnonzero(self.t0 < duration)

    def envelope(self, duration: float) -> MotionEnvelope:
        """The motion's range and exact bounds over [0, duration].

        Parameters
        ----------
        duration : float
            Length of the run [s].

        Returns
        -------
        MotionEnvelope
            Range of the phases' end points (each phase is monotone) with a small margin,
            the largest peak speed of those phases, and a_max.
        """
        idx = self.phases_in(duration)
        ends = np.concatenate([self.x0[idx], self.x1[idx]])
        return MotionEnvelope(float(ends.min()) - ENVELOPE_MARGIN, float(ends.max()) + ENVELOPE_MARGIN,
                              float(self.v_peak[idx].max()), float(self.a_max))


def pattern_travel(setup: Setup) -> tuple[float, float]:
    """The robot positions [m] at which both kernels still see their patterns.

    Column u of a kernel sees the pattern at u - (fx / Z) x, so x must keep every column
    inside the pattern's ``u_range``.

    Parameters
    ----------
    setup : Setup
        Camera, patterns and kernels.

    Returns
    -------
    tuple of float
        (x_lo, x_hi).

    Examples
    --------
    >>> from ebvs_cert.setup import paper_setup
    >>> lo, hi = pattern_travel(paper_setup())
    >>> round(hi, 4), lo == -hi
    (0.2869, True)
    """
    g = setup.camera.fx / setup.camera.Z
    lo, hi = -math.inf, math.inf
    for pattern, kernel in ((setup.pattern_q, setup.kernel_q), (setup.pattern_l, setup.kernel_l)):
        u = kernel.column_u()
        ulo, uhi = pattern.u_range
        lo, hi = max(lo, (float(u.max()) - uhi) / g), min(hi, (float(u.min()) - ulo) / g)
    return lo, hi


def protocol_motion(v_max: float, a_max: float, rng: np.random.Generator, duration: float,
                    travel: tuple[float, float] | None = None, v_min: float = PROTOCOL_V_MIN,
                    min_stroke: float = PROTOCOL_MIN_STROKE, x_start: float = 0.0) -> PhaseMotion:
    """The paper's Table 1 protocol: alternating phases to random targets at random peak speeds.

    Each phase starts at rest where the last stopped and goes, forward and backward in
    turn (the first direction random), to a target drawn uniformly in the part of
    ``travel`` at least ``min_stroke`` beyond its start, with a commanded peak velocity
    drawn uniformly in [v_min v_max, v_max]; it accelerates and brakes at a_max.

    Parameters
    ----------
    v_max : float
        Largest peak speed [m/s] (the motor commands' limit).
    a_max : float
        Acceleration limit [m/s^2] (the actuators').
    rng : numpy.random.Generator
        Draws directions, targets and peaks.
    duration : float
        The phases cover at least [0, duration] [s].
    travel : tuple of float, optional
        Range (x_lo, x_hi) [m] of the targets, wider than 2 min_stroke with ``x_start`` at
        least min_stroke inside; by default PROTOCOL_TRAVEL times the paper setup's
        :func:`pattern_travel`.
    v_min : float
        Lowest commanded peak, relative to v_max (in (0, 1]).
    min_stroke : float
        Shortest phase [m].
    x_start : float
        Start position [m].

    Returns
    -------
    PhaseMotion
        The run.

    Raises
    ------
    ConfigError
        If a bound is not positive, ``v_min`` is outside (0, 1] or the travel has no room.

    Examples
    --------
    >>> m = protocol_motion(0.65, 3.0, np.random.default_rng(1), duration=10.0)
    >>> bool(np.all(m.direction[1:] == -m.direction[:-1]))
    True
    """
    if travel is None:
        plo, phi = pattern_travel(paper_setup())
        travel = (PROTOCOL_TRAVEL * plo, PROTOCOL_TRAVEL * phi)
    lo, hi = travel
    if not (v_max > 0 and a_max > 0 and duration > 0 and min_stroke > 0):
        raise ConfigError(f"the protocol needs positive v_max, a_max, duration and min_stroke, got "
                          f"{v_max}, {a_max}, {duration}, {min_stroke}")
    if not 0 < v_min <= 1:
        raise ConfigError(f"v_min is a fraction of v_max in (0, 1], got {v_min}")
    if not (lo + min_stroke <= x_start <= hi - min_stroke and hi - lo > 2 * min_stroke):
        raise ConfigError(f"the travel {travel} m has no room for strokes of {min_stroke} m from x = {x_start}; "
                          "widen it or shorten min_stroke")
    t0, x0, x1, vp = [], [], [], []
    t, x, d = 0.0, x_start, 1.0 if rng.random() < 0.5 else -1.0
    while t < duration:
        # forward targets end >= lo + min_stroke and backward ones <= hi - min_stroke: the next
        # phase always has room
        target = rng.uniform(x + min_stroke, hi) if d > 0 else rng.uniform(lo, x - min_stroke)
        stroke = abs(target - x)
        peak = min(rng.uniform(v_min * v_max, v_max), math.sqrt(stroke * a_max))  # triangular if short
        t0.append(t)
        x0.append(x)
        x1.append(target)
        vp.append(peak)
        t += peak / a_max + stroke / peak
        x, d = target, -d
    return PhaseMotion(np.array(t0), np.array(x0), np.array(x1), np.array(vp), float(a_max))


def make_motion(setup: Setup, motion: str, v_max: float, a_max: float | None, duration: float,
                seed: int) -> Motion | PhaseMotion:
    """The open-loop motion of one study run.

    Parameters
    ----------
    setup : Setup
        Gives the pattern's travel (protocol) and the orbit's frequency (oscillation).
    motion : str
        ``protocol`` (:func:`protocol_motion` in PROTOCOL_TRAVEL of the travel) or
        ``oscillation`` (:func:`random_oscillation` around the orbit's frequency).
    v_max : float
        Peak speed bound [m/s].
    a_max : float, optional
        The protocol's acceleration limit [m/s^2]; None: v_max / PROTOCOL_RAMP_TIME. The
        oscillation's follows from its modes (a given value is an error).
    duration : float
        Length of the run [s].
    seed : int
        Seed of the motion's draws.

    Returns
    -------
    Motion or PhaseMotion
        The motion.

    Raises
    ------
    ConfigError
        For an unknown motion, or an a_max given to the oscillation.
    """
    rng = np.random.default_rng(seed)
    if motion == "protocol":
        lo, hi = pattern_travel(setup)
        a = v_max / PROTOCOL_RAMP_TIME if a_max is None else a_max
        return protocol_motion(v_max, a, rng, duration, travel=(PROTOCOL_TRAVEL * lo, PROTOCOL_TRAVEL * hi))
    if motion == "oscillation":
        if a_max is not None:
            raise ConfigError("the random oscillation's a_max follows from its modes; give a_max with "
                              "motion='protocol'")
        return random_oscillation(v_max, rng)
    raise ConfigError(f"unknown motion {motion!r}; choose one of {', '.join(MOTIONS)}")
