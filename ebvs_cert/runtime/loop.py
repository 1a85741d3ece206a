"""The robot's loop: event stream in, duty cycle out, with the generated controller.

source -> per-window net counts of K1, K2 -> median filter -> alpha_q, alpha_l ->
generated C controller (ctypes, no Python per event) -> saturation -> actuator.

A watchdog commands a safe stop (u = 0, flagged in the packet and in the log,
with the reason) when no event arrives for ``no_event_timeout_us`` of sensor
time, when the event rate in a window exceeds ``storm_rate`` (a storm), or when
an estimate leaves its valid range; a non-finite command is never sent. Every
window is logged (counts, estimates, command, latency) as a CSV row that
:func:`read_run_log` and :func:`plot_run_log` read back.
"""

from __future__ import annotations

import csv
import gc
import math
import os
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..events.types import KernelBox, setup_kernels
from ..exceptions import EventFormatError
from ..model.estimator import resolve_alphas
from ..setup import Setup, paper_setup
from .actuators import FLAG_SAFE_STOP, FLAG_WATCHDOG

__all__ = ["RuntimeConfig", "StreamingCounter", "Watchdog", "RunSummary", "run",
           "read_run_log", "plot_run_log", "LOG_FIELDS"]

LOG_FIELDS = ("window", "t_end_us", "n_q", "n_l", "events", "xv_hat", "v_hat", "u", "latency_us", "flags",
              "status")


@dataclass(frozen=True)
class RuntimeConfig:
    """Options of the runtime loop (the setup gives window, kernels, gain and constants)."""

    median: int = 3
    """Median-filter length in windows (odd)."""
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
        if self.median < 1 or self.median % 2 == 0:
            raise EventFormatError(f"median length must be odd and >= 1, got {self.median}")
        if not self.u_max > 0 or not self.no_event_timeout_us > 0 or not self.storm_rate > 0:
            raise EventFormatError("u_max, no_event_timeout_us and storm_rate must be positive")
        if not self.spin_us >= 0:
            raise EventFormatError(f"spin_us must be >= 0, got {self.spin_us}")


class StreamingCounter:
    """Net counts per kernel and total events per window, emitted as windows complete.

    Memory stays bounded: only the open window is kept between chunks. The counting of a
    chunk is one compiled call (:func:`ebvs_cert.events.counting.stream_count`).
    """

    def __init__(self, kernels: Iterable[KernelBox], window_us: int, t0_us: int | None = None,
                 width: int = 1280, height: int = 720):
        from ..events.types import kernel_lut

        self.kernels = tuple(kernels)
        if window_us <= 0:
            raise EventFormatError("window must be a positive number of microseconds")
        self.W = int(window_us)
        self.t0 = t0_us
        self.k_open = 0
        self.open = np.zeros(len(self.kernels), np.int64)
        self.open_total = 0
        self.last_t: int | None = None
        self.max_gap = 0
        self.gap_start = 0
        self.before_t0 = 0
        w = max(b.x0 + b.width for b in self.kernels)
        h = max(b.y0 + b.height for b in self.kernels)
        self.lut = kernel_lut(self.kernels, max(w, width), max(h, height))
        self._info = np.zeros(7, np.int64)  # state of the fused EVT 3.0 path
        self._counts = np.zeros((64, len(self.kernels)), np.int64)
        self._totals = np.zeros(64, np.int64)

    def feed(self, ev: np.ndarray, now_us: int | None = None) -> Iterator[tuple[int, np.ndarray, int]]:
        """Windows completed by this chunk: (index, net counts per kernel, events).

        ``now_us``: the stream's current time (time words count, as in a camera's EVT 3.0
        stream); windows ending at or before it are complete even without later events.
        """
        yield from self._feed_events(ev)
        yield from self._close_until(now_us)

    def _close_until(self, now_us: int | None) -> Iterator[tuple[int, np.ndarray, int]]:
        """Emit the windows that end at or before the stream time ``now_us``."""
        if now_us is not None and self.t0 is not None:
            while self.t0 + (self.k_open + 1) * self.W <= now_us:
                yield self.k_open, self.open, self.open_total
                self.k_open += 1
                self.open = np.zeros(len(self.kernels), np.int64)
                self.open_total = 0

    def _feed_events(self, ev: np.ndarray) -> Iterator[tuple[int, np.ndarray, int]]:
        from ..events.counting import stream_count

        if not len(ev):
            return
        t = ev["t"]
        if self.t0 is None:
            self.t0 = int(t[0])
        prev = self.last_t if self.last_t is not None else int(t[0])
        gaps = np.diff(t, prepend=prev)
        i = int(np.argmax(gaps))
        self.max_gap, self.gap_start = int(gaps[i]), int(t[i - 1]) if i else prev
        self.last_t = int(t[-1])
        base = self.t0 + self.k_open * self.W
        span = max(int((int(t.max()) - base) // self.W) + 1, 1)
        counts = np.zeros((span, len(self.kernels)), np.int64)
        totals = np.zeros(span, np.int64)
        counts[0] += self.open
        totals[0] += self.open_total
        self.before_t0 += stream_count(t, ev["x"], ev["y"], ev["p"], self.lut, base, self.W, counts, totals,
                                       len(self.kernels))
        for j in range(span - 1):
            yield self.k_open + j, counts[j], int(totals[j])
        self.k_open += span - 1
        self.open, self.open_total = counts[-1].copy(), int(totals[-1])

    def feed_evt3_words(self, words: np.ndarray, st: np.ndarray) -> Iterator[tuple[int, np.ndarray, int]]:
        """Like :meth:`feed` for raw EVT 3.0 words: decoded and counted in one compiled pass."""
        from ..events.counting import _evt3_time_span, evt3_stream_count

        if not len(words):
            return
        if self.t0 is None:
            # the first event fixes t0: decode just enough of this chunk to find it (in slices,
            # so a large read never allocates 12 values per word at once)
            from ..events.io import decode_words

            st_probe = st.copy()
            bufs = None
            for i in range(0, len(words), 4096):
                ev, bufs = decode_words("evt3", words[i:i + 4096], st_probe, self.lut.shape[1],
                                        self.lut.shape[0], bufs)
                if len(ev):
                    self.t0 = int(ev["t"][0])
                    break
            else:
                st[:] = st_probe
                return
        base = self.t0 + self.k_open * self.W
        info = self._info
        info[3] = 0  # the largest gap of this chunk
        st_save, info_save = st.copy(), info.copy()
        counts, totals = self._counts, self._totals  # reused: one compiled pass per chunk
        counts[:] = 0
        totals[:] = 0
        counts[0] += self.open
        totals[0] += self.open_total
        wmax = evt3_stream_count(words, st, self.lut.shape[1], self.lut.shape[0], self.lut, base, self.W,
                                 counts, totals, len(self.kernels), info)
        if wmax < 0:  # the chunk spans more windows than the buffer: size it and count again
            st[:], info[:] = st_save, info_save
            span = max((int(_evt3_time_span(words, st)) - base) // self.W + 1, 1)
            counts = np.zeros((span, len(self.kernels)), np.int64)
            totals = np.zeros(span, np.int64)
            counts[0] += self.open
            totals[0] += self.open_total
            wmax = evt3_stream_count(words, st, self.lut.shape[1], self.lut.shape[0], self.lut, base, self.W,
                                     counts, totals, len(self.kernels), info)
        self.before_t0 = int(info[1])
        self.max_gap, self.gap_start = int(info[3]), int(info[4])
        self.last_t = int(info[2]) if info[5] else None
        for j in range(wmax):
            yield self.k_open + j, counts[j].copy(), int(totals[j])
        self.k_open += wmax
        self.open, self.open_total = counts[wmax].copy(), int(totals[wmax])
        # windows ending before the stream's time are complete even without later events
        yield from self._close_until(int(info[6]) if st[6] else None)

    def flush(self) -> tuple[int, np.ndarray, int]:
        """The last (open) window at the end of the stream."""
        return self.k_open, self.open, self.open_total


class Watchdog:
    """Reasons for a safe stop, or None."""

    def __init__(self, cfg: RuntimeConfig, window_us: int):
        self.cfg, self.W = cfg, window_us

    def check(self, max_gap_us: int, events: int, xv_hat: float, v_hat: float) -> str | None:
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


@dataclass
class RunSummary:
    windows: int = 0
    events: int = 0
    stopped: bool = False
    reason: str = "end of stream"
    latency_us: list[float] = field(default_factory=list)
    wall_seconds: float = 0.0
    log: str | None = None

    def to_dict(self) -> dict[str, Any]:
        lat = np.asarray(self.latency_us) if self.latency_us else np.zeros(1)
        return {"windows": self.windows, "events": self.events, "safe_stop": self.stopped,
                "reason": self.reason, "latency_us_p50": float(np.percentile(lat, 50)),
                "latency_us_p99": float(np.percentile(lat, 99)), "latency_us_max": float(lat.max()),
                "wall_seconds": self.wall_seconds, "log": self.log}


def _median(values: list[int]) -> float:
    """Median of the few (odd) values of the filter: no numpy call on the hot path."""
    return float(sorted(values)[len(values) // 2])


def run(source: Iterable[np.ndarray], actuator, setup: Setup | None = None, cfg: RuntimeConfig | None = None,
        log_path: str | os.PathLike | None = None, law=None, on_window=None) -> RunSummary:
    """Run the loop over an iterable of event chunks until it ends or the watchdog stops it.

    The latency of a window is measured from the moment its last bytes were read by the source
    (``source.last_read_ns`` where the source records it, else the chunk's arrival) to the
    command given to the actuator.
    """
    from ..codegen import load

    setup = setup or paper_setup()
    cfg = cfg or RuntimeConfig()
    law = law or load(setup)
    W = int(round(setup.control.dt * 1e6))
    counter = StreamingCounter(setup_kernels(setup), W, width=setup.camera.width, height=setup.camera.height)
    dog = Watchdog(cfg, W)
    aq, al = resolve_alphas(setup, cfg.alpha_q, cfg.alpha_l)
    hq: list[int] = []
    hl: list[int] = []
    summary = RunSummary(log=None if log_path is None else os.fspath(log_path))
    fh = open(log_path, "w", newline="") if log_path else None
    writer = csv.writer(fh) if fh else None
    if writer:
        writer.writerow(LOG_FIELDS)
    t_first: int | None = None
    ref_ns = [time.perf_counter_ns()]

    def emit(k: int, net: np.ndarray, events: int, gap: int) -> bool:
        # latency from the moment the bytes that completed this window were read (decoding and
        # counting included) to the command handed to the actuator
        t_start = ref_ns[0]
        hq.append(int(net[0]))
        hl.append(int(net[1]))
        if len(hq) > cfg.median:
            hq.pop(0)
            hl.pop(0)
        xv_hat = aq * _median(hq)
        v_hat = al * _median(hl)
        t_end = counter.t0 + (k + 1) * W
        reason = dog.check(gap, events, xv_hat, v_hat)
        flags = 0
        u = 0.0
        if reason is None:
            u = float(law((t_end - counter.t0) * 1e-6, xv_hat, v_hat))
            if not math.isfinite(u):
                reason = f"controller returned {u}"
                u = 0.0
            else:
                u = min(max(u, -cfg.u_max), cfg.u_max)
        if reason is not None:
            flags = FLAG_SAFE_STOP | FLAG_WATCHDOG
        actuator.send(k, t_end, u, flags)
        lat = (time.perf_counter_ns() - t_start) / 1e3
        summary.latency_us.append(lat)
        summary.windows += 1
        if writer:
            writer.writerow([k, t_end, int(net[0]), int(net[1]), events, f"{xv_hat:.9g}", f"{v_hat:.9g}",
                             f"{u:.9g}", f"{lat:.2f}", flags, reason or "ok"])
        if on_window:
            on_window(k, t_end, u, flags)
        if reason is not None:
            summary.stopped, summary.reason = True, reason
            return False
        return True

    gc_was = gc.isenabled()
    if cfg.gc_off:
        gc.collect()  # before the clock starts: a collection takes tens of ms
        gc.disable()
    wall0 = time.perf_counter()
    try:
        # RAW EVT 3.0 (files and the UDP stream): decode and count in one compiled pass
        fused = getattr(source, "format", None) == "evt3" and hasattr(source, "word_chunks")
        st = np.zeros(8, np.int64)
        for chunk in (source.word_chunks() if fused else source):
            ref_ns[0] = getattr(source, "last_read_ns", None) or time.perf_counter_ns()
            if fused:
                seen = int(counter._info[0])
                windows = list(counter.feed_evt3_words(chunk, st))
                summary.events += int(counter._info[0]) - seen
            else:
                if not len(chunk) and getattr(source, "time_us", None) is None:
                    continue
                summary.events += len(chunk)
                windows = list(counter.feed(chunk, getattr(source, "time_us", None)))
            if counter.t0 is None:
                continue
            if t_first is None:
                t_first = counter.t0
            gap = counter.max_gap
            if gap > cfg.no_event_timeout_us:
                # a replay sees the silence only when events resume: stop at the window where a
                # loop running in real time would have noticed it (last event + timeout)
                k_stop = (counter.gap_start + cfg.no_event_timeout_us - counter.t0) // W
                windows = [w for w in windows if w[0] <= k_stop] or windows[:1]
            for i, (k, net, events) in enumerate(windows):
                last = i == len(windows) - 1
                if not emit(k, net, events, gap if last and gap > cfg.no_event_timeout_us else 0):
                    return summary
            if cfg.realtime and counter.last_t is not None:
                # pace a replay: read the next bytes when the camera would have sent them
                _pace_until(wall0 + (counter.last_t - t_first) * 1e-6, cfg.spin_us * 1e-6)
        if getattr(source, "live", False):
            # a live stream that ends has gone silent: stop the car, with the reason
            timeout = getattr(source, "idle_timeout", cfg.no_event_timeout_us * 1e-6)
            reason = f"no events for {timeout * 1e3:.0f} ms: the camera stream went silent"
            actuator.send(counter.k_open, (counter.t0 or 0) + (counter.k_open + 1) * W, 0.0,
                          FLAG_SAFE_STOP | FLAG_WATCHDOG)
            if writer:
                writer.writerow([counter.k_open, (counter.t0 or 0) + (counter.k_open + 1) * W, 0, 0, 0, "nan",
                                 "nan", "0", "0", FLAG_SAFE_STOP | FLAG_WATCHDOG, reason])
            summary.stopped, summary.reason = True, reason
            return summary
        k, net, events = counter.flush()
        if counter.t0 is not None:
            emit(k, net, events, 0)
    finally:
        summary.wall_seconds = time.perf_counter() - wall0
        if gc_was:
            gc.enable()
        if fh:
            fh.close()
    return summary


def _pace_until(deadline: float, spin: float) -> None:
    """Wait until ``deadline`` (perf_counter seconds): sleep, then spin the last ``spin`` s."""
    ahead = deadline - time.perf_counter()
    if ahead > spin:
        time.sleep(ahead - spin)
    while time.perf_counter() < deadline:
        pass


def read_run_log(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """The per-window log as columns."""
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        return {k: np.empty(0) for k in LOG_FIELDS}
    out = {k: np.array([r[k] for r in rows]) for k in LOG_FIELDS}
    for k in LOG_FIELDS[:-1]:
        out[k] = out[k].astype(float)
    return out


def plot_run_log(path: str | os.PathLike, out: str | None = None):
    """Counts, estimates, command and latency of a run log."""
    import matplotlib.pyplot as plt

    log = read_run_log(path)
    t = (log["t_end_us"] - (log["t_end_us"][0] if len(log["t_end_us"]) else 0)) * 1e-6
    fig, ax = plt.subplots(3, 1, figsize=(10, 7), sharex=True, constrained_layout=True)
    ax[0].plot(t, log["n_q"], lw=0.8, label="K1 net count")
    ax[0].plot(t, log["n_l"], lw=0.8, label="K2 net count")
    ax[0].legend(fontsize=8)
    ax[1].plot(t, log["xv_hat"], lw=0.8, label="xv_hat")
    ax[1].plot(t, log["v_hat"], lw=0.8, label="v_hat")
    ax[1].plot(t, log["u"], lw=0.8, label="u")
    stops = log["flags"] > 0
    if stops.any():
        ax[1].axvline(t[stops][0], color="r", ls="--", label="safe stop")
    ax[1].legend(fontsize=8)
    ax[2].plot(t, log["latency_us"], lw=0.8)
    ax[2].set(xlabel="t [s]", ylabel="window-to-command latency [us]")
    if out:
        fig.savefig(out, dpi=110)
    return fig
