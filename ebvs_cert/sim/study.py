"""Open-loop estimator study (the paper's Table 1) and calibration of alpha_q, alpha_l.

A random smooth oscillatory motion is shown to the simulated event camera; the
per-window net counts of the two kernels are median filtered and scaled by a
constant found by one-parameter least squares against the ground truth, as in
the paper. The ground truth of a window [t, t + dt] is the window average
(x(t+dt)^2 - x(t)^2) / (2 dt) of x xdot and (x(t+dt) - x(t)) / dt of xdot: the
quantities an ideal camera's counts are exactly proportional to for the
quadratic and linear profiles.

The reported errors are length-normalised L2 norms ||e|| = sqrt(mean(e^2)).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..events import count_file, setup_kernels
from ..exceptions import ConfigError
from ..model.estimator import MotionEnvelope, estimator_bounds
from ..setup import Pattern, Setup, paper_setup
from .dvs import DvsCamera, DvsParams

__all__ = ["Motion", "random_oscillation", "StudyResult", "estimator_study", "calibrate_alphas",
           "table1_grid", "calibrate_from_recording", "medfilt"]

#: Samples per second of the grid on which a motion's position range is evaluated.
ENVELOPE_RATE = 2000
#: Margin added to a motion's position range [m].
ENVELOPE_MARGIN = 1e-4
#: Fewest windows with ground truth that a calibration from a recording accepts.
MIN_CALIBRATION_WINDOWS = 10
#: Interpolation intervals per window of the open-loop runs.
SUBSTEPS = 20


def medfilt(x: np.ndarray, size: int) -> np.ndarray:
    """Running median of odd length ``size`` with zero padding at both ends (scipy.signal.medfilt's 1-D rule).

    Parameters
    ----------
    x : numpy.ndarray
        The 1-D signal.
    size : int
        Window length (odd, >= 1).

    Returns
    -------
    numpy.ndarray
        The median of each sample's window (floats), as long as ``x``.

    Raises
    ------
    ConfigError
        If ``size`` is not odd and positive or ``x`` is not 1-D.

    Examples
    --------
    >>> medfilt(np.array([3.0, 1.0, 2.0, 5.0, 4.0]), 3)
    array([1., 2., 2., 4., 4.])
    """
    a = np.asarray(x, dtype=float)
    if a.ndim != 1:
        raise ConfigError(f"medfilt takes a 1-D signal, got shape {a.shape}")
    if size < 1 or size % 2 == 0:
        raise ConfigError(f"the median filter's length must be odd and >= 1, got {size}")
    if size == 1 or len(a) == 0:
        return a.copy()
    h = size // 2
    padded = np.concatenate([np.zeros(h), a, np.zeros(h)])
    windows = np.lib.stride_tricks.sliding_window_view(padded, size)
    return np.partition(windows, h, axis=1)[:, h]  # odd length: the middle value itself


def _rms(a: np.ndarray) -> float:
    """Length-normalised L2 norm sqrt(mean(a^2))."""
    return float(np.sqrt(np.mean(a**2)))


def _param(pattern: Pattern, name: str) -> float:
    value = pattern.param_dict.get(name)
    if value is None:
        raise ConfigError(f"the pattern {pattern.expr!r} has no numeric parameter {name!r}")
    return float(value)


@dataclass(frozen=True)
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


@dataclass(frozen=True)
class StudyResult:
    """One open-loop run: calibrated constants and normalised errors of both estimates."""

    v_max: float
    """The motion's speed bound [m/s]."""
    sigma: float
    """Width of the quadratic pattern [px]."""
    k: float
    """Slope of the linear pattern [1/px]."""
    alpha_q: float
    """Least-squares constant of K1 [m^2/s per count]."""
    alpha_l: float
    """Least-squares constant of K2 [m/s per count]."""
    e_q: float
    """||xv_hat - x xdot|| [m^2/s]."""
    e_l: float
    """||v_hat - xdot|| [m/s]."""
    rel_e_q: float
    """e_q over ||x xdot||."""
    rel_e_l: float
    """e_l over ||xdot||."""
    eps_q: float
    """Theorem 1's epsilon of K1 for the motion's envelope."""
    eps_l: float
    """Theorem 1's epsilon of K2."""
    a_max: float
    """The motion's acceleration bound [m/s^2]."""
    windows: int
    """Windows of the run."""

    def to_dict(self) -> dict[str, Any]:
        """The fields as plain values.

        Returns
        -------
        dict
            One entry per field.
        """
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> StudyResult:
        """The result :meth:`to_dict` gave.

        Parameters
        ----------
        d : dict
            One entry per field (extra keys are an error).

        Returns
        -------
        StudyResult
            The result.
        """
        names = {f.name for f in dataclasses.fields(cls)}
        if set(d) != names:
            raise ConfigError(f"a StudyResult needs the keys {sorted(names)}, got {sorted(d)}")
        return cls(**d)


def _run_counts(setup: Setup, dvs: DvsParams, motion: Motion, duration: float,
                substeps: int = SUBSTEPS) -> tuple[np.ndarray, np.ndarray]:
    dt = setup.control.dt
    n = int(round(duration / dt))
    cam = DvsCamera(setup, dvs, store_events=False)
    cam.start(float(motion.x(0.0)))
    # every window's samples at once (the same numbers as window by window)
    ts = np.arange(n)[:, None] * dt + np.linspace(0, dt, substeps + 1)
    xs = motion.x(ts)
    counts = np.array([cam.advance(ts[k], xs[k]) for k in range(n)], dtype=float).reshape(n, 2)
    t0 = np.arange(n) * dt
    x0, x1 = motion.x(t0), motion.x(t0 + dt)
    truth = np.stack([(x1**2 - x0**2) / (2 * dt), (x1 - x0) / dt], 1)
    return counts, truth


def _fit(counts: np.ndarray, truth: np.ndarray, median: int) -> tuple[float, np.ndarray]:
    c = medfilt(counts, median) if median > 1 else counts
    denom = float(c @ c)
    if denom == 0:
        raise ConfigError("no events in the run: the kernel never saw a change")
    alpha = float(c @ truth) / denom
    return alpha, alpha * c - truth


def estimator_study(setup: Setup | None = None, v_max: float = 0.45, sigma: float | None = None,
                    k: float | None = None, duration: float = 20.0, median: int = 5, seed: int = 0,
                    dvs: DvsParams | None = None) -> StudyResult:
    """Calibrate and evaluate both estimators on a random oscillation with peak speed v_max.

    The per-window net counts are median filtered and scaled by one-parameter least
    squares against the window averages of x xdot and xdot; Theorem 1's epsilon
    is reported alongside for the motion's envelope (one cell of the paper's Table 1).

    Parameters
    ----------
    setup : Setup, optional
        Camera, patterns, kernels and window; the paper's by default.
    v_max : float
        The motion's speed bound [m/s].
    sigma : float, optional
        Width of the quadratic pattern [px] (replaces the setup's).
    k : float, optional
        Slope of the linear pattern [1/px] (replaces the setup's).
    duration : float
        Length of the run [s].
    median : int
        Median-filter length in windows (odd).
    seed : int
        Seed of the motion and, without ``dvs``, of the camera.
    dvs : DvsParams, optional
        The camera's non-idealities.

    Returns
    -------
    StudyResult
        Constants and normalised errors of both estimates.
    """
    setup = setup or paper_setup()
    if sigma is not None:
        setup = dataclasses.replace(setup, pattern_q=Pattern(setup.pattern_q.expr, {"sigma": sigma},
                                                              setup.pattern_q.u_range))
    if k is not None:
        setup = dataclasses.replace(setup, pattern_l=Pattern(setup.pattern_l.expr, {"k": k},
                                                              setup.pattern_l.u_range))
    rng = np.random.default_rng(seed)
    motion = random_oscillation(v_max, rng)
    dvs = dvs or DvsParams(seed=seed)
    counts, truth = _run_counts(setup, dvs, motion, duration)
    aq, eq = _fit(counts[:, 0], truth[:, 0], median)
    al, el = _fit(counts[:, 1], truth[:, 1], median)
    env = motion.envelope(duration)
    bq = estimator_bounds(setup.pattern_q, setup.kernel_q, setup.camera, env, setup.control.dt)
    bl = estimator_bounds(setup.pattern_l, setup.kernel_l, setup.camera, env, setup.control.dt)
    return StudyResult(
        v_max=v_max, sigma=_param(setup.pattern_q, "sigma"), k=_param(setup.pattern_l, "k"),
        alpha_q=aq, alpha_l=al, e_q=_rms(eq), e_l=_rms(el), rel_e_q=_rms(eq) / _rms(truth[:, 0]),
        rel_e_l=_rms(el) / _rms(truth[:, 1]), eps_q=bq.eps, eps_l=bl.eps, a_max=env.a_max,
        windows=len(counts),
    )


def calibrate_alphas(setup: Setup | None = None, dvs: DvsParams | None = None, duration: float = 10.0,
                     median: int = 5, seed: int = 12345) -> tuple[float, float]:
    """alpha_q, alpha_l by least squares on an open-loop run at the orbit's speed (as in the paper).

    Parameters
    ----------
    setup : Setup, optional
        The loop; the paper's by default.
    dvs : DvsParams, optional
        The camera's non-idealities (seeded with ``seed`` by default).
    duration : float
        Length of the open-loop run [s].
    median : int
        Median-filter length in windows (odd).
    seed : int
        Seed of the motion (a random oscillation at 0.9 a omega).

    Returns
    -------
    tuple of float
        (alpha_q, alpha_l).
    """
    setup = setup or paper_setup()
    dvs = dvs or DvsParams(seed=seed)
    try:
        hash((setup, dvs))
    except TypeError:  # an unhashable setup (e.g. kernel weights as an array): no cache
        return _calibrate(setup, dvs, duration, median, seed)
    return _calibrate_cached(setup, dvs, float(duration), int(median), int(seed))


def _calibrate(setup: Setup, dvs: DvsParams, duration: float, median: int, seed: int) -> tuple[float, float]:
    rng = np.random.default_rng(seed)
    motion = random_oscillation(0.9 * setup.orbit.a * setup.orbit.omega, rng, omega=setup.orbit.omega)
    counts, truth = _run_counts(setup, dvs, motion, duration)
    return _fit(counts[:, 0], truth[:, 0], median)[0], _fit(counts[:, 1], truth[:, 1], median)[0]


#: The same open-loop calibration (setup, camera, run) is done once per process: every
#: simulation without given constants asks for it.
_calibrate_cached = functools.lru_cache(maxsize=16)(_calibrate)


def table1_grid(setup: Setup | None = None, duration: float = 20.0, seed: int = 0,
                dvs: DvsParams | None = None) -> list[StudyResult]:
    """The paper's Table 1 grid: v_max in {0.45, 0.65}, sigma in {330, 430}, k in {1.299e-3, 2.205e-3}.

    Parameters
    ----------
    setup : Setup, optional
        The base setup; the paper's by default.
    duration : float
        Length of each run [s].
    seed : int
        Seed of every run.
    dvs : DvsParams, optional
        The camera's non-idealities.

    Returns
    -------
    list of StudyResult
        The eight runs, v_max slowest, then sigma, then k.
    """
    out = []
    for v in (0.45, 0.65):
        for s in (330.0, 430.0):
            for kk in (1.299e-3, 2.205e-3):
                out.append(estimator_study(setup, v, s, kk, duration, seed=seed, dvs=dvs))
    return out


def calibrate_from_recording(setup: Setup, events_path: str | os.PathLike, truth_t_us: np.ndarray,
                             truth_x: np.ndarray, median: int = 5) -> tuple[float, float, dict[str, float]]:
    """alpha_q, alpha_l from a recording with ground-truth position (the paper's procedure).

    The recording is counted in the setup's kernels and windows; the truth x(t) [m] at
    times [us] (sensor clock) is interpolated to the window edges, giving the window
    averages of x xdot and xdot; after the median filter, one-parameter least squares.

    Parameters
    ----------
    setup : Setup
        Kernels, camera and window.
    events_path : str or os.PathLike
        The recording (any format :func:`ebvs_cert.events.open_events` reads).
    truth_t_us : numpy.ndarray
        Ground-truth times [us of the sensor clock], increasing.
    truth_x : numpy.ndarray
        Ground-truth positions [m].
    median : int
        Median-filter length in windows (odd).

    Returns
    -------
    tuple
        alpha_q, alpha_l and a dict with ``windows`` (used), ``windows_without_truth``,
        ``e_q`` and ``e_l`` (the fit's residual norms) and ``max_window_error_q`` / ``_l``
        (the largest error of one window's estimate: a measured per-window error bound).

    Raises
    ------
    ConfigError
        If the recording has no events, the truth's times do not increase, or the truth
        covers fewer than 10 windows.
    """
    W = int(round(setup.control.dt * 1e6))
    res = count_file(events_path, setup_kernels(setup), W)
    if res.t0_us is None:
        raise ConfigError(f"the recording {os.fspath(events_path)!r} holds no events")
    n = len(res.net)
    edges = res.t0_us + np.arange(n + 1) * W
    tt = np.asarray(truth_t_us, dtype=float)
    if np.any(np.diff(tt) <= 0):
        raise ConfigError("ground-truth times must increase")
    covered = (edges[:-1] >= tt[0]) & (edges[1:] <= tt[-1])  # windows inside the ground truth
    if covered.sum() < MIN_CALIBRATION_WINDOWS:
        raise ConfigError(f"the ground truth covers fewer than {MIN_CALIBRATION_WINDOWS} of the "
                          "recording's windows")
    xe = np.interp(edges, tt, np.asarray(truth_x, dtype=float))
    dt = W * 1e-6
    truth = np.stack([(xe[1:] ** 2 - xe[:-1] ** 2) / (2 * dt), (xe[1:] - xe[:-1]) / dt], 1)[covered]
    net = res.net[covered].astype(float)
    aq, eq = _fit(net[:, 0], truth[:, 0], median)
    al, el = _fit(net[:, 1], truth[:, 1], median)
    # the largest error of one window's estimate (unfiltered): a median of such estimates is off
    # by no more than that from the median of the true window averages (what the sampled model feeds)
    return aq, al, {"windows": int(covered.sum()), "windows_without_truth": int(n - covered.sum()),
                    "e_q": _rms(eq), "e_l": _rms(el),
                    "max_window_error_q": float(np.max(np.abs(aq * net[:, 0] - truth[:, 0]))),
                    "max_window_error_l": float(np.max(np.abs(al * net[:, 1] - truth[:, 1])))}
