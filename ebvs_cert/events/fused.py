"""EVT 3.0 decoding fused with window counting: the general kernel and the dispatch.

No event array is built: the words go straight into the counts. The table-driven kernel
(:mod:`~ebvs_cert.events.evt3_table`) counts wherever it applies (a time word seen, t0 known,
the time not before it, at most two kernels); the general kernel below, reading words with
:func:`~ebvs_cert.events.evt3.evt3_step`, counts every other case. Both stop before a time
word whose window lies beyond the counts, so that the caller grows them and calls again from
there: no word is ever counted twice.
"""

from __future__ import annotations

import numba
import numpy as np

from .evt3 import (
    ST_BAD,
    ST_HAVE,
    ST_LOOPS,
    ST_TH,
    ST_TL,
    ST_Y,
    STEP_CORRUPT,
    STEP_EVENTS,
    STEP_ROW,
    STEP_TIME,
    evt3_step,
    evt3_time,
    load_state,
    state_time,
    store_state,
)
from .evt3_table import evt3_count_table
from .windows import CS_BEFORE, CS_HAVE_T0, CS_IN, CS_OVERFLOW, CS_T0, CS_WMAX, add_bits

__all__ = ["evt3_count_general", "ready", "evt3_count"]


@numba.njit(cache=True, nogil=True)
def evt3_count_general(words, start, until_ready, st, width, height, lut, W, counts, cs, nk, out):
    """EVT 3.0 decode fused with counting, every case.

    Any number of kernels, words before the first time word, events before a given t0. The
    window index and the before-t0 test change only with the time words, the kernel row
    only with EVT_ADDR_Y, so an event costs a table look-up.

    Parameters
    ----------
    words : numpy.ndarray
        uint16 words.
    start : int
        First word to read.
    until_ready : bool
        Stop after the word that makes the table-driven kernel applicable (:func:`ready`).
    st : numpy.ndarray
        Decoder state (updated).
    width, height : int
        Sensor size [px].
    lut : numpy.ndarray
        (height, width) kernel bit masks.
    W : int
        Window [us].
    counts : numpy.ndarray
        int64 (windows, kernels) counts (modified); it must have a row for the window
        current at ``start``.
    cs : numpy.ndarray
        Counting state (updated).
    nk : int
        Number of kernels.
    out : numpy.ndarray
        Written: [events, next word, rows needed (0: none)].
    """
    s = load_state(st)
    bad = st[ST_BAD]
    t0, have_t0, wmax, inside, before = cs[CS_T0], cs[CS_HAVE_T0], cs[CS_WMAX], cs[CS_IN], cs[CS_BEFORE]
    cap = counts.shape[0]
    n = 0
    t = state_time(s)
    win = (t - t0) // W if have_t0 else 0
    early = have_t0 and t < t0
    y = s[ST_Y]
    yok = y < height
    flat = lut.ravel()
    roff = y * width if yok else 0
    overflow = False
    stop = words.shape[0]
    need = 0
    for i in range(start, words.shape[0]):
        ns, kind, x0, msk, nb, pp = evt3_step(np.int64(words[i]), s)
        if kind == STEP_EVENTS:
            s = ns
            have = s[ST_HAVE] != 0
            for b in range(nb):
                if not (msk >> b) & 1:
                    continue
                x = x0 + b
                if not (have and yok and x < width):
                    bad += 1
                    continue
                n += 1
                if not have_t0:
                    t0, have_t0, win, early = t, 1, 0, False
                if early:
                    before += 1
                    continue
                m = flat[roff + x]
                if m != 0:
                    if win >= cap:
                        overflow = True
                        break
                    add_bits(counts, win, m, 1 if pp else -1, nk)
                    inside += 1
                    if win > wmax:
                        wmax = win
            if overflow:
                break
        elif kind == STEP_ROW:
            s = ns
            y = s[ST_Y]
            yok = y < height
            if yok:
                roff = y * width
        elif kind == STEP_TIME:
            nt = state_time(ns)
            if have_t0 and nt >= t0 and (nt - t0) // W >= cap:
                need = (nt - t0) // W + 1  # stop before this word: the caller grows the counts
                stop = i
                break
            s, t = ns, nt
            if have_t0:
                early = t < t0
                win = (t - t0) // W
        elif kind == STEP_CORRUPT:
            bad += 1
        else:
            s = ns
        if until_ready and s[ST_HAVE] and have_t0 and not early:
            stop = i + 1
            break
    store_state(st, s, bad)
    cs[CS_T0], cs[CS_HAVE_T0], cs[CS_WMAX] = t0, have_t0, wmax
    cs[CS_OVERFLOW], cs[CS_IN], cs[CS_BEFORE] = 1 if overflow else 0, inside, before
    out[0], out[1], out[2] = n, stop, need


@numba.njit(inline="always")
def ready(st, cs):
    """The table-driven kernel applies: a time word seen, t0 known, the time not before it.

    Parameters
    ----------
    st : numpy.ndarray
        Decoder state.
    cs : numpy.ndarray
        Counting state.

    Returns
    -------
    bool
        Whether :func:`~ebvs_cert.events.evt3_table.evt3_count_table` may count from here.
    """
    if not (st[ST_HAVE] and cs[CS_HAVE_T0]):
        return False
    return evt3_time(st[ST_LOOPS], st[ST_TH], st[ST_TL]) >= cs[CS_T0]


@numba.njit(cache=True, nogil=True)
def evt3_count(words, start, st, width, height, lut, W, counts, cs, nk, rows, codes, lanes, pop, out):
    """EVT 3.0 decode fused with counting of ``words[start:]``.

    The table-driven kernel wherever it applies, the general one elsewhere.

    Parameters
    ----------
    words : numpy.ndarray
        uint16 words (read-only).
    start : int
        First word to read.
    st : numpy.ndarray
        Decoder state (updated).
    width, height : int
        Sensor size [px].
    lut : numpy.ndarray
        (height, width) kernel bit masks.
    W : int
        Window [us].
    counts : numpy.ndarray
        int64 (windows, kernels) counts (modified).
    cs : numpy.ndarray
        Counting state (updated).
    nk : int
        Number of kernels.
    rows, codes, lanes, pop : numpy.ndarray
        The fields of :class:`~ebvs_cert.events.evt3_table.Evt3Tables`.
    out : numpy.ndarray
        Written: [events, next word, rows needed]; with rows needed > 0 the caller grows
        ``counts`` and calls again from the next word.
    """
    n = 0
    i = start
    general = False  # the table kernel stopped at a time word before t0: the general one reads it
    while i < words.shape[0]:
        if nk <= 2 and not general and ready(st, cs):
            evt3_count_table(words, i, st, width, rows, codes, lanes, pop, W, counts, cs, nk, out)
            general = out[1] < words.shape[0] and out[2] == 0
        else:
            evt3_count_general(words, i, nk <= 2, st, width, height, lut, W, counts, cs, nk, out)
            general = False
        n += out[0]
        i = out[1]
        if cs[CS_OVERFLOW] or out[2]:
            break
    out[0], out[1] = n, i
