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
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.signal

from ..exceptions import ConfigError
from ..model.estimator import MotionEnvelope, estimator_bounds
from ..setup import Pattern, Setup, paper_setup
from .dvs import DvsCamera, DvsParams

__all__ = ["Motion", "random_oscillation", "StudyResult", "estimator_study", "calibrate_alphas",
           "table1_grid"]


@dataclass(frozen=True)
class Motion:
    """x(t) = sum A_i sin(w_i t + phi_i) with exact speed and acceleration bounds."""

    A: np.ndarray
    w: np.ndarray
    phi: np.ndarray

    def x(self, t):
        return (self.A * np.sin(np.multiply.outer(np.asarray(t, float), self.w) + self.phi)).sum(-1)

    def v(self, t):
        return (self.A * self.w * np.cos(np.multiply.outer(np.asarray(t, float), self.w) + self.phi)).sum(-1)

    def envelope(self, duration: float) -> MotionEnvelope:
        tg = np.linspace(0, duration, int(duration * 2000) + 1)
        xs = self.x(tg)
        vm = float(np.abs(self.A * self.w).sum())
        return MotionEnvelope(float(xs.min()) - 1e-4, float(xs.max()) + 1e-4, vm,
                              float(np.abs(self.A * self.w**2).sum()))


def random_oscillation(v_max: float, rng: np.random.Generator, omega: float = 2 * math.pi / 1.5,
                       n_modes: int = 3, spread: float = 0.3) -> Motion:
    """A smooth random oscillation around omega whose peak speed bound is exactly v_max."""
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
    sigma: float
    k: float
    alpha_q: float
    alpha_l: float
    e_q: float
    e_l: float
    rel_e_q: float
    rel_e_l: float
    eps_q: float
    eps_l: float
    a_max: float
    windows: int

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def _run_counts(setup: Setup, dvs: DvsParams, motion: Motion, duration: float, substeps: int = 20):
    dt = setup.control.dt
    n = int(round(duration / dt))
    cam = DvsCamera(setup, dvs, store_events=False)
    cam.start(float(motion.x(0.0)))
    counts = np.empty((n, 2))
    for k in range(n):
        ts = k * dt + np.linspace(0, dt, substeps + 1)
        counts[k] = cam.advance(ts, motion.x(ts))
    t0 = np.arange(n) * dt
    x0, x1 = motion.x(t0), motion.x(t0 + dt)
    truth = np.stack([(x1**2 - x0**2) / (2 * dt), (x1 - x0) / dt], 1)
    return counts, truth


def _fit(counts: np.ndarray, truth: np.ndarray, median: int) -> tuple[float, np.ndarray]:
    c = scipy.signal.medfilt(counts, median) if median > 1 else counts
    denom = float(c @ c)
    if denom == 0:
        raise ConfigError("no events in the run: the kernel never saw a change")
    alpha = float(c @ truth) / denom
    return alpha, alpha * c - truth


def estimator_study(setup: Setup | None = None, v_max: float = 0.45, sigma: float | None = None,
                    k: float | None = None, duration: float = 20.0, median: int = 5, seed: int = 0,
                    dvs: DvsParams | None = None) -> StudyResult:
    """Calibrate and evaluate both estimators on a random oscillation with peak speed v_max."""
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
    rms = lambda a: float(np.sqrt(np.mean(a**2)))  # noqa: E731
    return StudyResult(
        v_max=v_max, sigma=float(setup.pattern_q.param_dict["sigma"]), k=float(setup.pattern_l.param_dict["k"]),
        alpha_q=aq, alpha_l=al, e_q=rms(eq), e_l=rms(el), rel_e_q=rms(eq) / rms(truth[:, 0]),
        rel_e_l=rms(el) / rms(truth[:, 1]), eps_q=bq.eps, eps_l=bl.eps, a_max=env.a_max,
        windows=len(counts),
    )


def calibrate_alphas(setup: Setup | None = None, dvs: DvsParams | None = None, duration: float = 10.0,
                     median: int = 5, seed: int = 12345) -> tuple[float, float]:
    """alpha_q, alpha_l by least squares on an open-loop run at the orbit's speed (as in the paper)."""
    setup = setup or paper_setup()
    rng = np.random.default_rng(seed)
    motion = random_oscillation(0.9 * setup.orbit.a * setup.orbit.omega, rng, omega=setup.orbit.omega)
    counts, truth = _run_counts(setup, dvs or DvsParams(seed=seed), motion, duration)
    return _fit(counts[:, 0], truth[:, 0], median)[0], _fit(counts[:, 1], truth[:, 1], median)[0]


def table1_grid(setup: Setup | None = None, duration: float = 20.0, seed: int = 0,
                dvs: DvsParams | None = None) -> list[StudyResult]:
    """The paper's Table 1 grid: v_max in {0.45, 0.65}, sigma in {330, 430}, k in {1.299e-3, 2.205e-3}."""
    out = []
    for v in (0.45, 0.65):
        for s in (330.0, 430.0):
            for kk in (1.299e-3, 2.205e-3):
                out.append(estimator_study(setup, v, s, kk, duration, seed=seed, dvs=dvs))
    return out


def calibrate_from_recording(setup: Setup, events_path: str, truth_t_us: np.ndarray, truth_x: np.ndarray,
                             median: int = 5) -> tuple[float, float, dict[str, float]]:
    """alpha_q, alpha_l from a recording with ground-truth position (the paper's procedure).

    The recording is counted in the setup's kernels and windows; the truth x(t) [m] at
    times [us] (sensor clock) is interpolated to the window edges, giving the window
    averages of x xdot and xdot; after the median filter, one-parameter least squares.
    """
    from ..events.counting import count_file
    from ..events.types import setup_kernels

    W = int(round(setup.control.dt * 1e6))
    res = count_file(events_path, setup_kernels(setup), W)
    n = len(res.net)
    edges = res.t0_us + np.arange(n + 1) * W
    tt = np.asarray(truth_t_us, dtype=float)
    if np.any(np.diff(tt) <= 0):
        raise ConfigError("ground-truth times must increase")
    covered = (edges[:-1] >= tt[0]) & (edges[1:] <= tt[-1])  # windows inside the ground truth
    if covered.sum() < 10:
        raise ConfigError("the ground truth covers fewer than 10 of the recording's windows")
    xe = np.interp(edges, tt, np.asarray(truth_x, dtype=float))
    dt = W * 1e-6
    truth = np.stack([(xe[1:] ** 2 - xe[:-1] ** 2) / (2 * dt), (xe[1:] - xe[:-1]) / dt], 1)[covered]
    net = res.net[covered].astype(float)
    aq, eq = _fit(net[:, 0], truth[:, 0], median)
    al, el = _fit(net[:, 1], truth[:, 1], median)
    rms = lambda a: float(np.sqrt(np.mean(a**2)))  # noqa: E731
    return aq, al, {"windows": int(covered.sum()), "windows_without_truth": int(n - covered.sum()),
                    "e_q": rms(eq), "e_l": rms(el)}
