"""The fused EVT 3.0 pass over a file, on one thread or two.

With two threads the file is cut in two (see :class:`_Cut`): the first thread counts the
first part; the second derives the decoder state at the cut with
:func:`~ebvs_cert.events.evt3.evt3_advance` (no decoding) and counts the rest. Results do not
depend on the number of threads: the state the first thread decodes up to the cut is checked
against the derived one. The compiled kernels release the GIL (``nogil``) and are cached on
disk (``cache=True``); numba serialises their loading, so two threads may load them at once.
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor
from typing import NamedTuple

import numpy as np

from ..exceptions import EbvsError
from .evt3 import N_STATE, ST_BAD, ST_HAVE, ST_LOOPS, ST_TH, ST_TL, evt3_advance, evt3_time_py
from .evt3_table import Evt3Tables
from .fused import evt3_count
from .readers import RawReader
from .windows import CS_BEFORE, CS_HAVE_T0, CS_IN, CS_OVERFLOW, CS_T0, CS_WMAX, count_state, grow

__all__ = ["FusedCounts", "run_fused_evt3"]


class FusedCounts(NamedTuple):
    """What a fused pass counted."""

    counts: np.ndarray  #: int64 (windows, kernels) net counts, up to the last window with an event
    t0_us: int | None   #: start of window 0 [us] (None: no event)
    events: int         #: valid events read
    inside: int         #: events in some kernel
    before: int         #: events before t0


class _Evt3Lane:
    """Counts and counting state of one thread of the EVT 3.0 pass (windows are absolute:
    the lanes' counts add up)."""

    def __init__(self, nk: int, t0_us: int | None, window_us: int, reader: RawReader, lut: np.ndarray,
                 tb: Evt3Tables) -> None:
        self.counts = np.zeros((1024, nk), np.int64)
        self.cs = count_state(t0_us)
        self.W = window_us
        self.args = (reader.width, reader.height, lut)
        self.tables = (tb.rows, tb.codes, tb.lanes, tb.pop)
        self.out = np.zeros(3, np.int64)

    def run(self, words: np.ndarray, st: np.ndarray) -> int:
        """Count ``words`` from state ``st`` (updated); returns the number of events."""
        if self.cs[CS_HAVE_T0]:  # the counts need a row for the window current at the start
            t = evt3_time_py(int(st[ST_LOOPS]), int(st[ST_TH]), int(st[ST_TL]))
            t0 = int(self.cs[CS_T0])
            if t >= t0 and (t - t0) // self.W >= self.counts.shape[0]:
                self.counts = grow(self.counts, (t - t0) // self.W + 1)
        n, i, out = 0, 0, self.out
        while True:
            evt3_count(words, i, st, *self.args, self.W, self.counts, self.cs, self.counts.shape[1],
                       *self.tables, out)
            n += int(out[0])
            if self.cs[CS_OVERFLOW]:  # cannot happen: the kernels stop before leaving the counts
                raise EbvsError("internal error: EVT 3.0 counts overran their rows")
            if not out[2]:
                return n
            self.counts = grow(self.counts, int(out[2]))
            i = int(out[1])


def _pread_words(fd: int, buf: np.ndarray, offset: int) -> tuple[np.ndarray, int]:
    """Read up to ``buf``'s size at ``offset`` into it: (read-only view of the whole words,
    bytes read). Positional reads, so two threads can read one file; reused buffers, so no
    page faults and no unmapping per chunk."""
    mv = buf.data.cast("B")
    got = 0
    while got < len(mv):
        k = os.preadv(fd, [mv[got:]], offset + got)
        if k == 0:
            break
        got += k
    view = buf[: got // buf.itemsize]
    view.flags.writeable = False  # the kernels are compiled for read-only words
    return view, got


class _Cut:
    """Where the second thread of the EVT 3.0 pass takes over, decided while both run: the
    second thread, advancing the decoder state without decoding, cuts at the first chunk
    boundary x with x - p1 >= end - x (p1: the end of the chunk the first thread counts),
    so that both have as much left to count. It adapts to the data and to a core slowed by
    the rest of the machine."""

    def __init__(self, start: int, end: int) -> None:
        self.lock = threading.Lock()
        self.at = end        # the first thread counts [start, at)
        self.claimed = start  # end of the chunk the first thread is counting
        self.end = end

    def claim(self, pos: int, step: int) -> bool:
        """The first thread may count the chunk at ``pos``."""
        with self.lock:
            if pos >= self.at:
                return False
            self.claimed = pos + step
            return True

    def offer(self, x: int) -> bool:
        """The second thread, its state advanced to ``x``: cut there if that balances."""
        with self.lock:
            if x >= self.claimed and 2 * x >= self.end + self.claimed and x < self.end:
                self.at = x
                return True
            return False


def run_fused_evt3(reader: RawReader, lut: np.ndarray, window_us: int, t0_us: int | None, nk: int,
                   threads: int) -> FusedCounts:
    """Decode and count an EVT 3.0 file in one compiled pass (no event arrays).

    Sets ``reader.stats`` (corrupt words, trailing bytes).

    Parameters
    ----------
    reader : RawReader
        The opened EVT 3.0 file (its header, sensor size and chunk size are used).
    lut : numpy.ndarray
        (height, width) kernel bit masks.
    window_us : int
        Window [us].
    t0_us : int or None
        Start of window 0 [us]; None: the first event's time.
    nk : int
        Number of kernels.
    threads : int
        1 or 2 (two only for files of at least four chunks).

    Returns
    -------
    FusedCounts
        Counts and tallies.
    """
    tb = Evt3Tables.build(lut)
    lanes = [_Evt3Lane(nk, t0_us, window_us, reader, lut, tb) for _ in range(2)]
    step = reader.chunk_bytes - reader.chunk_bytes % 2
    start = reader.header.size
    end = os.path.getsize(reader.path)
    two = threads > 1 and end - start >= 4 * step
    cut = _Cut(start, end)
    fd = os.open(reader.path, os.O_RDONLY)
    t0_known = threading.Event()

    def read(buf: np.ndarray, pos: int) -> tuple[np.ndarray, int]:
        return _pread_words(fd, buf[: (min(step, end - pos) + 1) // 2], pos)

    def first(st: np.ndarray) -> int:
        buf = np.empty(step // 2, np.uint16)
        events, pos = 0, start
        while cut.claim(pos, step):
            words, got = read(buf, pos)
            if got == 0:
                break
            pos += got
            events += lanes[0].run(words, st)
            if lanes[0].cs[CS_HAVE_T0]:
                t0_known.set()
        return events

    def second() -> tuple[np.ndarray, np.ndarray, int] | None:
        buf = np.empty(step // 2, np.uint16)
        st, nxt = np.zeros(N_STATE, np.int64), np.zeros(N_STATE, np.int64)
        pos = start
        while not cut.offer(pos):
            words, got = read(buf, pos)
            if got == 0:
                return None  # no cut: the first thread counts everything
            pos += got
            evt3_advance(words, st, nxt)
            nxt[ST_BAD] = st[ST_BAD]
            st[:] = nxt
        at_cut = st.copy()
        t0_known.wait()
        if lanes[0].cs[CS_HAVE_T0]:
            lanes[1].cs[CS_T0], lanes[1].cs[CS_HAVE_T0] = lanes[0].cs[CS_T0], 1
        events = 0
        while pos < end:
            words, got = read(buf, pos)
            if got == 0:
                break
            pos += got
            events += lanes[1].run(words, st)
        return at_cut, st, events

    st = np.zeros(N_STATE, np.int64)
    try:
        if two:
            with ThreadPoolExecutor(1) as pool:
                fut = pool.submit(second)
                try:
                    events = first(st)
                finally:
                    t0_known.set()  # no event in the first part: the second thread finds t0
                res = fut.result()
            if res is not None:
                at_cut, st2, n2 = res
                if not np.array_equal(at_cut[:ST_HAVE + 1], st[:ST_HAVE + 1]):
                    raise EbvsError(f"internal error: EVT 3.0 state derived {at_cut[:ST_HAVE + 1]} != "
                                    f"decoded {st[:ST_HAVE + 1]}")
                events += n2
                st2[ST_BAD] += st[ST_BAD]
                st = st2
        else:
            events = first(st)
    finally:
        os.close(fd)
    reader.stats.trailing_bytes = (end - start) % 2  # a last byte that is not a whole word
    reader.stats.corrupt = int(st[ST_BAD])
    reader.stats.events = events
    c0, c1 = lanes[0].cs, lanes[1].cs
    t0 = int(c0[CS_T0]) if c0[CS_HAVE_T0] else (int(c1[CS_T0]) if c1[CS_HAVE_T0] else None)
    rows = max(lanes[0].counts.shape[0], lanes[1].counts.shape[0])
    counts = np.zeros((rows, nk), np.int64)
    for ln in lanes:
        counts[: ln.counts.shape[0]] += ln.counts
    wmax = int(max(c0[CS_WMAX], c1[CS_WMAX]))
    return FusedCounts(counts[: wmax + 1], t0, events, int(c0[CS_IN] + c1[CS_IN]),
                       int(c0[CS_BEFORE] + c1[CS_BEFORE]))
