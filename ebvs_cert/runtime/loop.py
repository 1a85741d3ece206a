"""The robot's loop: event stream in, duty cycle out, with the generated controller.

source -> per-window net counts of K1, K2 (:class:`~ebvs_cert.runtime.streaming.StreamingCounter`)
-> median filter -> alpha_q, alpha_l (Theorem 1) -> generated C controller (ctypes, no Python
per event) -> saturation -> actuator.

A watchdog commands a safe stop (u = 0, flagged in the packet and in the log,
with the reason) when no event arrives for ``no_event_timeout_us`` of sensor
time, when the event rate in a window exceeds ``storm_rate`` (a storm), or when
an estimate leaves its valid range; a non-finite command is never sent. Every
window is logged (counts, estimates, command, latency) as a CSV row that
:func:`~ebvs_cert.runtime.log.read_run_log` and :func:`~ebvs_cert.runtime.log.plot_run_log`
read back.
"""

from __future__ import annotations

import gc
import math
import os
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..codegen import load
from ..events import EVENT_DTYPE, encode_evt3, setup_kernels
from ..exceptions import ConfigError
from ..model.alphas import resolve_alphas
from ..setup import Setup, paper_setup
from .actuators import FLAG_SAFE_STOP, FLAG_WATCHDOG
from .log import open_run_log
from .protocols import Actuator, WordSource
from .streaming import StreamingCounter

__all__ = ["RuntimeConfig", "Watchdog", "RunSummary", "run", "warm_up"]

#: The silence [windows] in :func:`warm_up`'s stream: longer than the counter's buffer.
WARM_UP_GAP = 1000

#: A control law: (t [s], xv_hat [m^2/s], v_hat [m/s]) -> duty u.
Law = Callable[[float, float, float], float]


@dataclass(frozen=True)
class RuntimeConfig:
    """Options of the runtime loop (the setup gives window, kernels, gain and constants)."""

    median: int | None = None
    """Median-filter length in windows (odd); None: ``setup.control.median``."""
    u_max: float = 1.0
    """Duty saturation |u| <= u_max."""
    no_event_timeout_us: int = 200_000
    """Safe stop when no event arrives for this long [us of sensor time]."""
    storm_rate: float = 5e7
    """Safe stop when a window's event rate exceeds this [events/s]."""
    xv_max: float = 1.0
    """Valid range |xv_hat| <= xv_max [m^2/s]."""
    v_max: float = 3.0
    """Valid range |v_hat| <= v_max [m/s]."""
    realtime: bool = False
    """Pace a replay to the recording's own time."""
    spin_us: float = 500.0
    """Pacing sleeps until this long before the next read, then spins: a core woken from
    sleep runs the next window several times slower (cold caches, clock ramp)."""
    gc_off: bool = True
    """Keep Python's cyclic garbage collector off during the loop (no collection pauses in
    the latency tail); it runs once before and again after."""
    alpha_q: float | None = None
    """K1 constant; None: the setup's calibrated value, else Theorem 1's 1 / (C_q dt)."""
    alpha_l: float | None = None
    """K2 constant; None: the setup's calibrated value, else Theorem 1's 1 / (C_l dt)."""

    def __post_init__(self) -> None:
        if self.median is not None and (self.median < 1 or self.median % 2 == 0):
            raise ConfigError(f"median length must be odd and >= 1, got {self.median}")
        if not self.u_max > 0 or not self.no_event_timeout_us > 0 or not self.storm_rate > 0:
            raise ConfigError("u_max, no_event_timeout_us and storm_rate must be positive")
        if not self.spin_us >= 0:
            raise ConfigError(f"spin_us must be >= 0, got {self.spin_us}")


class Watchdog:
    """Reasons for a safe stop, or None.

    Parameters
    ----------
    cfg : RuntimeConfig
        Its limits: silence, event storm, valid ranges of the estimates.
    window_us : int
        Window length [us] (turns a window's events into a rate).
    """

    def __init__(self, cfg: RuntimeConfig, window_us: int) -> None:
        self.cfg, self.W = cfg, window_us

    def check(self, max_gap_us: int, events: int, xv_hat: float, v_hat: float) -> str | None:
        """Why the car must stop after this window, or None.

        Parameters
        ----------
        max_gap_us : int
            Longest time without an event up to the window's end [us].
        events : int
            Events in the window.
        xv_hat, v_hat : float
            The window's estimates of x xdot [m^2/s] and xdot [m/s].

        Returns
        -------
        str or None
            The reason (one line), or None when the window is fine.
        """
        c = self.cfg
        if max_gap_us > c.no_event_timeout_us:
            return f"no events for {max_gap_us / 1e3:.1f} ms (limit {c.no_event_timeout_us / 1e3:.1f} ms)"
        rate = events / (self.W * 1e-6)
        if rate > c.storm_rate:
            return f"event storm: {rate:.3g} events/s in one window (limit {c.storm_rate:.3g})"
        if not (math.isfinite(xv_hat) and math.isfinite(v_hat)):
            return "non-finite estimate"
        if abs(xv_hat) > c.xv_max:
            return f"|xv_hat| = {abs(xv_hat):.3g} outside its valid range {c.xv_max}"
        if abs(v_hat) > c.v_max:
            return f"|v_hat| = {abs(v_hat):.3g} outside its valid range {c.v_max}"
        return None


@dataclass(frozen=True)
class RunSummary:
    """What a run did: windows, events, why it ended, latency, wall time."""

    windows: int = 0
    """Windows commanded."""
    events: int = 0
    """Events read from the source."""
    stopped: bool = False
    """The watchdog stopped the car (a safe stop)."""
    reason: str = "end of stream"
    """Why the run ended."""
    latency_us: tuple[float, ...] = ()
    """Per window: from the read of the bytes that completed it to the command [us]."""
    wall_seconds: float = 0.0
    """Wall-clock time of the loop [s]."""
    log: str | None = None
    """The per-window CSV log, if one was written."""

    def to_dict(self) -> dict[str, Any]:
        """The summary as plain values (the CLI prints it as JSON).

        Returns
        -------
        dict
            windows, events, safe_stop, reason, latency_us_p50 / _p99 / _max, wall_seconds, log.
        """
        lat = np.asarray(self.latency_us) if self.latency_us else np.zeros(1)
        return {"windows": self.windows, "events": self.events, "safe_stop": self.stopped,
                "reason": self.reason, "latency_us_p50": float(np.percentile(lat, 50)),
                "latency_us_p99": float(np.percentile(lat, 99)), "latency_us_max": float(lat.max()),
                "wall_seconds": self.wall_seconds, "log": self.log}


@dataclass
class _Tally:
    """The counters of a running loop (frozen into a :class:`RunSummary` at its end)."""

    windows: int = 0
    events: int = 0
    stopped: bool = False
    reason: str = "end of stream"
    latency_us: list[float] = field(default_factory=list)


def _median(values: list[int]) -> float:
    """Median of the few (odd) values of the filter: no numpy call on the hot path."""
    return float(sorted(values)[len(values) // 2])


def warm_up(setup: Setup, law: Law, fused: bool) -> float:
    """Load every compiled kernel the loop calls, on a throwaway counter, before a stream starts.

    numba's first call in a process costs about a second (its registries and the cached
    kernels' code): spent on the first chunk of a live stream, the car would run uncontrolled
    meanwhile and the camera's datagrams would queue behind it (seen: the simulated loop lost
    its orbit when nothing had warmed the kernels before). Two events two windows apart, then
    one after a silence of :data:`WARM_UP_GAP` windows (a chunk that spans more windows than
    the counter's buffer takes a second kernel), counted by the same path as the stream (fused
    EVT 3.0 words or decoded events), and one call of the law.

    Parameters
    ----------
    setup : Setup
        Window, kernels and sensor.
    law : callable
        (t, xv_hat, v_hat) -> u.
    fused : bool
        Warm the fused EVT 3.0 path (a :class:`~ebvs_cert.runtime.protocols.WordSource` of
        EVT 3.0 words), else the path of decoded events.

    Returns
    -------
    float
        The seconds it took.
    """
    t0 = time.perf_counter()
    W = int(round(setup.control.dt * 1e6))
    counter = StreamingCounter(setup_kernels(setup), W, width=setup.camera.width, height=setup.camera.height)
    ev = np.zeros(3, EVENT_DTYPE)
    ev["x"], ev["y"], ev["p"] = setup.camera.width // 2, setup.camera.height // 2, 1
    ev["t"] = (0, 2 * W, WARM_UP_GAP * W)
    if fused:
        words, st = encode_evt3(ev), np.zeros(8, np.int64)
        cut = len(encode_evt3(ev[:2]))
        list(counter.feed_evt3_words(words[:cut], st))
        list(counter.feed_evt3_words(words[cut:], st))
    else:
        list(counter.feed(ev[:2]))
        list(counter.feed(ev[2:]))
    counter.flush()
    law(0.0, 0.0, 0.0)
    return time.perf_counter() - t0


def run(source: Iterable[np.ndarray], actuator: Actuator, setup: Setup | None = None,
        cfg: RuntimeConfig | None = None, log_path: str | os.PathLike | None = None, law: Law | None = None,
        on_window: Callable[[int, int, float, int], Any] | None = None) -> RunSummary:
    """Run the loop over an iterable of event chunks until it ends or the watchdog stops it.

    Each window's net counts give the estimates xv_hat = alpha_q median(N_q), v_hat =
    alpha_l median(N_l) (Theorem 1) and law (8); the law gives u, saturated to ``cfg.u_max``.
    The latency of a window is measured from the moment its last bytes were read by the
    source (``source.last_read_ns`` where the source records it, else the chunk's arrival)
    to the command given to the actuator.

    Parameters
    ----------
    source : iterable of numpy.ndarray
        Event chunks (a :class:`~ebvs_cert.runtime.protocols.Source`); a
        :class:`~ebvs_cert.runtime.protocols.WordSource` of EVT 3.0 words is decoded and
        counted fused.
    actuator : Actuator
        Receives one command per window.
    setup : Setup, optional
        Window, kernels, gain and constants; the paper's setup by default.
    cfg : RuntimeConfig, optional
        Filter, saturation, watchdog limits and pacing.
    log_path : str or os.PathLike, optional
        Write the per-window CSV log (:data:`~ebvs_cert.runtime.log.LOG_FIELDS`) here.
    law : callable, optional
        (t, xv_hat, v_hat) -> u; the setup's compiled C controller by default.
    on_window : callable, optional
        Called after each command with (window, t_end_us, u, flags).

    Returns
    -------
    RunSummary
        Windows, events, the reason the run ended, latencies and wall time.
    """
    setup = setup or paper_setup()
    cfg = cfg or RuntimeConfig()
    law = law or load(setup)
    W = int(round(setup.control.dt * 1e6))
    counter = StreamingCounter(setup_kernels(setup), W, width=setup.camera.width, height=setup.camera.height)
    dog = Watchdog(cfg, W)
    aq, al = resolve_alphas(setup, cfg.alpha_q, cfg.alpha_l)
    m = setup.control.median if cfg.median is None else cfg.median
    hq: list[int] = []
    hl: list[int] = []
    tally = _Tally()
    fh, writer = open_run_log(log_path) if log_path else (None, None)
    t_origin = 0  # the stream's t0, fixed by its first event
    ref_ns = [time.perf_counter_ns()]

    def emit(k: int, net: np.ndarray, events: int, gap: int) -> bool:
        # latency from the moment the bytes that completed this window were read (decoding and
        # counting included) to the command handed to the actuator
        t_start = ref_ns[0]
        hq.append(int(net[0]))
        hl.append(int(net[1]))
        if len(hq) > m:
            hq.pop(0)
            hl.pop(0)
        xv_hat = aq * _median(hq)
        v_hat = al * _median(hl)
        t_end = t_origin + (k + 1) * W
        reason = dog.check(gap, events, xv_hat, v_hat)
        flags = 0
        u = 0.0
        if reason is None:
            u = float(law((t_end - t_origin) * 1e-6, xv_hat, v_hat))
            if not math.isfinite(u):
                reason = f"controller returned {u}"
                u = 0.0
            else:
                u = min(max(u, -cfg.u_max), cfg.u_max)
        if reason is not None:
            flags = FLAG_SAFE_STOP | FLAG_WATCHDOG
        actuator.send(k, t_end, u, flags)
        lat = (time.perf_counter_ns() - t_start) / 1e3
        tally.latency_us.append(lat)
        tally.windows += 1
        if writer:
            writer.writerow([k, t_end, int(net[0]), int(net[1]), events, f"{xv_hat:.9g}", f"{v_hat:.9g}",
                             f"{u:.9g}", f"{lat:.2f}", flags, reason or "ok"])
        if on_window:
            on_window(k, t_end, u, flags)
        if reason is not None:
            tally.stopped, tally.reason = True, reason
            return False
        return True

    def stream() -> None:
        nonlocal t_origin
        started = False
        # RAW EVT 3.0 (files and the UDP stream): decode and count in one compiled pass
        chunks: Iterable[np.ndarray] = source
        fused = isinstance(source, WordSource) and source.format == "evt3"
        if fused and isinstance(source, WordSource):
            chunks = source.word_chunks()
        st = np.zeros(8, np.int64)
        for chunk in chunks:
            ref_ns[0] = getattr(source, "last_read_ns", None) or time.perf_counter_ns()
            if fused:
                seen = counter.events_decoded
                windows = list(counter.feed_evt3_words(chunk, st))
                tally.events += counter.events_decoded - seen
            else:
                if not len(chunk) and getattr(source, "time_us", None) is None:
                    continue
                tally.events += len(chunk)
                windows = list(counter.feed(chunk, getattr(source, "time_us", None)))
            if counter.t0 is None:
                continue
            if not started:
                t_origin, started = counter.t0, True
            gap = counter.max_gap
            if gap > cfg.no_event_timeout_us:
                # a replay sees the silence only when events resume: stop at the window where a
                # loop running in real time would have noticed it (last event + timeout)
                k_stop = (counter.gap_start + cfg.no_event_timeout_us - t_origin) // W
                windows = [w for w in windows if w[0] <= k_stop] or windows[:1]
            for i, (k, net, events) in enumerate(windows):
                last = i == len(windows) - 1
                if not emit(k, net, events, gap if last and gap > cfg.no_event_timeout_us else 0):
                    return
            if cfg.realtime and counter.last_t is not None:
                # pace a replay: read the next bytes when the camera would have sent them
                _pace_until(wall0 + (counter.last_t - t_origin) * 1e-6, cfg.spin_us * 1e-6)
        if getattr(source, "live", False):
            # a live stream that ends has gone silent: stop the car, with the reason
            timeout = getattr(source, "idle_timeout", cfg.no_event_timeout_us * 1e-6)
            reason = f"no events for {timeout * 1e3:.0f} ms: the camera stream went silent"
            t_end = (counter.t0 or 0) + (counter.k_open + 1) * W
            actuator.send(counter.k_open, t_end, 0.0, FLAG_SAFE_STOP | FLAG_WATCHDOG)
            if writer:
                writer.writerow([counter.k_open, t_end, 0, 0, 0, "nan", "nan", "0", "0",
                                 FLAG_SAFE_STOP | FLAG_WATCHDOG, reason])
            tally.stopped, tally.reason = True, reason
            return
        k, net, events = counter.flush()
        if counter.t0 is not None:
            emit(k, net, events, 0)

    warm_up(setup, law, isinstance(source, WordSource) and source.format == "evt3")
    gc_was = gc.isenabled()
    if cfg.gc_off:
        gc.collect()  # before the clock starts: a collection takes tens of ms
        gc.disable()
    wall0 = time.perf_counter()
    try:
        stream()
    finally:
        wall = time.perf_counter() - wall0
        if gc_was:
            gc.enable()
        if fh:
            fh.close()
    return RunSummary(windows=tally.windows, events=tally.events, stopped=tally.stopped, reason=tally.reason,
                      latency_us=tuple(tally.latency_us), wall_seconds=wall,
                      log=None if log_path is None else os.fspath(log_path))


def _pace_until(deadline: float, spin: float) -> None:
    """Wait until ``deadline`` (perf_counter seconds): sleep, then spin the last ``spin`` s."""
    ahead = deadline - time.perf_counter()
    if ahead > spin:
        time.sleep(ahead - spin)
    while time.perf_counter() < deadline:
        pass
