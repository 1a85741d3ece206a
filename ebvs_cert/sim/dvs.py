"""DVS event-camera model of the kernel regions looking at the monitor.

Each kernel pixel keeps its own reference log level and fires an ON (OFF)
event when its log intensity rises (falls) by its own threshold from that
reference; the reference then moves by the threshold. Between samples the log
intensity is interpolated linearly, and each event's time is the interpolated
crossing time (not rounded to the step). Non-idealities, each optional:

* per-pixel threshold mismatch: C_on, C_off ~ N(C, (mismatch C)^2), clipped to >= 0.1 C;
* refractory period: after an event the pixel waits; a crossing during the
  wait fires at its end (the level is not lost);
* shot noise: Poisson events at ``shot_rate`` per pixel (uniform pixel, random
  polarity), not moving the reference; one stream per kernel, drawn ahead in blocks and
  cut into the windows (the same events whatever the windows and whether they are stored);
* leak: the reference drifts down at ``leak_rate * C`` per second, giving ON
  events at about ``leak_rate`` per pixel;
* monitor: 8-bit quantisation and display gamma of exp(f).

Defaults follow v2e (its threshold 0.2 with sigma 0.03 is a 15 % mismatch, kept
relative here to the camera's threshold C; refractory 0.5 ms) with shot noise
0.5 Hz and leak 0.1 Hz per pixel;
:meth:`DvsParams.ideal` turns every non-ideality off.

The pixel loop is compiled C (:mod:`.kernels`), one call per window and kernel: a branch-free pass over
every pixel per sub-interval, then the pixels that cross one by one (see
:func:`.kernels.window_events`). Events come out as a numpy structured array with fields
t (us), x, y (sensor pixel), p (+1 / -1).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..events import EVENT_DTYPE
from ..exceptions import ConfigError, SimulationError
from ..setup import Camera, Kernel, Pattern, Setup
from .kernels import bind_window, column_grid, flag_buffer
from .profile_code import numeric_profile

__all__ = ["DvsParams", "KernelSensor", "DvsCamera", "load_camera_kernels"]

#: Lowest per-pixel threshold after the mismatch draw, relative to C.
MIN_THRESHOLD = 0.1
#: Samples of the pattern used to find its brightest value (monitor model).
F_MAX_SAMPLES = 4001
#: Fewest shot-noise events drawn ahead at a time.
NOISE_BLOCK = 1024
#: A window starting this much [s] before the last one ended restarts the noise stream (the
#: windows of a run meet up to rounding).
CLOCK_SLACK = 1e-9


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
        fn = numeric_profile(pattern)
        self._fn = fn
        self._f: Callable[[np.ndarray], np.ndarray] = lambda s: np.asarray(fn(s) + 0 * s, dtype=float)
        self.u_cols = kernel.column_u()
        self._u_first, self._u_last = float(self.u_cols.min()), float(self.u_cols.max())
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
        self._monitor = params.quantize_8bit or params.gamma is not None
        self.leak = params.leak_rate * C
        self.rng = rng
        self.store = bool(store_events)
        cap = capacity if store_events else 1
        self._ev_t = np.empty(cap)
        self._ev_pix = np.empty(cap, np.int64)
        self._ev_p = np.empty(cap, np.int8)
        self._flags = flag_buffer(n)  # the compiled window's per-pixel crossing flags
        self._window: Any = None  # the compiled window bound to the state (kernels.bind_window)
        # shot noise: one Poisson stream of (time, pixel, polarity), drawn ahead in blocks
        self._nz_rate = params.shot_rate * n
        self._nz_t = np.empty(0)
        self._nz_pix = np.empty(0, np.int64)
        self._nz_p = np.empty(0, np.int8)
        self._nz_pos = np.zeros(1, np.int64)
        self._nz_end = -math.inf  # the stream is drawn up to here
        self._clock = -math.inf  # end of the last window
        self._chunks: list[np.ndarray] = []
        self.total_events = 0
        self._ulo, self._uhi = pattern.u_range

    def __getstate__(self) -> dict[str, Any]:
        # the compiled window holds the arrays' addresses: a copy binds its own on first use
        state = self.__dict__.copy()
        state["_window"] = None
        return state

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
        x = np.ascontiguousarray(x_rel, dtype=float)
        return self._levels(self._grid(x)[0])

    def _grid(self, x: np.ndarray) -> tuple[np.ndarray, float, float]:
        """Each sample's kernel columns on the pattern, u - g x (len(x), nu), range-checked; min, max of g x."""
        u = np.empty((x.shape[0], self.u_cols.shape[0]))
        lo, hi = column_grid(x, self.g, self.u_cols, u)
        self._check_range(x, lo, hi)
        return u, lo, hi

    def _check_range(self, x: np.ndarray, shift_min: float, shift_max: float) -> None:
        # the smallest (largest) u is the first (last) column minus the largest (smallest) shift:
        # rounding is monotone, so this is exactly the extreme of the rounded differences
        if self._u_first - shift_max < self._ulo or self._u_last - shift_min > self._uhi:
            raise ConfigError(
                f"the kernel sees columns outside the pattern's range {self.pattern.u_range} px "
                f"(robot at x = {float(np.max(np.abs(x))):.3f} m); widen the pattern or reduce the motion"
            )

    def _levels(self, u: np.ndarray) -> np.ndarray:
        """The pattern's log intensity at columns u, through the monitor model."""
        L = self._fn(u)
        if not (isinstance(L, np.ndarray) and L.dtype == np.float64 and L.shape == u.shape):
            L = self._f(u)  # a constant or integer expression: broadcast, as floats
        if self._monitor:
            p = self.params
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
        self._window = None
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
        return self._advance_levels(np.ascontiguousarray(times, dtype=float), self.log_intensity(x_rel))

    def _advance_levels(self, times: np.ndarray, L: np.ndarray) -> int:
        """:meth:`advance` from the window's log intensities (len(times), nu)."""
        self._last_L = L[-1]
        t0, t1 = float(times[0]), float(times[-1])
        if self._nz_rate > 0 and (t0 < self._clock - CLOCK_SLACK or t0 > self._nz_end or t1 > self._nz_end):
            self._draw_noise(t0, t1)
        self._clock = t1
        w = self._window
        if w is None or not w.holds(self.ref, self.c_on, self.c_off, self.t_last):
            # the kernel bound to the state and buffers (again when one is replaced)
            self._window = bind_window(self.ref, self.c_on, self.c_off, self.t_last, float(self.params.refractory),
                                       float(self.leak), self._ev_t, self._ev_pix, self._ev_p, self.store,
                                       self._flags, self._nz_t, self._nz_pix, self._nz_p, self._nz_pos)
        n_ev, n_nz, net = self._window(L if L.flags.c_contiguous else np.ascontiguousarray(L), times)
        n = n_ev + n_nz
        if self.store:
            if n > self._ev_t.shape[0]:
                raise ConfigError("event buffer overflow: raise the capacity or the window rate")
            ev = np.empty(n, EVENT_DTYPE)
            ev["t"] = np.round(self._ev_t[:n] * 1e6).astype(np.int64)
            pix = self._ev_pix[:n]
            ev["x"] = self.x0 + pix % self.kernel.nu
            ev["y"] = self.y0 + pix // self.kernel.nu
            ev["p"] = self._ev_p[:n]
            self._chunks.append(ev[np.argsort(ev["t"], kind="stable")])
        self.total_events += n
        return net

    def _draw_noise(self, t0: float, t1: float) -> None:
        """Extend the shot-noise stream to cover [t0, t1) (restarting it at t0 after a jump).

        The stream is a Poisson process of rate shot_rate per pixel: exponential gaps, a
        uniform pixel and a fair polarity per event, drawn ahead in blocks. Restarting at t0
        (for a window that starts before the last one ended or after the stream's end) keeps
        it a Poisson process on the windows.
        """
        pos = int(self._nz_pos[0])
        if t0 < self._clock - CLOCK_SLACK or t0 > self._nz_end:
            pos = len(self._nz_t)
            self._nz_end = t0
        parts = [(self._nz_t[pos:], self._nz_pix[pos:], self._nz_p[pos:])]
        n_pix = self.ref.shape[0]
        while self._nz_end < t1:
            mean = self._nz_rate * (t1 - self._nz_end)
            m = max(NOISE_BLOCK, int(mean + 6.0 * math.sqrt(mean)) + 1)
            t = self._nz_end + np.cumsum(self.rng.exponential(1.0 / self._nz_rate, m))
            pix = self.rng.integers(0, n_pix, m)
            pol = np.where(self.rng.random(m) < 0.5, 1, -1).astype(np.int8)
            parts.append((t, pix, pol))
            self._nz_end = float(t[-1])
        self._nz_t = np.concatenate([q[0] for q in parts])
        self._nz_pix = np.concatenate([q[1] for q in parts]).astype(np.int64)
        self._nz_p = np.concatenate([q[2] for q in parts]).astype(np.int8)
        self._nz_pos[0] = 0
        self._window = None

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
        q, lin = self.sensors
        self._shared_u = q.g == lin.g and np.array_equal(q.u_cols, lin.u_cols)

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
        if not self._shared_u:
            return q.advance(times, x_rel), lin.advance(times, x_rel)
        if not (q._started and lin._started):
            raise SimulationError("DvsCamera.advance before start(): set the reference levels first")
        # both kernels see the same columns: one u for both (the same numbers as each alone)
        x = np.ascontiguousarray(x_rel, dtype=float)
        u, lo, hi = q._grid(x)
        lin._check_range(x, lo, hi)
        times = np.ascontiguousarray(times, dtype=float)
        return q._advance_levels(times, q._levels(u)), lin._advance_levels(times, lin._levels(u))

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


def load_camera_kernels(setup: Setup, params: DvsParams, times: np.ndarray, x_rel: np.ndarray) -> np.ndarray:
    """Run the camera's compiled kernels once, on a throwaway camera with its own generator.

    The first call in a process loads the compiled kernels (and, after an install, builds them,
    a fraction of a second); a loop that runs against a clock (the simulator's timing, the
    simulated camera of sim-in-the-loop) pays it here, before the clock starts. The run's own
    camera is untouched.

    Parameters
    ----------
    setup : Setup
        Patterns, kernels and camera.
    params : DvsParams
        The camera's non-idealities.
    times, x_rel : numpy.ndarray
        One window's samples: times [s] and positions relative to the pattern [m].

    Returns
    -------
    numpy.ndarray
        The throwaway camera's events of that window, in time order.
    """
    spare = DvsCamera(setup, params, store_events=True)
    spare.start(float(x_rel[0]))
    spare.advance(times, x_rel)
    ev = spare.pop_events()
    return ev[np.argsort(ev["t"], kind="stable")]

