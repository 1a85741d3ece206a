"""Per-window net event counts (ON minus OFF) inside pixel kernels: the runtime's hot path.

Windows are [t0 + k W, t0 + (k + 1) W) with t0 the first event's timestamp unless given.
For RAW files the decoding is fused with the counting (numba): no event array is built at
all (:mod:`~ebvs_cert.events.fused`, :mod:`~ebvs_cert.events.parallel` for EVT 3.0, two
threads where the machine has two cores; :func:`~ebvs_cert.events.evt2.evt2_count` for EVT
2.0). From decoded arrays a compiled loop counts, and a pure numpy route (masks and
bincount) gives identical results where numba is absent or for checking.

Kernels are sensor pixel boxes (x0, y0, width, height); they may overlap (up to 8), an event
then counts in each. These counts are the measurements ``N_1``, ``N_2`` of the estimator
(the paper's kernel sums, eq. (5)).

Examples
--------
>>> import numpy as np
>>> from ebvs_cert.events.types import EVENT_DTYPE
>>> ev = np.zeros(4, EVENT_DTYPE)
>>> ev["t"], ev["x"], ev["y"], ev["p"] = [0, 10, 1200, 1300], [1, 1, 1, 9], 1, [1, 1, -1, 1]
>>> net, t0 = count_arrays_numpy(ev, [KernelBox(0, 0, 4, 4)], 1000)
>>> net[:, 0].tolist(), t0
([2, -1], 0)
"""

from __future__ import annotations

import csv
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numba
import numpy as np

from ..exceptions import EventFormatError
from .evt2 import N_STATE2, evt2_count
from .parallel import FusedCounts, run_fused_evt3
from .readers import RawReader, open_events
from .types import EVENT_DTYPE, KernelBox, kernel_lut
from .windows import (
    CS_BEFORE,
    CS_HAVE_T0,
    CS_IN,
    CS_OVERFLOW,
    CS_T0,
    CS_WMAX,
    add_bits,
    count_state,
    grow,
)

__all__ = ["CountResult", "count_file", "count_arrays", "count_arrays_numpy", "FUSED_FORMATS"]

#: RAW formats counted by a fused decode + count pass.
FUSED_FORMATS = ("evt3", "evt2")


@dataclass(frozen=True)
class CountResult:
    """Net counts per window (rows) and kernel (columns) of an event file.

    Attributes
    ----------
    window_us : int
        Window [us].
    t0_us : int or None
        Start of window 0 [us] (None: no event).
    kernels : tuple of KernelBox
        The kernels (columns of ``net``).
    net : numpy.ndarray
        int64 (windows, kernels) ON minus OFF counts, up to the last window with an event in
        a kernel.
    events : int
        Valid events read.
    in_kernels : int
        Events in some kernel (at or after t0).
    before_t0 : int
        Events before t0 (not counted).
    corrupt : int
        Corrupt words and invalid events skipped.
    warnings : tuple of str
        A truncated or corrupt recording, in words (empty for a clean file).
    """

    window_us: int
    t0_us: int | None
    kernels: tuple[KernelBox, ...]
    net: np.ndarray
    events: int
    in_kernels: int
    before_t0: int
    corrupt: int
    warnings: tuple[str, ...] = field(default=())

    def to_dict(self) -> dict[str, Any]:
        """The result as JSON-ready values.

        Returns
        -------
        dict
            window_us, t0_us, kernels, net, events, events_in_kernels, events_before_t0,
            corrupt_words, warnings.
        """
        return {
            "window_us": self.window_us,
            "t0_us": self.t0_us,
            "kernels": [[k.x0, k.y0, k.width, k.height] for k in self.kernels],
            "net": self.net.tolist(),
            "events": self.events,
            "events_in_kernels": self.in_kernels,
            "events_before_t0": self.before_t0,
            "corrupt_words": self.corrupt,
            "warnings": list(self.warnings),
        }

    def write_csv(self, path: str | os.PathLike[str]) -> None:
        """Write the counts as CSV: window, t_start_us, one column per kernel.

        Parameters
        ----------
        path : str or os.PathLike
            Output file.
        """
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["window", "t_start_us"] + [f"kernel{k}" for k in range(len(self.kernels))])
            for i, row in enumerate(self.net):
                w.writerow([i, (self.t0_us or 0) + i * self.window_us, *row.tolist()])


@numba.njit(cache=True)
def _arrays_count(t, x, y, p, lut, W, counts, cs, nk):
    """Counting of decoded events; the window index follows the (sorted) time by boundary steps."""
    t0, have_t0, wmax, inside, before = cs[CS_T0], cs[CS_HAVE_T0], cs[CS_WMAX], cs[CS_IN], cs[CS_BEFORE]
    cap = counts.shape[0]
    win = 0
    t_next = -1
    done = t.shape[0]
    for i in range(t.shape[0]):
        ti = t[i]
        if not have_t0:
            t0, have_t0 = ti, 1
        if ti < t0:
            before += 1
            continue
        m = lut[y[i], x[i]]
        if m == 0:
            continue
        if ti >= t_next or ti < t_next - W:  # left the current window: recompute
            win = (ti - t0) // W
            t_next = t0 + (win + 1) * W
        if win >= cap:
            cs[CS_OVERFLOW] = 1
            done = i
            break
        add_bits(counts, win, m, 1 if p[i] > 0 else -1, nk)
        inside += 1
        if win > wmax:
            wmax = win
    cs[CS_T0], cs[CS_HAVE_T0], cs[CS_WMAX], cs[CS_IN], cs[CS_BEFORE] = t0, have_t0, wmax, inside, before
    return done


def count_arrays(t: np.ndarray, x: np.ndarray, y: np.ndarray, p: np.ndarray, lut: np.ndarray, window_us: int,
                 t0_us: int | None = None, state: np.ndarray | None = None,
                 counts: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Compiled counting of decoded events, chunk after chunk.

    Parameters
    ----------
    t, x, y, p : numpy.ndarray
        Event times [us] (sorted), pixels, polarities (> 0 ON); any integer type, strided
        views of a structured array included (not copied).
    lut : numpy.ndarray
        (height, width) kernel bit masks (:func:`~ebvs_cert.events.types.kernel_lut`).
    window_us : int
        Window [us].
    t0_us : int, optional
        Start of window 0 [us]; default the first event's time.
    state, counts : numpy.ndarray, optional
        Returned by the previous call, to continue on the next chunk.

    Returns
    -------
    counts : numpy.ndarray
        int64 (rows, kernels) counts; rows beyond ``state[CS_WMAX]`` are zero.
    state : numpy.ndarray
        Counting state (:mod:`~ebvs_cert.events.windows`).
    """
    nk = int(np.max([int(v).bit_length() for v in np.unique(lut)]))
    cs = state if state is not None else count_state(t0_us)
    counts = counts if counts is not None else np.zeros((1024, max(nk, 1)), np.int64)
    start = 0
    while start < len(t):
        cs[CS_OVERFLOW] = 0
        done = _arrays_count(t[start:], x[start:], y[start:], p[start:], lut, window_us, counts, cs,
                             counts.shape[1])
        if cs[CS_OVERFLOW]:
            counts = grow(counts, counts.shape[0] * 2)
            start += done  # the event that overflowed is re-counted after growing
        else:
            break
    cs[CS_OVERFLOW] = 0
    return counts, cs


def count_arrays_numpy(events: np.ndarray, kernels: Sequence[KernelBox], window_us: int,
                       t0_us: int | None = None) -> tuple[np.ndarray, int | None]:
    """Reference route: masks and bincount (the numpy baseline of the benchmarks).

    Rows run up to the last window holding an event of some kernel, as in the compiled route.

    Parameters
    ----------
    events : numpy.ndarray
        Time-sorted events (fields t [us], x, y, p).
    kernels : sequence of KernelBox
        The kernels.
    window_us : int
        Window [us].
    t0_us : int, optional
        Start of window 0 [us]; default the first event's time.

    Returns
    -------
    net : numpy.ndarray
        int64 (windows, kernels) ON minus OFF counts.
    t0_us : int or None
        Start of window 0 used.
    """
    if len(events) == 0:
        return np.zeros((0, len(kernels)), np.int64), t0_us
    t0 = int(events["t"][0]) if t0_us is None else int(t0_us)
    ev = events[events["t"] >= t0]
    w = (ev["t"] - t0) // window_us
    s = ev["p"].astype(np.int64)
    masks = [(ev["x"] >= b.x0) & (ev["x"] < b.x0 + b.width) & (ev["y"] >= b.y0) & (ev["y"] < b.y0 + b.height)
             for b in kernels]
    union = np.logical_or.reduce(masks)
    n = int(w[union].max()) + 1 if union.any() else 0
    out = np.zeros((n, len(kernels)), np.int64)
    for k, m in enumerate(masks):
        out[:, k] = np.bincount(w[m], weights=s[m], minlength=n)[:n].astype(np.int64)
    return out, t0


def _run_fused_evt2(reader: RawReader, lut: np.ndarray, window_us: int, t0_us: int | None, nk: int) -> FusedCounts:
    st = np.zeros(N_STATE2, np.int64)
    cs = count_state(t0_us)
    counts = np.zeros((1024, nk), np.int64)
    events = 0
    for words in reader.word_chunks():
        while True:
            st_save, cs_save, counts_save = st.copy(), cs.copy(), counts.copy()
            n = evt2_count(words, st, reader.width, reader.height, lut, window_us, counts, cs, nk)
            if not cs[CS_OVERFLOW]:
                events += n
                break
            # a window beyond the array: grow and re-run this chunk from its saved state
            st, cs = st_save, cs_save
            counts = grow(counts_save, counts_save.shape[0] * 2)
    reader.stats.corrupt = int(st[-1])
    reader.stats.events = events
    return FusedCounts(counts[: cs[CS_WMAX] + 1], int(cs[CS_T0]) if cs[CS_HAVE_T0] else None, events,
                       int(cs[CS_IN]), int(cs[CS_BEFORE]))


def count_file(path: str | os.PathLike[str], kernels: Iterable[KernelBox], window_us: int,
               t0_us: int | None = None, method: str = "fused", chunk_bytes: int = 1 << 20,
               threads: int | None = None) -> CountResult:
    """Net counts per window of an event file.

    Parameters
    ----------
    path : str or os.PathLike
        The event file (any format :func:`~ebvs_cert.events.readers.open_events` reads).
    kernels : iterable of KernelBox
        The kernels (at most 8; they may overlap).
    window_us : int
        Window [us], positive.
    t0_us : int, optional
        Start of window 0 [us]; default the first event's time.
    method : str
        "fused" (decode and count in one compiled pass, RAW EVT 3.0 / 2.0; other formats as
        "compiled"), "compiled" (decode, then the compiled counter) or "numpy" (decode, then
        masks and bincount).
    chunk_bytes : int
        Bytes read at a time.
    threads : int, optional
        The fused EVT 3.0 pass splits the file between two threads (default: two where the
        machine has them); the results do not depend on it.

    Returns
    -------
    CountResult
        Counts, tallies and warnings (a truncated file, corrupt words).
    """
    kernels = tuple(kernels)
    if not isinstance(window_us, (int, np.integer)) or window_us <= 0:
        raise EventFormatError(f"window must be a positive number of microseconds, got {window_us!r}")
    if method not in ("fused", "compiled", "numpy"):
        raise EventFormatError(f"unknown counting method {method!r}")
    reader = open_events(path, chunk_bytes=chunk_bytes)
    if reader.width is None or reader.height is None:
        raise EventFormatError(f"{path}: sensor size unknown; needed to place the kernels")
    lut = kernel_lut(kernels, reader.width, reader.height)
    nk = len(kernels)
    W = int(window_us)

    def result(net: np.ndarray, t0: int | None, events: int, inside: int, before: int) -> CountResult:
        return CountResult(W, t0, kernels, net, events, inside, before, reader.stats.corrupt,
                           reader.stats.warnings())

    if method == "fused" and isinstance(reader, RawReader) and reader.format in FUSED_FORMATS:
        if reader.format == "evt3":
            threads = min(2, os.cpu_count() or 1) if threads is None else int(threads)
            fc = run_fused_evt3(reader, lut, W, t0_us, nk, threads)
        else:
            fc = _run_fused_evt2(reader, lut, W, t0_us, nk)
        return result(fc.counts, fc.t0_us, fc.events, fc.inside, fc.before)
    if method == "numpy":
        chunks = [ev for ev in reader if len(ev)]
        ev = np.concatenate(chunks) if chunks else np.empty(0, dtype=EVENT_DTYPE)
        counts, t0 = count_arrays_numpy(ev, kernels, W, t0_us)
        after = ev["t"] >= t0 if t0 is not None else np.zeros(len(ev), bool)
        inside = int((lut[ev["y"][after], ev["x"][after]] != 0).sum())
        return result(counts, t0, len(ev), inside, int((~after).sum()))
    state: np.ndarray | None = None
    acc: np.ndarray | None = None
    events = 0
    for ev in reader:
        if not len(ev):
            continue
        acc, state = count_arrays(ev["t"], ev["x"], ev["y"], ev["p"], lut, W, t0_us, state, acc)
        events += len(ev)
    if state is None or acc is None:
        return result(np.zeros((0, nk), np.int64), t0_us, 0, 0, 0)
    return result(acc[: state[CS_WMAX] + 1, :nk], int(state[CS_T0]) if state[CS_HAVE_T0] else None, events,
                  int(state[CS_IN]), int(state[CS_BEFORE]))


