"""DVS event-camera model of the kernel regions looking at the monitor.

Each kernel pixel keeps its own reference log level and fires an ON (OFF)
event when its log intensity rises (falls) by its own threshold from that
reference; the reference then moves by the threshold. Between samples the log
intensity is interpolated linearly, and each event's time is the interpolated
crossing time (not rounded to the step). Non-idealities, each optional:

* per-pixel threshold mismatch: C_on, C_off ~ N(C, (mismatch C)^2), clipped to >= 0.1 C;
* refractory period: after an event the pixel waits; a crossing during the
  wait fires at its end (the level is not lost);
* shot noise: Poisson events at ``shot_rate`` per pixel (random polarity),
  not moving the reference;
* leak: the reference drifts down at ``leak_rate * C`` per second, giving ON
  events at about ``leak_rate`` per pixel;
* monitor: 8-bit quantisation and display gamma of exp(f).

Defaults follow v2e (its threshold 0.2 with sigma 0.03 is a 15 % mismatch, kept
relative here to the camera's threshold C; refractory 0.5 ms) with shot noise
0.5 Hz and leak 0.1 Hz per pixel;
:meth:`DvsParams.ideal` turns every non-ideality off.

The per-pixel loop is compiled by numba; events come out as a numpy
structured array with fields t (us), x, y (sensor pixel), p (+1 / -1).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numba
import numpy as np
import sympy as sp

from ..events import EVENT_DTYPE
from ..exceptions import ConfigError, SimulationError
from ..setup import Camera, Kernel, Pattern, Setup, U

__all__ = ["DvsParams", "KernelSensor", "DvsCamera"]

#: Lowest per-pixel threshold after the mismatch draw, relative to C.
MIN_THRESHOLD = 0.1
#: Samples of the pattern used to find its brightest value (monitor model).
F_MAX_SAMPLES = 4001


@dataclass(frozen=True)
class DvsParams:
    """Non-idealities of the simulated DVS pixels."""

    mismatch: float = 0.15
    """Std of the per-pixel thresholds relative to the mean threshold C (v2e: 0.03 / 0.2)."""
    refractory: float = 5e-4
    """Refractory period [s]."""
    shot_rate: float = 0.5
    """Shot-noise event rate per pixel [Hz]."""
    leak_rate: float = 0.1
    """Leak event rate per pixel [Hz]."""
    quantize_8bit: bool = False
    """Quantise the monitor's pixel values to 8 bits."""
    gamma: float | None = None
    """Display gamma (e.g. 2.2) applied with the quantisation; None for linear."""
    seed: int = 0
    """Seed of the mismatch and noise generator."""

    def __post_init__(self) -> None:
        for name in ("mismatch", "refractory", "shot_rate", "leak_rate"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ConfigError(f"DvsParams.{name} must be >= 0, got {v}")
        if self.gamma is not None and not self.gamma > 0:
            raise ConfigError(f"DvsParams.gamma must be positive, got {self.gamma}")

    @classmethod
    def ideal(cls) -> DvsParams:
        """No mismatch, no refractory period, no noise, no quantisation.

        Returns
        -------
        DvsParams
            The ideal camera, whose counts obey the exact count identity.

        Examples
        --------
        >>> DvsParams.ideal().mismatch
        0.0
        """
        return cls(mismatch=0.0, refractory=0.0, shot_rate=0.0, leak_rate=0.0)


@numba.njit(cache=True)
def _pixel_events(L0, L1, col_of_pixel, t0, t1, ref, c_on, c_off, t_last, refr, leak,
                  ev_t, ev_pix, ev_p, n_ev):
    """Advance every pixel from t0 to t1; append events; return (n_ev, net count)."""
    net = 0
    cap = ev_t.shape[0]
    span = t1 - t0
    for p in range(ref.shape[0]):
        c = col_of_pixel[p]
        l0 = L0[c]
        l1 = L1[c]
        dl = l1 - l0
        ref[p] -= leak * span
        while True:
            if l1 - ref[p] >= c_on[p]:
                level = ref[p] + c_on[p]
                pol = 1
            elif ref[p] - l1 >= c_off[p]:
                level = ref[p] - c_off[p]
                pol = -1
            else:
                break
            if dl != 0.0:
                tc = t0 + (level - l0) / dl * span
                if tc < t0:
                    tc = t0
                elif tc > t1:
                    tc = t1
            else:
                tc = t0
            te = max(tc, t_last[p] + refr)
            if te > t1:
                break  # refractory: the crossing waits for the next interval
            ref[p] = level
            t_last[p] = te
            net += pol
            if n_ev < cap:
                ev_t[n_ev] = te
                ev_pix[n_ev] = p
                ev_p[n_ev] = pol
            n_ev += 1
    return n_ev, net


@numba.njit(cache=True)
def _window_events(L, times, col_of_pixel, ref, c_on, c_off, t_last, refr, leak, ev_t, ev_pix, ev_p):
    """All sub-intervals of one window in one compiled call; returns (n_events, net count)."""
    n_ev = 0
    net = 0
    for k in range(times.shape[0] - 1):
        n_ev, d = _pixel_events(L[k], L[k + 1], col_of_pixel, times[k], times[k + 1], ref, c_on, c_off,
                                t_last, refr, leak, ev_t, ev_pix, ev_p, n_ev)
        net += d
    return n_ev, net


class KernelSensor:
    """The pixels of one kernel over one pattern: state, thresholds and event generation.

    Call :meth:`start` once, then :meth:`advance` window by window.

    Parameters
    ----------
    pattern : Pattern
        The log-intensity profile f(u) shown on the monitor.
    kernel : Kernel
        The pixel region (columns u, rows v).
    camera : Camera
        Focal length, distance to the monitor, contrast threshold C.
    params : DvsParams
        The non-idealities.
    rng : numpy.random.Generator
        Draws the mismatch, the initial residuals and the noise.
    store_events : bool
        Keep the events (else only counts).
    capacity : int
        Largest number of events in one window.
    """

    def __init__(self, pattern: Pattern, kernel: Kernel, camera: Camera, params: DvsParams,
                 rng: np.random.Generator, store_events: bool = True, capacity: int = 1 << 20) -> None:
        self.pattern, self.kernel, self.camera, self.params = pattern, kernel, camera, params
        self.x0, self.y0, _, _ = kernel.pixel_box(camera)
        f = pattern.numeric_expr()
        fn = sp.lambdify(U, f, "numpy")
        self._f: Callable[[np.ndarray], np.ndarray] = lambda s: np.asarray(fn(s) + 0 * s, dtype=float)
        self.u_cols = kernel.column_u()
        self.g = camera.fx / camera.Z
        n = kernel.nu * kernel.nv
        self.col_of_pixel = np.tile(np.arange(kernel.nu), kernel.nv).astype(np.int64)
        self.weights = kernel.weight_array().ravel()
        C = camera.C
        if params.mismatch > 0:
            self.c_on = np.clip(rng.normal(C, params.mismatch * C, n), MIN_THRESHOLD * C, None)
            self.c_off = np.clip(rng.normal(C, params.mismatch * C, n), MIN_THRESHOLD * C, None)
        else:
            self.c_on = np.full(n, C)
            self.c_off = np.full(n, C)
        self.t_last = np.full(n, -1e9)
        self.ref = np.full(n, math.nan)  # reference log level per pixel, set by start()
        self._started = False
        self._last_L = np.full(kernel.nu, math.nan)
        self._fmax: float | None = None
        self.leak = params.leak_rate * C
        self.rng = rng
        self.store = store_events
        cap = capacity if store_events else 1
        self._ev_t = np.empty(cap)
        self._ev_pix = np.empty(cap, np.int64)
        self._ev_p = np.empty(cap, np.int8)
        self._chunks: list[np.ndarray] = []
        self.total_events = 0
        self._ulo, self._uhi = pattern.u_range

    def log_intensity(self, x_rel: np.ndarray) -> np.ndarray:
        """Log intensity of each kernel column for robot positions x_rel (relative to the pattern).

        Column u sees the pattern at u - g x with g = fx / Z.

        Parameters
        ----------
        x_rel : numpy.ndarray
            Robot positions relative to the pattern [m].

        Returns
        -------
        numpy.ndarray
            (len(x_rel), nu) log intensities, with the monitor's quantisation and gamma.

        Raises
        ------
        ConfigError
            If a column sees past the pattern's range.
        """
        u = self.u_cols[None, :] - self.g * np.asarray(x_rel, dtype=float)[:, None]
        if u.min() < self._ulo or u.max() > self._uhi:
            raise ConfigError(
                f"the kernel sees columns outside the pattern's range {self.pattern.u_range} px "
                f"(robot at x = {float(np.max(np.abs(x_rel))):.3f} m); widen the pattern or reduce the motion"
            )
        L = self._f(u)
        p = self.params
        if p.quantize_8bit or p.gamma is not None:
            gam = p.gamma or 1.0
            # monitor pixel value for luminance exp(f) (max of the pattern's range -> 255)
            I = np.exp(L - self._f_max())
            code = np.round(255.0 * I ** (1.0 / gam)) if p.quantize_8bit else 255.0 * I ** (1.0 / gam)
            L = gam * np.log(np.maximum(code, 0.5) / 255.0)
        return L

    def _f_max(self) -> float:
        if self._fmax is None:
            grid = np.linspace(*self.pattern.u_range, F_MAX_SAMPLES)
            self._fmax = float(self._f(grid).max())
        return self._fmax

    def start(self, x_rel0: float) -> None:
        """Set each pixel's reference level at the first position.

        Parameters
        ----------
        x_rel0 : float
            The robot's position relative to the pattern [m].
        """
        L = self.log_intensity(np.array([x_rel0]))[0]
        self.ref = L[self.col_of_pixel].copy()
        self._last_L = L
        self._started = True
        if self.params.mismatch > 0:  # random initial residual, as in a camera that has been running
            self.ref -= self.rng.uniform(0, 1, self.ref.shape) * self.c_off

    def advance(self, times: np.ndarray, x_rel: np.ndarray) -> int:
        """Advance over the samples of one window and count its events.

        Parameters
        ----------
        times : numpy.ndarray
            Sample times [s], increasing; the log intensity is linear between them.
        x_rel : numpy.ndarray
            The robot's position relative to the pattern at each sample [m].

        Returns
        -------
        int
            The net count N = ON - OFF events of the kernel (Theorem 1's N, noise included).

        Raises
        ------
        SimulationError
            If :meth:`start` was not called.
        ConfigError
            If the event buffer overflows or the kernel sees past the pattern.
        """
        if not self._started:
            raise SimulationError("KernelSensor.advance before start(): set the reference levels first")
        L = self.log_intensity(x_rel)
        self._last_L = L[-1]
        n_ev, net_total = _window_events(np.ascontiguousarray(L), np.asarray(times, dtype=float),
                                         self.col_of_pixel, self.ref, self.c_on, self.c_off, self.t_last,
                                         self.params.refractory, self.leak, self._ev_t, self._ev_pix,
                                         self._ev_p)
        if self.store and n_ev > self._ev_t.shape[0]:
            raise ConfigError("event buffer overflow: raise the capacity or the window rate")
        noise = self._shot_noise(times[0], times[-1])
        net_total += int(noise["p"].sum()) if len(noise) else 0
        if self.store:
            ev = np.empty(n_ev, EVENT_DTYPE)
            ev["t"] = np.round(self._ev_t[:n_ev] * 1e6).astype(np.int64)
            pix = self._ev_pix[:n_ev]
            ev["x"] = self.x0 + pix % self.kernel.nu
            ev["y"] = self.y0 + pix // self.kernel.nu
            ev["p"] = self._ev_p[:n_ev]
            if len(noise):
                ev = np.concatenate([ev, noise])
            self._chunks.append(ev[np.argsort(ev["t"], kind="stable")])
        self.total_events += n_ev + len(noise)
        return net_total

    def _shot_noise(self, t0: float, t1: float) -> np.ndarray:
        rate = self.params.shot_rate * self.ref.shape[0] * (t1 - t0)
        if rate <= 0:
            return np.empty(0, EVENT_DTYPE)
        n = self.rng.poisson(rate)
        ev = np.empty(n, EVENT_DTYPE)
        pix = self.rng.integers(0, self.ref.shape[0], n)
        ev["t"] = np.round(self.rng.uniform(t0, t1, n) * 1e6).astype(np.int64)
        ev["x"] = self.x0 + pix % self.kernel.nu
        ev["y"] = self.y0 + pix // self.kernel.nu
        ev["p"] = np.where(self.rng.random(n) < 0.5, 1, -1)
        return ev

    def residual(self) -> np.ndarray:
        """L - ref per pixel (for the exact count identity of the ideal camera).

        Returns
        -------
        numpy.ndarray
            Log intensity at the last sample minus the reference level, per pixel.
        """
        return self._last_L[self.col_of_pixel] - self.ref

    def pop_events(self) -> np.ndarray:
        """The events of the last window, removed from the stored ones (a camera's stream).

        Returns
        -------
        numpy.ndarray
            The last window's events in time order (:data:`EVENT_DTYPE`).
        """
        return self._chunks.pop() if self._chunks else np.empty(0, EVENT_DTYPE)

    def events(self) -> np.ndarray:
        """Every stored event.

        Returns
        -------
        numpy.ndarray
            The events of all windows (:data:`EVENT_DTYPE`), in time order.
        """
        if not self._chunks:
            return np.empty(0, EVENT_DTYPE)
        return np.concatenate(self._chunks)


class DvsCamera:
    """Both kernels of a setup (quadratic K1, linear K2) as one simulated camera.

    Parameters
    ----------
    setup : Setup
        Camera, patterns and kernels.
    params : DvsParams, optional
        The non-idealities (v2e's defaults).
    store_events : bool
        Keep the events (else only counts).
    """

    def __init__(self, setup: Setup, params: DvsParams | None = None, store_events: bool = True) -> None:
        self.params = params or DvsParams()
        rng = np.random.default_rng(self.params.seed)
        self.sensors = [
            KernelSensor(setup.pattern_q, setup.kernel_q, setup.camera, self.params, rng, store_events),
            KernelSensor(setup.pattern_l, setup.kernel_l, setup.camera, self.params, rng, store_events),
        ]

    def start(self, x_rel0: float) -> None:
        """Set every pixel's reference level at the first position.

        Parameters
        ----------
        x_rel0 : float
            The robot's position relative to the pattern [m].
        """
        for s in self.sensors:
            s.start(x_rel0)

    def advance(self, times: np.ndarray, x_rel: np.ndarray) -> tuple[int, int]:
        """Net counts (K1, K2) over the samples of one window.

        Parameters
        ----------
        times : numpy.ndarray
            Sample times [s].
        x_rel : numpy.ndarray
            The robot's position relative to the pattern at each sample [m].

        Returns
        -------
        tuple of int
            Net counts N_q of K1 and N_l of K2.
        """
        q, lin = self.sensors
        return q.advance(times, x_rel), lin.advance(times, x_rel)

    def pop_events(self) -> np.ndarray:
        """The last window's events of both kernels, removed from the stored ones.

        Returns
        -------
        numpy.ndarray
            K1's events then K2's (each in time order; not merged).
        """
        return np.concatenate([s.pop_events() for s in self.sensors])

    def events(self) -> np.ndarray:
        """Every stored event of both kernels.

        Returns
        -------
        numpy.ndarray
            The events in time order (:data:`EVENT_DTYPE`).
        """
        ev = np.concatenate([s.events() for s in self.sensors])
        return ev[np.argsort(ev["t"], kind="stable")]

    @property
    def total_events(self) -> int:
        """Events produced so far (stored or not)."""
        return sum(s.total_events for s in self.sensors)
