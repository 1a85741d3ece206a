"""Closed-loop simulation: plant + DVS camera + kernel counts + median filter + generated controller.

Per window of length dt (the setup's counting window) the generated C
controller computes u from the estimates available at the window's start
(zero-order hold over the window, as on the robot); the plant is integrated by
RK4 sub-steps; the event camera turns the motion into events and each kernel's
net count N; the estimates are

    xv_hat = alpha_q * median(N_q over the last m windows),  v_hat = alpha_l * median(N_l ...)

with alpha identified by least squares on an open-loop run of the same camera (the
paper's calibration), or 1 / (C_lumped dt) from Theorem 1, or values given.
The ideal mode feeds back the exact x xdot and xdot instead, to separate control
from sensing effects.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..codegen import load
from ..exceptions import ConfigError, SimulationError
from ..model.alphas import resolve_alphas
from ..setup import Setup, paper_setup
from .dvs import DvsCamera, DvsParams, load_camera_kernels
from .kernels import bind_plant, rk4_window
from .study import calibrate_alphas

__all__ = ["SimConfig", "SimulationResult", "simulate", "orbit_metrics", "rk4_window", "plot_simulation",
           "MIN_WINDOWS"]

#: Fewest windows a run may have: the first window only applies the initial command, and
#: :func:`orbit_metrics` (and the real-time factor) need at least two samples.
MIN_WINDOWS = 2
#: What the law can be fed (see :attr:`SimConfig.feedback`).
FEEDBACKS = ("events", "window", "instant")
#: A diverged loop: |x| beyond this [m] stops the run.
DIVERGED_X = 10.0


@dataclass(frozen=True)
class SimConfig:
    """Options of a closed-loop run (the setup holds plant, orbit, gain and window)."""

    duration: float = 30.0
    """Simulated time [s]."""
    ideal: bool = False
    """Feed back the exact x xdot and xdot (no camera): ``feedback = "instant"``."""
    feedback: str = "events"
    """What the law is fed: ``events`` (the camera's counts, the default), ``window`` (the exact
    window averages of x xdot and xdot, what ideal counts measure: the ``sampled`` model of
    ``certify``), or ``instant`` (x xdot and xdot at the window's start; same as ``ideal``)."""
    dvs: DvsParams = field(default_factory=DvsParams)
    """Event-camera non-idealities."""
    substeps: int = 20
    """RK4 sub-steps (and event-interpolation intervals) per window."""
    median: int | None = None
    """Median-filter length in windows (odd; 1 disables it); None: ``setup.control.median``."""
    x0: float = 0.0
    """Initial position [m]."""
    v0: float | None = None
    """Initial velocity [m/s]; None: a omega, the orbit's velocity at x = 0 (from rest, law (8)'s
    transient swings to about 0.42 m even with exact feedback, wider than the pattern)."""
    target_switch: float | None = None
    """Switch the target between -offset and +offset every this many seconds (Fig. 5B)."""
    target_offset: float = 0.085
    """Target offset [m] used with ``target_switch``."""
    alpha_q: float | None = None
    """Constant of K1 (x xdot per count); None: see ``calibrate``."""
    alpha_l: float | None = None
    """Constant of K2 (xdot per count); None: see ``calibrate``."""
    calibrate: bool = True
    """Without given constants: identify them by least squares on a 10 s open-loop run of the
    same camera (the paper's procedure); False: Theorem 1's 1 / (C_lumped dt)."""
    store_events: bool = False
    """Keep every event (needed for --events-out)."""
    progress: bool = False
    """Show a progress bar over the windows."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise ConfigError(f"duration must be positive, got {self.duration}")
        if self.substeps < 1:
            raise ConfigError("substeps must be >= 1")
        if self.median is not None and (self.median < 1 or self.median % 2 == 0):
            raise ConfigError(f"median filter length must be odd and >= 1, got {self.median}")
        if self.feedback not in FEEDBACKS:
            raise ConfigError(f"feedback must be one of {FEEDBACKS}, got {self.feedback!r}")
        if self.ideal and self.feedback not in ("events", "instant"):
            raise ConfigError(f"ideal=True means feedback='instant', not {self.feedback!r}")
        if self.ideal:
            object.__setattr__(self, "feedback", "instant")
        elif self.feedback == "instant":
            object.__setattr__(self, "ideal", True)


def _median(values: list[float]) -> float:
    """Median of the filter's few values without a numpy call per window (as numpy.median:
    the mean of the middle two while the history is still shorter than an odd length)."""
    s = sorted(values)
    h = len(s) // 2
    return s[h] if len(s) % 2 else 0.5 * (s[h - 1] + s[h])


def orbit_metrics(t: np.ndarray, x_rel: np.ndarray, v: np.ndarray, a: float, omega: float,
                  tail: float = 10.0) -> dict[str, float]:
    """The orbit over the last ``tail`` s, against the target orbit x* = a sin(omega t).

    Parameters
    ----------
    t : numpy.ndarray
        Sample times [s], increasing (at least two).
    x_rel : numpy.ndarray
        Position relative to the target [m].
    v : numpy.ndarray
        Velocity [m/s].
    a : float
        The target orbit's amplitude [m].
    omega : float
        The target orbit's angular frequency [rad/s].
    tail : float
        Length of the evaluated end of the run [s].

    Returns
    -------
    dict of str to float
        ``amplitude``: the mean over the complete cycles (between upward zero crossings) of
        half their peak-to-peak, the limit cycle's own amplitude; ``center``: the mean of the
        cycles' mid-points (the orbit's offset); ``extent``: half the peak-to-peak of the whole
        tail (both together: a slowly wandering centre widens it); ``period``: mean time
        between upward zero crossings; ``cycles``; ``orbit_error_rms``: RMS distance to
        a sin(omega t), centre offset included; ``state_error_rms``: the same in (x, xdot).
        Quantities without a complete cycle are NaN.

    Raises
    ------
    SimulationError
        With fewer than two samples in the tail.

    Examples
    --------
    >>> t = np.linspace(0, 6, 6001)
    >>> m = orbit_metrics(t, 0.15 * np.sin(2 * t), 0.3 * np.cos(2 * t), 0.15, 2.0)
    >>> round(m["amplitude"], 3), round(m["period"], 3), m["orbit_error_rms"] < 1e-12
    (0.15, 3.142, True)
    """
    if len(t) < MIN_WINDOWS:
        raise SimulationError(f"orbit_metrics needs at least {MIN_WINDOWS} samples, got {len(t)}: "
                              "run the simulation longer")
    sel = t >= t[-1] - tail
    if int(sel.sum()) < MIN_WINDOWS:
        raise SimulationError(f"the last {tail} s hold fewer than {MIN_WINDOWS} samples: lengthen the tail")
    tt, xx, vv = t[sel], x_rel[sel], v[sel]
    c = xx - xx.mean()
    up = np.nonzero((c[:-1] < 0) & (c[1:] >= 0))[0]
    tz = tt[up] - c[up] * (tt[up + 1] - tt[up]) / (c[up + 1] - c[up])
    period = float(np.mean(np.diff(tz))) if len(tz) > 1 else math.nan
    cycles = [xx[i0:i1 + 1] for i0, i1 in zip(up[:-1], up[1:])]
    if cycles:
        amp = float(np.mean([0.5 * (cy.max() - cy.min()) for cy in cycles]))
        center = float(np.mean([0.5 * (cy.max() + cy.min()) for cy in cycles]))
    else:
        amp, center = math.nan, math.nan
    xs = a * np.sin(omega * tt)
    vs = a * omega * np.cos(omega * tt)
    err = float(np.sqrt(np.mean((xx - xs) ** 2)))
    err_state = float(np.sqrt(np.mean((xx - xs) ** 2 + (vv - vs) ** 2)))
    return {"amplitude": amp, "center": center, "extent": float(0.5 * (xx.max() - xx.min())),
            "period": period, "cycles": len(cycles), "orbit_error_rms": err, "state_error_rms": err_state}


@dataclass(frozen=True)
class SimulationResult:
    """One closed-loop run; arrays are per window (at the window's start)."""

    t: np.ndarray
    """Window start times [s]."""
    x: np.ndarray
    """Robot position [m]."""
    v: np.ndarray
    """Robot velocity [m/s]."""
    u: np.ndarray
    """Command applied over the window (saturated)."""
    xv_hat: np.ndarray
    """Estimate of (x - target) xdot the command was computed from [m^2/s]."""
    v_hat: np.ndarray
    """Estimate of xdot the command was computed from [m/s]."""
    counts: np.ndarray
    """(windows, 2) net counts of K1 and K2 over the window (zeros in the ideal mode)."""
    target: np.ndarray
    """The orbit's centre [m]."""
    metrics: dict[str, float]
    """:func:`orbit_metrics` of the run."""
    events_total: int
    """Events the camera produced."""
    wall_seconds: float
    """Wall-clock time of the loop [s] (the windows; the start-up is ``setup_seconds``)."""
    ideal: bool
    """Exact feedback instead of events."""
    events: np.ndarray | None = None
    """Every event (with ``SimConfig.store_events``), else None."""
    alphas: tuple[float, float] = (math.nan, math.nan)
    """The count constants used (alpha_q, alpha_l); NaN in the ideal mode."""
    setup_seconds: float = 0.0
    """Wall-clock time of the start-up before the first window [s]: the camera's construction
    and the loading (on first use, the building) of the compiled kernels."""

    @property
    def realtime_factor(self) -> float:
        """Simulated time over wall-clock time."""
        return float(self.t[-1] + (self.t[1] - self.t[0])) / self.wall_seconds

    def to_dict(self) -> dict[str, Any]:
        """The run's summary as plain values (the CLI prints it as JSON).

        Returns
        -------
        dict
            The metrics, ``events_total``, ``realtime_factor``, ``wall_seconds``,
            ``setup_seconds``, ``final_state`` (t, x, v), ``ideal``, ``alpha_q``, ``alpha_l``,
            ``windows``.
        """
        return {
            **self.metrics,
            "events_total": int(self.events_total),
            "realtime_factor": self.realtime_factor,
            "wall_seconds": self.wall_seconds,
            "setup_seconds": self.setup_seconds,
            "final_state": {"t": float(self.t[-1]), "x": float(self.x[-1]), "v": float(self.v[-1])},
            "ideal": self.ideal,
            "alpha_q": self.alphas[0],
            "alpha_l": self.alphas[1],
            "windows": int(len(self.t)),
        }


def simulate(setup: Setup | None = None, cfg: SimConfig | None = None,
             law: Callable[[float, float, float], float] | None = None) -> SimulationResult:
    """Run the closed loop: plant, event camera, counts, median filter, controller.

    Per window the command is computed from the estimates available at its start, xv_hat =
    alpha_q median(N_q), v_hat = alpha_l median(N_l) (Theorem 1), and held while the
    plant is integrated (:func:`rk4_window`).

    Parameters
    ----------
    setup : Setup, optional
        Plant, camera, patterns, kernels, orbit, gain and window; the paper's by default.
    cfg : SimConfig, optional
        Duration, camera non-idealities, filter, initial state, constants.
    law : callable, optional
        (t, xv_hat, v_hat) -> u; the setup's compiled C controller by default.

    Returns
    -------
    SimulationResult
        Per-window trajectory, estimates, commands and counts, with the orbit's metrics.

    Raises
    ------
    SimulationError
        If the duration holds fewer than :data:`MIN_WINDOWS` windows.
    ConfigError
        If the loop diverges, the controller returns a non-finite value or the robot leaves
        the pattern.
    """
    setup = setup or paper_setup()
    cfg = cfg or SimConfig()
    dt = setup.control.dt
    n = int(round(cfg.duration / dt))
    if n < MIN_WINDOWS:
        raise SimulationError(
            f"duration {cfg.duration:g} s is {n} window(s) of {dt * 1e3:g} ms; a run needs at least "
            f"{MIN_WINDOWS} windows (duration >= {MIN_WINDOWS * dt:g} s): the first window only applies the "
            "initial command and orbit_metrics needs two samples"
        )
    law = law or load(setup)
    nsub = cfg.substeps
    pl = setup.plant
    pf = np.array([pl.p1_fwd, pl.p2_fwd, pl.p3_fwd])
    pb = np.array([pl.p1_bwd, pl.p2_bwd, pl.p3_bwd])
    u_max = setup.control.u_max
    camera = cfg.feedback == "events"
    if not camera:  # exact feedback: the constants are not used
        aq = al = math.nan
    else:
        fallback = (lambda: calibrate_alphas(setup, cfg.dvs)) if cfg.calibrate else None
        aq, al = resolve_alphas(setup, cfg.alpha_q, cfg.alpha_l, fallback)
    t_setup = time.perf_counter()
    cam = DvsCamera(setup, cfg.dvs, store_events=cfg.store_events) if camera else None
    m = setup.control.median if cfg.median is None else cfg.median
    window = cfg.feedback == "window"
    scale_q, scale_l = (aq, al) if camera else (1.0, 1.0)  # counts -> estimates

    def target(t: float) -> float:
        if cfg.target_switch is None:
            return 0.0
        return cfg.target_offset * (1.0 if int(t // cfg.target_switch) % 2 == 0 else -1.0)

    rows: list[tuple[float, float, float, float, float, float, float]] = []  # t, x, v, u, xv_hat, v_hat, c
    count_rows: list[tuple[int, int]] = []
    bt, bx, bv = np.empty(nsub + 1), np.empty(nsub + 1), np.empty(nsub + 1)
    x = cfg.x0
    v = setup.orbit.a * setup.orbit.omega if cfg.v0 is None else cfg.v0
    if cam is not None:
        cam.start(x - target(0.0))
    hist_q: list[float] = []
    hist_l: list[float] = []
    xv_hat = v_hat = 0.0
    it: Any = range(n)
    if cfg.progress:
        from tqdm.auto import tqdm

        it = tqdm(it, desc="simulate", unit="window", leave=False)
    advance = cam.advance if cam is not None else None
    switching = cfg.target_switch is not None
    # the kernels of a window (plant, camera) are loaded before the clock starts, the camera's
    # on a throwaway camera with its own generator: building or loading the compiled kernels
    # is start-up (setup_seconds), not the loop's speed
    plant = bind_plant(nsub, pf, pb, pl.beta, bt, bx, bv)
    plant(x, v, 0.0, 0.0, dt)
    if cam is not None:
        load_camera_kernels(setup, cfg.dvs, bt, bx - target(0.0))
    setup_s = time.perf_counter() - t_setup
    t_wall = time.perf_counter()
    for k in it:
        t0 = k * dt
        c = target(t0) if switching else 0.0
        if cfg.ideal:
            xv_hat, v_hat = (x - c) * v, v
        u = law(t0, xv_hat, v_hat)
        if u_max is not None:
            u = min(max(u, -u_max), u_max)
        if not math.isfinite(u):
            raise SimulationError(f"controller returned {u} at t = {t0:.3f} s")
        rows.append((t0, x, v, u, xv_hat, v_hat, c))
        x_start = x - c
        x, v = plant(x, v, u, t0, dt)
        if not (math.isfinite(x) and math.isfinite(v)) or abs(x) > DIVERGED_X:
            raise SimulationError(f"the closed loop diverged at t = {t0:.2f} s (x = {x:.3g} m)")
        if advance is not None or window:
            if advance is not None:
                nq, nl = advance(bt, bx - np.array([target(s) for s in bt]) if switching else bx)
                count_rows.append((nq, nl))
                hist_q.append(nq)
                hist_l.append(nl)
            else:  # what exact counts measure: the window averages of x xdot and xdot
                x_end = x - target(t0 + dt)
                hist_q.append((x_end * x_end - x_start * x_start) / (2 * dt))
                hist_l.append((x_end - x_start) / dt)
            if len(hist_q) > m:
                del hist_q[0], hist_l[0]
            xv_hat = scale_q * _median(hist_q)
            v_hat = scale_l * _median(hist_l)
    wall = time.perf_counter() - t_wall
    T_out, X, V, Uc, XV, VH, TG = np.array(rows, dtype=float).reshape(n, 7).T.copy()
    counts = np.zeros((n, 2), dtype=np.int64)
    if count_rows:
        counts[:] = count_rows
    x_rel = X - TG
    metrics = orbit_metrics(T_out, x_rel, V, setup.orbit.a, setup.orbit.omega)
    return SimulationResult(
        t=T_out, x=X, v=V, u=Uc, xv_hat=XV, v_hat=VH, counts=counts, target=TG, metrics=metrics,
        events_total=0 if cam is None else cam.total_events, wall_seconds=wall, ideal=not camera,
        setup_seconds=setup_s,
        events=cam.events() if (cam is not None and cfg.store_events) else None,
        alphas=(aq, al),
    )


# The figure lives in .plots (matplotlib is no part of the loop); kept importable from here.
from .plots import plot_simulation  # noqa: E402
