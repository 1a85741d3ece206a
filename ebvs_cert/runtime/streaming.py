"""Per-window net counts of a live event stream, emitted as windows complete.

The counter keeps only the open window between chunks (memory stays bounded whatever the
stream's length). Decoded events are counted by one compiled call per chunk
(:func:`ebvs_cert.events.stream_count`); raw EVT 3.0 words are decoded and counted in one
fused compiled pass (:func:`ebvs_cert.events.evt3_stream_count`). Both paths give the same
windows as :func:`ebvs_cert.events.count_arrays` on the whole recording.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator

import numpy as np

from ..events import (
    KernelBox,
    decode_words,
    evt3_stream_count,
    evt3_time_span,
    kernel_lut,
    readonly_words,
    stream_count,
)
from ..exceptions import ConfigError

__all__ = ["StreamingCounter", "Window"]

#: One completed window: (index, net count per kernel, events in the window).
Window = tuple[int, np.ndarray, int]

#: Rows of the reused per-chunk buffer of the fused path (windows one chunk may close).
_BUFFER_WINDOWS = 64
#: Words decoded at a time while looking for the stream's first event.
_PROBE_WORDS = 4096


class StreamingCounter:
    """Net counts per kernel and total events per window, emitted as windows complete.

    Window k is [t0 + k W, t0 + (k + 1) W); t0 is the first event's time unless given. The
    net count of a kernel is its ON minus OFF events in the window, the quantity Theorem 1
    relates to the kernel's estimate.

    Parameters
    ----------
    kernels : iterable of KernelBox
        The pixel regions counted (at most :data:`ebvs_cert.events.types.MAX_KERNELS`).
    window_us : int
        Window length W [us].
    t0_us : int, optional
        Start of window 0 [us]; None: the first event's time.
    width, height : int
        Sensor size [px] (the kernels' extent is used where it is larger).

    Examples
    --------
    >>> import numpy as np
    >>> from ebvs_cert.events import EVENT_DTYPE, KernelBox
    >>> ev = np.zeros(3, EVENT_DTYPE)
    >>> ev["t"], ev["x"], ev["y"], ev["p"] = [0, 10, 1500], 1, 1, [1, 1, -1]
    >>> c = StreamingCounter([KernelBox(0, 0, 4, 4)], 1000)
    >>> [(k, net.tolist(), n) for k, net, n in c.feed(ev)]
    [(0, [2], 2)]
    >>> k, net, n = c.flush(); (k, net.tolist(), n)
    (1, [-1], 1)
    """

    def __init__(self, kernels: Iterable[KernelBox], window_us: int, t0_us: int | None = None,
                 width: int = 1280, height: int = 720) -> None:
        self.kernels = tuple(kernels)
        if window_us <= 0:
            raise ConfigError(f"the window must be a positive number of microseconds, got {window_us}")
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
        # state of the fused EVT 3.0 path: [n_events, before_base, last_t, max_gap, gap_start,
        # have_last, now] (see evt3_stream_count)
        self._info = np.zeros(7, np.int64)
        self._counts = np.zeros((_BUFFER_WINDOWS, len(self.kernels)), np.int64)
        self._totals = np.zeros(_BUFFER_WINDOWS, np.int64)

    @property
    def events_decoded(self) -> int:
        """Events the fused EVT 3.0 path has decoded so far (all of them, in kernels or not)."""
        return int(self._info[0])

    def feed(self, ev: np.ndarray, now_us: int | None = None) -> Iterator[Window]:
        """Windows completed by this chunk of decoded events.

        Parameters
        ----------
        ev : numpy.ndarray
            Events (fields t, x, y, p) in time order, continuing the previous chunks.
        now_us : int, optional
            The stream's current time (time words count, as in a camera's EVT 3.0 stream);
            windows ending at or before it are complete even without later events.

        Yields
        ------
        tuple of (int, numpy.ndarray, int)
            Window index, net count per kernel, events in the window.
        """
        yield from self._feed_events(ev)
        yield from self._close_until(now_us)

    def _close_until(self, now_us: int | None) -> Iterator[Window]:
        """Emit the windows that end at or before the stream time ``now_us``."""
        if now_us is not None and self.t0 is not None:
            while self.t0 + (self.k_open + 1) * self.W <= now_us:
                yield self.k_open, self.open, self.open_total
                self.k_open += 1
                self.open = np.zeros(len(self.kernels), np.int64)
                self.open_total = 0

    def _feed_events(self, ev: np.ndarray) -> Iterator[Window]:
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

    def _find_t0(self, words: np.ndarray, st: np.ndarray) -> int | None:
        """The first event's time in ``words`` (decoded in slices, so that a large read never
        allocates 12 values per word at once); None, with ``st`` advanced, if there is none."""
        st_probe = st.copy()
        bufs = None
        for i in range(0, len(words), _PROBE_WORDS):
            ev, bufs = decode_words("evt3", words[i:i + _PROBE_WORDS], st_probe, self.lut.shape[1],
                                    self.lut.shape[0], bufs)
            if len(ev):
                return int(ev["t"][0])
        st[:] = st_probe
        return None

    def feed_evt3_words(self, words: np.ndarray, st: np.ndarray) -> Iterator[Window]:
        """Like :meth:`feed` for raw EVT 3.0 words: decoded and counted in one compiled pass.

        Parameters
        ----------
        words : numpy.ndarray
            ``uint16`` EVT 3.0 words continuing the previous chunks.
        st : numpy.ndarray
            The decoder state (8 ``int64``, zeros at the stream's start), updated in place.

        Yields
        ------
        tuple of (int, numpy.ndarray, int)
            Window index, net count per kernel, events in the window.
        """
        if not len(words):
            return
        words = readonly_words(words, np.uint16)  # one compiled specialisation of the counter
        t0 = self.t0
        if t0 is None:
            t0 = self._find_t0(words, st)
            if t0 is None:
                return
            self.t0 = t0
        base = t0 + self.k_open * self.W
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
            span = max((int(evt3_time_span(words, st)) - base) // self.W + 1, 1)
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

    def flush(self) -> Window:
        """The last (open) window at the end of the stream.

        Returns
        -------
        tuple of (int, numpy.ndarray, int)
            Window index, net count per kernel, events in the window.
        """
        return self.k_open, self.open, self.open_total
