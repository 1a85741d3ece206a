"""Open-loop estimator study (the paper's Table 1) and calibration of alpha_q, alpha_l.

A motion is shown to the simulated event camera -- the paper's protocol of alternating
phases to random targets at random peak speeds (:func:`.motion.protocol_motion`, the
default), or a random smooth oscillation -- and the per-window net counts of the two
kernels are median filtered and scaled by a constant found by one-parameter least
squares against the ground truth, as in the paper. The ground truth of a window
[t, t + dt] is the window average (x(t+dt)^2 - x(t)^2) / (2 dt) of x xdot and
(x(t+dt) - x(t)) / dt of xdot: the quantities an ideal camera's counts are exactly
proportional to for the quadratic and linear profiles.

Two error norms are reported over the N_s windows of a run: the RMS sqrt(mean(e^2)) and
the paper's Table 1 metric (1/N_s) ||e||_2 = RMS / sqrt(N_s), which depends on N_s (the
paper prints neither N_s nor its sampling rate; see :data:`STUDY_ASSUMPTIONS`).
"""

from __future__ import annotations

import dataclasses
import functools
import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import events
from .. import model as model_pkg
from ..cache import cached_result
from ..exceptions import ConfigError
from ..setup import Pattern, Setup, paper_setup
from .dvs import DvsCamera, DvsParams
from .motion import (
    PROTOCOL_MIN_STROKE,
    PROTOCOL_RAMP_TIME,
    PROTOCOL_TRAVEL,
    PROTOCOL_V_MIN,
    Motion,
    PhaseMotion,
    make_motion,
    protocol_motion,
    random_oscillation,
)

__all__ = ["Motion", "PhaseMotion", "random_oscillation", "protocol_motion", "StudyResult", "estimator_study",
           "calibrate_alphas", "table1_grid", "table1_study", "Table1Trial", "TABLE1_TRIALS",
           "STUDY_ASSUMPTIONS", "calibrate_from_recording", "medfilt", "paper_norm", "rms_norm", "make_motion"]

#: Fewest windows with ground truth that a calibration from a recording accepts.
MIN_CALIBRATION_WINDOWS = 10
#: Interpolation intervals per window of the open-loop runs.
SUBSTEPS = 20
#: The Table 1 grid (inputs of the experiment, not its results): (v_max [m/s], a_max [m/s^2],
#: sigma [px], k [1/px]) of trials 1..8, in the paper's order (v_max fastest, then k, then sigma).
TABLE1_TRIALS = tuple((v, a, s, k) for s in (330.0, 430.0) for k in (1.299e-3, 2.205e-3)
                      for v, a in ((0.45, 2.0), (0.65, 3.0)))
#: What the simulated Table 1 assumes where the paper prints nothing (beside the setup's
#: :data:`ebvs_cert.setup.PAPER_ASSUMPTIONS`: lens, distance, C, kernel size, window).
STUDY_ASSUMPTIONS: dict[str, str] = {
    "table1.N_s": (
        "N_s = the run's windows (duration / dt; 2000 for 10 s of 5 ms windows). The paper's "
        "(1/N_s)||e||_2 equals RMS / sqrt(N_s), so its absolute value scales as 1/sqrt(N_s) "
        "and is not comparable without the paper's N_s; ratios between trials of equal N_s are comparable"
    ),
    "table1.sampling": (
        "one sample per counting window (dt = 5 ms, the setup's), ground truth the exact "
        "window averages of x xdot and xdot (the paper: motion capture and wheel encoders)"
    ),
    "table1.motion": (
        "rest-to-rest trapezoidal phases, forward and backward in turn; target uniform in "
        f"{PROTOCOL_TRAVEL:.0%} of the pattern's travel (+-0.23 m on the preset) and at least "
        f"{PROTOCOL_MIN_STROKE} m from the start; commanded peak uniform in [{PROTOCOL_V_MIN}, 1] "
        f"v_max; a_max the table's approximate value (or v_max / {PROTOCOL_RAMP_TIME} s)"
    ),
    "table1.runs": (
        "each trial runs every camera seed (threshold mismatch and noise) times every motion "
        "repetition; a repetition's motion is the same draw in all eight trials (common random "
        "numbers: the trial ratios compare like with like)"
    ),
}


def paper_norm(e: np.ndarray) -> float:
    """The paper's Table 1 norm (1/N_s) ||e||_2 over the N_s samples of ``e``.

    Parameters
    ----------
    e : numpy.ndarray
        The errors, one per sample.

    Returns
    -------
    float
        sqrt(sum e^2) / N_s.

    Examples
    --------
    >>> paper_norm(np.array([3.0, 4.0]))
    2.5
    """
    a = np.asarray(e, dtype=float)
    return float(np.sqrt(a @ a) / len(a))


def rms_norm(e: np.ndarray) -> float:
    """The RMS sqrt(mean(e^2)) of ``e`` (= sqrt(N_s) times :func:`paper_norm`).

    Parameters
    ----------
    e : numpy.ndarray
        The errors, one per sample.

    Returns
    -------
    float
        sqrt(sum e^2 / N_s).

    Examples
    --------
    >>> float(round(rms_norm(np.array([3.0, 4.0])), 6))
    3.535534
    """
    a = np.asarray(e, dtype=float)
    return float(np.sqrt(np.mean(a**2)))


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


def _param(pattern: Pattern, name: str) -> float:
    value = pattern.param_dict.get(name)
    if value is None:
        raise ConfigError(f"the pattern {pattern.expr!r} has no numeric parameter {name!r}")
    return float(value)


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
    """Windows of the run: N_s, the samples both norms are taken over."""
    e_q_paper: float
    """The paper's (1/N_s) ||xv_hat - x xdot||_2 [m^2/s] (= e_q / sqrt(N_s))."""
    e_l_paper: float
    """The paper's (1/N_s) ||v_hat - xdot||_2 [m/s] (= e_l / sqrt(N_s))."""
    motion: str
    """The motion: ``protocol`` (the paper's phases) or ``oscillation``."""
    seed: int
    """Seed of the motion."""
    camera_seed: int
    """Seed of the camera's mismatch and noise."""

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


def _run_counts(setup: Setup, dvs: DvsParams, motion: Motion | PhaseMotion, duration: float,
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


def _with_patterns(setup: Setup, sigma: float | None, k: float | None) -> Setup:
    if sigma is not None:
        setup = dataclasses.replace(setup, pattern_q=Pattern(setup.pattern_q.expr, {"sigma": sigma},
                                                              setup.pattern_q.u_range))
    if k is not None:
        setup = dataclasses.replace(setup, pattern_l=Pattern(setup.pattern_l.expr, {"k": k},
                                                              setup.pattern_l.u_range))
    return setup


def estimator_study(setup: Setup | None = None, v_max: float = 0.45, sigma: float | None = None,
                    k: float | None = None, duration: float = 20.0, median: int = 5, seed: int = 0,
                    dvs: DvsParams | None = None, motion: str = "protocol", a_max: float | None = None,
                    camera_seed: int | None = None) -> StudyResult:
    """Calibrate and evaluate both estimators on a motion with peak speed v_max (one Table 1 cell).

    The per-window net counts are median filtered and scaled by one-parameter least
    squares against the window averages of x xdot and xdot; both the RMS and the paper's
    (1/N_s) ||e||_2 of the residuals are reported, with Theorem 1's epsilon for the
    motion's envelope.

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
        Seed of the motion and, without ``dvs`` or ``camera_seed``, of the camera.
    dvs : DvsParams, optional
        The camera's non-idealities (its seed is replaced by ``camera_seed`` when given).
    motion : str
        ``protocol`` (the paper's, default) or ``oscillation``; see :func:`make_motion`.
    a_max : float, optional
        The protocol's acceleration limit [m/s^2].
    camera_seed : int, optional
        Seed of the camera's mismatch and noise; None: ``dvs``'s seed, or ``seed``.

    Returns
    -------
    StudyResult
        Constants and normalised errors of both estimates.

    Raises
    ------
    ConfigError
        For an unknown motion, a run without events or a motion outside the pattern.
    """
    setup = _with_patterns(setup or paper_setup(), sigma, k)
    path = make_motion(setup, motion, v_max, a_max, duration, seed)
    if camera_seed is not None:
        dvs = dataclasses.replace(dvs or DvsParams(), seed=camera_seed)
    dvs = dvs or DvsParams(seed=seed)
    counts, truth = _run_counts(setup, dvs, path, duration)
    aq, eq = _fit(counts[:, 0], truth[:, 0], median)
    al, el = _fit(counts[:, 1], truth[:, 1], median)
    env = path.envelope(duration)
    bq = model_pkg.estimator_bounds(setup.pattern_q, setup.kernel_q, setup.camera, env, setup.control.dt)
    bl = model_pkg.estimator_bounds(setup.pattern_l, setup.kernel_l, setup.camera, env, setup.control.dt)
    return StudyResult(
        v_max=v_max, sigma=_param(setup.pattern_q, "sigma"), k=_param(setup.pattern_l, "k"),
        alpha_q=aq, alpha_l=al, e_q=rms_norm(eq), e_l=rms_norm(el), rel_e_q=rms_norm(eq) / rms_norm(truth[:, 0]),
        rel_e_l=rms_norm(el) / rms_norm(truth[:, 1]), eps_q=bq.eps, eps_l=bl.eps, a_max=env.a_max,
        windows=len(counts), e_q_paper=paper_norm(eq), e_l_paper=paper_norm(el), motion=motion, seed=seed,
        camera_seed=dvs.seed,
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


@functools.lru_cache(maxsize=16)
def _calibrate_cached(setup: Setup, dvs: DvsParams, duration: float, median: int, seed: int) -> tuple[float, float]:
    """The same open-loop calibration (setup, camera, run) once per process, and on disk across
    processes (:func:`~ebvs_cert.cache.cached_result`): every simulation without given constants asks for it."""
    key = {"setup": setup.to_dict(), "dvs": dataclasses.asdict(dvs), "duration": duration, "median": median,
           "seed": seed}
    aq, al = cached_result("calibration", key, lambda: list(_calibrate(setup, dvs, duration, median, seed)))
    return float(aq), float(al)


def table1_grid(setup: Setup | None = None, duration: float = 20.0, seed: int = 0,
                dvs: DvsParams | None = None, motion: str = "protocol") -> list[StudyResult]:
    """The paper's Table 1 grid, one run per cell: v_max in {0.45, 0.65}, sigma in {330, 430}, k in {1.299e-3, 2.205e-3}.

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
    motion : str
        ``protocol`` (the paper's, with the table's a_max) or ``oscillation``.

    Returns
    -------
    list of StudyResult
        The eight runs, v_max slowest, then sigma, then k.
    """
    by = {(v, s, kk): a for v, a, s, kk in TABLE1_TRIALS}
    return [estimator_study(setup, v, s, kk, duration, seed=seed, dvs=dvs, motion=motion,
                            a_max=by[(v, s, kk)] if motion == "protocol" else None)
            for v in (0.45, 0.65) for s in (330.0, 430.0) for kk in (1.299e-3, 2.205e-3)]


def _stats(values: Sequence[float] | np.ndarray) -> dict[str, float]:
    a = np.asarray(values, dtype=float)
    return {"mean": float(a.mean()), "std": float(a.std(ddof=1)) if len(a) > 1 else 0.0,
            "min": float(a.min()), "max": float(a.max()), "n": len(a)}


@dataclass(frozen=True)
class Table1Trial:
    """One trial (row) of Table 1: its inputs and every run (camera seed x motion repetition)."""

    trial: int
    """The row's number, 1..8 in the paper's order."""
    v_max: float
    """Peak speed bound [m/s]."""
    a_max: float
    """Acceleration limit [m/s^2] (the protocol's; the oscillation's largest bound otherwise)."""
    sigma: float
    """Width of the quadratic pattern [px]."""
    k: float
    """Slope of the linear pattern [1/px]."""
    runs: tuple[StudyResult, ...]
    """The runs, repetition slowest, then camera seed."""

    def values(self, name: str) -> np.ndarray:
        """One field of every run.

        Parameters
        ----------
        name : str
            A :class:`StudyResult` field (``e_q``, ``e_l_paper``, ...).

        Returns
        -------
        numpy.ndarray
            The values, in the order of :attr:`runs`.
        """
        return np.array([getattr(r, name) for r in self.runs], dtype=float)

    def stats(self, name: str) -> dict[str, float]:
        """Mean, sample standard deviation, min, max and count of one field over the runs.

        Parameters
        ----------
        name : str
            A :class:`StudyResult` field.

        Returns
        -------
        dict
            ``mean``, ``std`` (0 for one run), ``min``, ``max``, ``n``.
        """
        return _stats(self.values(name))

    def to_dict(self) -> dict[str, Any]:
        """Inputs, the statistics of both norms of both estimates, and every run.

        Returns
        -------
        dict
            ``trial``, ``v_max``, ``a_max``, ``sigma``, ``k``, ``stats`` (per norm) and ``runs``.
        """
        names = ("e_q", "e_l", "e_q_paper", "e_l_paper", "rel_e_q", "rel_e_l", "eps_q", "eps_l")
        return {"trial": self.trial, "v_max": self.v_max, "a_max": self.a_max, "sigma": self.sigma, "k": self.k,
                "stats": {n: self.stats(n) for n in names}, "runs": [r.to_dict() for r in self.runs]}


def table1_study(setup: Setup | None = None, duration: float = 10.0, seeds: int | Sequence[int] = 3,
                 repeats: int = 1, motion: str = "protocol", dvs: DvsParams | None = None,
                 median: int = 5, trials: Sequence[tuple[float, float, float, float]] = TABLE1_TRIALS,
                 ) -> list[Table1Trial]:
    """The paper's Table 1 in simulation, every trial over camera seeds and motion repetitions.

    Repetition r draws its motion with seed r in every trial (the same targets and relative
    peaks at each v_max), so the ratios between trials compare like with like; camera seed c
    draws the threshold mismatch and the noise.

    Parameters
    ----------
    setup : Setup, optional
        The base setup; the paper's by default.
    duration : float
        Length of each run [s] (N_s = duration / dt windows).
    seeds : int or sequence of int
        Camera seeds, or their number (seeds 0 .. n-1).
    repeats : int
        Motion repetitions per camera seed.
    motion : str
        ``protocol`` (the paper's) or ``oscillation``.
    dvs : DvsParams, optional
        The camera's non-idealities (its seed replaced by each camera seed).
    median : int
        Median-filter length in windows (odd).
    trials : sequence of tuple
        (v_max, a_max, sigma, k) per trial; the paper's eight by default.

    Returns
    -------
    list of Table1Trial
        One per trial, in the given order (numbered from 1).

    Raises
    ------
    ConfigError
        If there is no seed or no repetition.
    """
    cams = list(range(seeds)) if isinstance(seeds, (int, np.integer)) else [int(c) for c in seeds]
    if not cams or repeats < 1:
        raise ConfigError(f"the study needs at least one camera seed and one repetition, got seeds={seeds!r}, "
                          f"repeats={repeats}")
    out = []
    for i, (v, a, s, kk) in enumerate(trials, start=1):
        runs = tuple(estimator_study(setup, v, s, kk, duration, median, seed=r, dvs=dvs, motion=motion,
                                     a_max=a if motion == "protocol" else None, camera_seed=c)
                     for r in range(repeats) for c in cams)
        a_env = a if motion == "protocol" else max(r.a_max for r in runs)
        out.append(Table1Trial(i, v, a_env, s, kk, runs))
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
    res = events.count_file(events_path, events.setup_kernels(setup), W)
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
                    "e_q": rms_norm(eq), "e_l": rms_norm(el),
                    "max_window_error_q": float(np.max(np.abs(aq * net[:, 0] - truth[:, 0]))),
                    "max_window_error_l": float(np.max(np.abs(al * net[:, 1] - truth[:, 1])))}
