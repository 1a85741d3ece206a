"""Counting a live stream chunk by chunk into windows relative to a base time (the runtime's path).

Unlike :func:`~ebvs_cert.events.counting.count_file`, the caller owns the window buffers:
row 0 of ``counts`` / ``totals`` is the window [base, base + W) still open, and each chunk
adds to it and to the windows after it. :func:`stream_count` counts decoded events,
:func:`evt3_stream_count` EVT 3.0 words directly (read with
:func:`~ebvs_cert.events.evt3.evt3_step`); :func:`evt3_time_span` sizes the buffers for a
chunk.

Examples
--------
>>> import numpy as np
>>> from ebvs_cert.events.types import EVENT_DTYPE
>>> ev = np.zeros(3, EVENT_DTYPE); ev["t"] = [10, 20, 1500]; ev["p"] = 1  # three ON events at (0, 0)
>>> counts, totals = np.zeros((2, 1), np.int64), np.zeros(2, np.int64)
>>> int(stream_count(ev["t"], ev["x"], ev["y"], ev["p"], np.ones((1, 1), np.uint8), 0, 1000, counts, totals, 1))
0
>>> counts[:, 0].tolist(), totals.tolist()
([2, 1], [2, 1])
"""

from __future__ import annotations

import numba
import numpy as np

from .evt3 import (
    ST_BAD,
    ST_HAVE,
    ST_LOOPS,
    ST_TH,
    ST_Y,
    STEP_CORRUPT,
    STEP_EVENTS,
    STEP_ROW,
    STEP_TIME,
    TIME_LOW,
    evt3_step,
    evt3_time,
    load_state,
    state_time,
    store_state,
)
from .windows import add_bits

__all__ = ["stream_count", "evt3_time_span", "evt3_stream_count"]


@numba.njit(cache=True)
def stream_count(t, x, y, p, lut, t0, W, counts, totals, nk):
    """Counts of one chunk of decoded events into windows relative to ``t0``.

    Parameters
    ----------
    t, x, y, p : numpy.ndarray
        Event times [us] (sorted), pixels and polarities (> 0 ON).
    lut : numpy.ndarray
        (height, width) kernel bit masks.
    t0 : int
        Start of row 0 [us].
    W : int
        Window [us].
    counts : numpy.ndarray
        int64 (windows, kernels) net counts (added to); sized by the caller from the chunk's
        largest time (an event beyond it would be a bug).
    totals : numpy.ndarray
        int64 events per window, inside a kernel or not (added to).
    nk : int
        Number of kernels.

    Returns
    -------
    int
        Events before ``t0`` (not counted).
    """
    before = 0
    for i in range(t.shape[0]):
        ti = t[i]
        if ti < t0:
            before += 1
            continue
        w = (ti - t0) // W
        totals[w] += 1
        m = lut[y[i], x[i]]
        if m != 0:
            add_bits(counts, w, m, 1 if p[i] > 0 else -1, nk)
    return before


@numba.njit(cache=True)
def evt3_time_span(words, st):
    """Largest event timestamp a chunk of EVT 3.0 words reaches.

    Parameters
    ----------
    words : numpy.ndarray
        uint16 words.
    st : numpy.ndarray
        Decoder state before the chunk (not modified).

    Returns
    -------
    int
        The largest time [us] of an event word (or the current time, if none).
    """
    s = load_state(st)
    tmax = state_time(s)
    for i in range(words.shape[0]):
        s, kind, _, _, _, _ = evt3_step(np.int64(words[i]), s)
        if kind == STEP_EVENTS:
            t = state_time(s)
            if t > tmax:
                tmax = t
    return tmax


@numba.njit(cache=True)
def evt3_stream_count(words, st, width, height, lut, base, W, counts, totals, nk, info):
    """EVT 3.0 words of one chunk straight into windows relative to ``base``.

    ``now`` (``info[6]``) is a lower bound of the stream time: after EVT_TIME_HIGH alone the
    low part is taken as 0 (the decoder keeps the old low part for events, as OpenEB does,
    which can run ahead of the true time until the next EVT_TIME_LOW). The time, hence the
    window, the before-base test and the gap, changes only with the time words: an event
    compares its time with the last event's (equal for most), and the window's total is
    kept in a register until the window changes.

    Parameters
    ----------
    words : numpy.ndarray
        uint16 words.
    st : numpy.ndarray
        Decoder state (updated, unless the chunk overflows the buffers).
    width, height : int
        Sensor size [px].
    lut : numpy.ndarray
        (height, width) kernel bit masks.
    base : int
        Start of row 0 [us].
    W : int
        Window [us].
    counts : numpy.ndarray
        int64 (windows, kernels) net counts (added to).
    totals : numpy.ndarray
        int64 events per window (added to).
    nk : int
        Number of kernels.
    info : numpy.ndarray
        int64 [n_events, before_base, last_t, max_gap, gap_start, have_last, now] (updated).

    Returns
    -------
    int
        The last window reached, or -1 when an event lies beyond the buffers: the caller
        restores ``st`` and ``info``, sizes the buffers with :func:`evt3_time_span` and
        counts the chunk again.
    """
    s = load_state(st)
    bad = st[ST_BAD]
    n, before, last_t, max_gap, gap_start, have_last, now = info[0], info[1], info[2], info[3], info[4], info[5], info[6]
    flat = lut.ravel()
    y = s[ST_Y]
    yok = y < height
    roff = y * width if yok else 0
    t = state_time(s)
    win = (t - base) // W
    early = t < base
    cap = counts.shape[0]
    wmax = 0
    tot = 0  # events of window ``win`` not yet added to ``totals``
    for i in range(words.shape[0]):
        w = np.int64(words[i])
        s, kind, x0, msk, nb, pp = evt3_step(w, s)
        if kind == STEP_EVENTS:
            have = s[ST_HAVE] != 0
            for b in range(nb):
                if not (msk >> b) & 1:
                    continue
                x = x0 + b
                if not (have and yok and x < width):
                    bad += 1
                    continue
                n += 1
                if t != last_t or not have_last:
                    if have_last and t - last_t > max_gap:
                        max_gap, gap_start = t - last_t, last_t
                    last_t, have_last = t, 1
                if early:
                    before += 1
                    continue
                if win >= cap:
                    return -1
                if win > wmax:
                    wmax = win
                tot += 1
                m = flat[roff + x]
                if m != 0:
                    add_bits(counts, win, m, 1 if pp else -1, nk)
        elif kind == STEP_ROW:
            y = s[ST_Y]
            yok = y < height
            if yok:
                roff = y * width
        elif kind == STEP_TIME:
            t = state_time(s)
            nw = (t - base) // W
            if nw != win:
                if tot:
                    totals[win] += tot
                    tot = 0
                win = nw
            early = t < base
            lower = t if (w >> 12) == TIME_LOW else evt3_time(s[ST_LOOPS], s[ST_TH], 0)
            if lower > now:
                now = lower
        elif kind == STEP_CORRUPT:
            bad += 1
    if tot:
        totals[win] += tot
    store_state(st, s, bad)
    info[0], info[1], info[2], info[3], info[4], info[5], info[6] = (n, before, last_t, max_gap, gap_start,
                                                                    have_last, now)
    return wmax
