"""The table-driven EVT 3.0 counting kernel: the fused counter's steady state (up to two kernels).

Most words are EVT_ADDR_Y / EVT_ADDR_X pairs in an order no branch predictor can follow, so
the hot loop treats both without a branch: every word looks up its row (kept, by a
conditional move, only for an EVT_ADDR_Y), its pixel code, and a packed increment indexed by
its type, polarity and code (zero unless EVT_ADDR_X). The increments are five lanes of one
int64: kernel 0 and 1 (signed net counts), events inside a kernel, invalid events (x beyond
the sensor, or a row beyond it) and EVT_ADDR_X events. Lanes are unpacked at each window
change and every :data:`BLOCK` words, before any lane can overflow. Rows with the same
kernels share one row of codes, so the tables stay in the L1 cache.

Words are read in sub-blocks of :data:`SUB` words. A sub-block is first tested four words
at a time, without a branch (vectorised), for a word the hot loop cannot read: any type but
EVT_ADDR_Y, EVT_ADDR_X and EVT_TIME_LOW, and an EVT_TIME_LOW that takes the time out of the
current window. A clean sub-block is read by the hot loop with no branch at all (it does
not even track EVT_TIME_LOW: the low time part is found backward when a rare word needs
it); a sub-block holding such a word is read with one unsigned comparison per word against
a small per-type table, which leaves the loop at the rare word. The rare words (vectors,
time words leaving the window, base x, others) take plain branches, with the decoder's word
types, state layout, wrap rule and time helper (:mod:`~ebvs_cert.events.evt3`).

Examples
--------
>>> import numpy as np
>>> from ebvs_cert.events.types import KernelBox, kernel_lut
>>> tb = Evt3Tables.build(kernel_lut([KernelBox(0, 0, 4, 4)], 8, 8))
>>> int(tb.codes[int(tb.rows[2]) + 3]), int(tb.codes[int(tb.rows[2]) + 5]), int(tb.rows[9])
(1, 0, 2048)
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from .evt3 import (
    ADDR_X,
    ADDR_Y,
    ST_BAD,
    ST_BX,
    ST_LOOPS,
    ST_POL,
    ST_TH,
    ST_TL,
    ST_Y,
    TIME_HIGH,
    TIME_LOW,
    VECT_8,
    VECT_12,
    VECT_BASE_X,
    evt3_time,
    is_ignored,
    wrap_loops,
)
from .windows import CS_IN, CS_OVERFLOW, CS_T0, CS_WMAX

__all__ = ["BLOCK", "SUB", "Evt3Tables", "evt3_count_table"]

#: Words between two unpackings of the lanes (a word adds at most one event to a lane, a
#: vector word up to 12 and shortens the block accordingly; the lanes hold 2047).
BLOCK = 1024
#: Words of a sub-block, tested at once for a word the hot loop cannot read.
SUB = 128
_LANE = 12  # bits of a lane (the last one, EVT_ADDR_X events, has 16)
_LANE_IN = np.int64(1) << (2 * _LANE)
_LANE_BAD = np.int64(1) << (3 * _LANE)
_LANE_X = np.int64(1) << (4 * _LANE)
_ROW_PLAIN, _ROW_BAD = 0, 2048  # offsets in the code table: a row without kernels, a bad row
_CODE_BAD = 0x80
_ADDR_X_LANES = ADDR_X << 9  # offset of EVT_ADDR_X in the increment table: (type << 1 | pol) << 8
_ZERO = 2048  # rows[2048]: zero (see _read)


@dataclass(frozen=True)
class Evt3Tables:
    """Look-up tables of the table-driven EVT 3.0 kernel (at most two kernels)."""

    rows: np.ndarray   # uint64[2048 + 1]: y -> offset of its row in ``codes``; then a zero
    codes: np.ndarray  # uint8: per distinct row, 2048 pixel codes (kernel bits, or _CODE_BAD)
    lanes: np.ndarray  # uint64[8192]: (type << 1 | polarity) << 8 | code -> packed increment
    pop: np.ndarray    # uint8[4096]: popcount of a vector word's mask

    @classmethod
    def build(cls, lut: np.ndarray) -> Evt3Tables:
        """The tables of a kernel look-up table.

        Parameters
        ----------
        lut : numpy.ndarray
            (height, width) kernel bit masks (:func:`~ebvs_cert.events.types.kernel_lut`).

        Returns
        -------
        Evt3Tables
            The tables.
        """
        height, width = lut.shape
        rows = np.full(_ZERO + 1, _ROW_BAD, np.int64)
        rows[:height] = _ROW_PLAIN
        rows[_ZERO] = 0
        distinct: dict[bytes, int] = {}  # rows with the same kernels share their codes
        for y in np.flatnonzero(lut.any(axis=1)):
            rows[y] = (distinct.setdefault(lut[y].tobytes(), len(distinct)) + 2) * 2048
        codes = np.zeros((len(distinct) + 2, 2048), np.uint8)
        codes[:, width:] = _CODE_BAD
        codes[1, :] = _CODE_BAD
        for row, k in distinct.items():
            codes[k + 2, :width] = np.frombuffer(row, np.uint8)
        lanes = np.zeros(16 * 512, np.int64)
        for pol in (0, 1):
            for code in range(256):
                if code & _CODE_BAD:
                    v = _LANE_BAD
                elif code:
                    sgn = 1 if pol else -1
                    v = _LANE_IN + sum(sgn << (_LANE * k) for k in range(2) if code >> k & 1)
                else:
                    v = 0
                lanes[_ADDR_X_LANES + pol * 256 + code] = v + _LANE_X
        pop = np.unpackbits(np.arange(4096, dtype=">u2").view(np.uint8)).reshape(4096, 16).sum(axis=1, dtype=np.uint8)
        return cls(rows.view(np.uint64), codes.ravel(), lanes.view(np.uint64), pop)


@numba.njit(inline="always")
def _unpack(acc):
    """The five lanes of a packed increment (kernel 0, kernel 1, inside, invalid, EVT_ADDR_X)."""
    acc = np.int64(acc)
    c0 = acc & 0xFFF
    if c0 >= 0x800:
        c0 -= 0x1000
    acc = (acc - c0) >> _LANE
    c1 = acc & 0xFFF
    if c1 >= 0x800:
        c1 -= 0x1000
    acc = (acc - c1) >> _LANE
    return c0, c1, acc & 0xFFF, (acc >> _LANE) & 0xFFF, acc >> (2 * _LANE)


@numba.njit(inline="always")
def _flush(acc, counts, win, nk, lbad, nx, inside, wmax):
    """Add the lanes of ``acc`` to window ``win`` and to the tallies (returned)."""
    c0, c1, cin, cbad, cx = _unpack(acc)
    if cin:
        counts[win, 0] += c0
        if nk > 1:
            counts[win, 1] += c1
        if win > wmax:
            wmax = win
    return lbad + cbad, nx + cx, inside + cin, wmax


@numba.njit(inline="always")
def _read(w, roff, acc, tb_rows, codes, lanes):
    """One word, no branch: an EVT_ADDR_Y sets the row (its offset ``roff`` in ``codes``),
    an EVT_ADDR_X adds its increment to ``acc``; any other word changes neither.

    The row's offset is xor-ed with a zero read from the table: LLVM turns a select whose
    operand is a load into a branch, which every other word would mispredict; a computed
    operand keeps the conditional move."""
    U = np.uint64
    low = w & U(0x7FF)
    r = tb_rows[low] ^ tb_rows[U(_ZERO)]
    roff = r if (w >> U(12)) == U(ADDR_Y) else roff
    return roff, acc + lanes[((w >> U(11)) << U(8)) + U(codes[roff + low])]


# four words in a uint64 (16-bit lanes): see _dirty4
_M12 = np.uint64(0x0FFF_0FFF_0FFF_0FFF)
_B14 = np.uint64(0x4000_4000_4000_4000)
_B15_12 = np.uint64(0x9000_9000_9000_9000)
_ONES = np.uint64(0x0001_0001_0001_0001)
_DIRTY = np.uint64(0xD000_D000_D000_D000)  # the bits _dirty4 sets


@numba.njit(inline="always")
def _dirty4(x, lo4, k4):
    """Four words at once (16-bit lanes of ``x``): bits 15, 14 or 12 of a lane set where the
    hot loop cannot read the word. ``lo4`` and ``k4`` hold, in each lane, the first low time
    part of the window ``lo`` and ``0x4000 - span`` (:func:`_window_check`)."""
    U = np.uint64
    # a type with bit 15 or 12 set, or bit 14 without bit 13: not EVT_ADDR_Y (0x0),
    # EVT_ADDR_X (0x2) or EVT_TIME_LOW (0x6)
    rare = (x & _B15_12) | (x & ~(x << U(1)) & _B14)
    b = ((x & _M12) | _B14) - lo4  # 0x4000 + low - lo in each lane: in [0x3000, 0x4FFF], no borrow
    out = ((b + k4) >> U(1)) | ~b  # bit 14: low - lo >= span (bit 15 of b + k4), or low < lo
    return rare | (out & x & _B14)  # of the common types, only EVT_TIME_LOW has bit 14


@numba.njit(inline="always")
def _clean(q, a, b, lo4, k4):
    """Whether the hot loop can read the words of ``q[a:b]`` (four a uint64) unchecked."""
    r = np.uint64(0)
    for i in range(np.uint64(a), np.uint64(b)):  # no branch: vectorised
        r |= _dirty4(q[i], lo4, k4)
    return (r & _DIRTY) == 0


@numba.njit(inline="always")
def _window_check(chk, wlo, W, hi):
    """Set the EVT_TIME_LOW entries of the check table: the words that keep the time (high
    part ``hi``) in the window starting at ``wlo``; returns the ``lo4``, ``k4`` of :func:`_dirty4`."""
    lo = min(max(0, wlo - hi), 4096)
    top = min(max(0, wlo + W - hi), 4096)
    chk[TIME_LOW] = np.uint64((TIME_LOW << 12) + lo)
    chk[16 + TIME_LOW] = np.uint64(max(0, top - lo))
    return np.uint64(lo) * _ONES, np.uint64(0x4000 - max(0, top - lo)) * _ONES


@numba.njit(inline="always")
def _last_tl(words, k, lo_pos, tl):
    """The low time part current at word ``k``: the last EVT_TIME_LOW in [lo_pos, k), else ``tl``."""
    for i in range(k - 1, lo_pos - 1, -1):
        if words[i] >> 12 == TIME_LOW:
            return np.int64(words[i]) & 0xFFF
    return tl


@numba.njit(cache=True, nogil=True)
def evt3_count_table(words, start, st, width, tb_rows, codes, lanes, pop, W, counts, cs, nk, out):
    """Count ``words[start:]`` with the tables: the steady-state kernel.

    Needs a time word seen, t0 known, at most two kernels, and a row of ``counts`` for the
    current window. Stops at a time word that would put events before t0 (the general
    kernel takes over there) or beyond ``counts``.

    Parameters
    ----------
    words : numpy.ndarray
        uint16 words (read-only).
    start : int
        First word to read.
    st : numpy.ndarray
        Decoder state (updated).
    width : int
        Sensor width [px].
    tb_rows, codes, lanes, pop : numpy.ndarray
        The fields of :class:`Evt3Tables`.
    W : int
        Window [us].
    counts : numpy.ndarray
        int64 (windows, kernels) counts (modified).
    cs : numpy.ndarray
        Counting state (updated).
    nk : int
        Number of kernels (1 or 2).
    out : numpy.ndarray
        Written: [events, next word, rows needed (0: none)].
    """
    U = np.uint64
    t0 = cs[CS_T0]
    th, tl, loops, bx, pol, bad = st[ST_TH], st[ST_TL], st[ST_LOOPS], st[ST_BX], st[ST_POL], st[ST_BAD]
    tl_pos = start  # tl is the low time part current at word tl_pos
    win = (evt3_time(loops, th, tl) - t0) // W
    wmax, inside = cs[CS_WMAX], cs[CS_IN]
    lbad = np.int64(0)  # invalid events, from the lanes
    nx = np.int64(0)    # events read (the invalid ones included)
    need = np.int64(0)
    roff = tb_rows[st[ST_Y] & 0x7FF]
    # the hot loop reads a word w of type t when w - chk[t] < chk[16 + t] (unsigned): every
    # EVT_ADDR_Y and EVT_ADDR_X, the EVT_TIME_LOW that stay in the window; no other type
    chk = np.zeros(32, np.uint64)
    chk[ADDR_Y], chk[16 + ADDR_Y] = U(ADDR_Y << 12), U(4096)
    chk[ADDR_X], chk[16 + ADDR_X] = U(ADDR_X << 12), U(4096)
    lo4, k4 = _window_check(chk, t0 + win * W, W, evt3_time(loops, th, 0))
    acc = U(0)
    q = words[: 4 * (words.shape[0] // 4)].view(np.uint64)  # four words at a time
    n_words = words.shape[0]
    stop = n_words
    j = start
    while j < n_words:
        end = min(n_words, (j + BLOCK) & ~(SUB - 1))  # sub-blocks aligned on SUB words
        while j < end:
            e = min(end, (j + SUB) & ~(SUB - 1))
            if e - j == SUB and _clean(q, j >> 2, e >> 2, lo4, k4):
                for jj in range(U(j), U(e)):  # the hot loop: no branch at all
                    roff, acc = _read(U(words[jj]), roff, acc, tb_rows, codes, lanes)
                j = e
                continue
            jj = U(j)  # unsigned: no wrap-around code on the indices
            while jj < U(e):  # a sub-block holding a rare word: one test per word
                w = U(words[jj])
                roff, acc = _read(w, roff, acc, tb_rows, codes, lanes)
                if w - chk[w >> U(12)] >= chk[U(16) + (w >> U(12))]:
                    break
                jj += U(1)
            j = np.int64(jj)
            if j >= e:
                continue
            # a rare word (vector, time leaving the window, base x, other): plain branches
            wi = np.int64(words[j])
            ti = wi >> 12
            ro = np.int64(roff)
            low12 = wi & 0xFFF
            if ti == VECT_12 or ti == VECT_8:
                nb = 12 if ti == VECT_12 else 8
                msk = wi & (0xFFF if nb == 12 else 0xFF)
                if ro == _ROW_PLAIN and bx + nb <= width:
                    nx += pop[msk]
                else:
                    base = _ADDR_X_LANES + pol * 256
                    for b in range(nb):
                        if (msk >> b) & 1:
                            x = bx + b
                            acc += lanes[base + (codes[ro + x] if x < 2048 else _CODE_BAD)]
                    end = max(j + 1, end - (nb - 1))  # up to nb events: the block shrinks
                bx += nb
            elif ti == TIME_LOW or ti == TIME_HIGH:
                tl = _last_tl(words, j, tl_pos, tl)
                tl_pos = j
                nth, nloops, ntl = th, loops, tl
                if ti == TIME_LOW:
                    ntl = low12
                else:
                    nloops = wrap_loops(th, low12, loops, 1)
                    nth = low12
                t = evt3_time(nloops, nth, ntl)
                if t < t0:  # the general kernel reads this word again
                    stop = j
                    break
                nw = (t - t0) // W
                if nw >= counts.shape[0]:  # the caller grows the counts and calls again
                    need = nw + 1
                    stop = j
                    break
                th, loops, tl, tl_pos = nth, nloops, ntl, j + 1
                if nw != win:
                    lbad, nx, inside, wmax = _flush(acc, counts, win, nk, lbad, nx, inside, wmax)
                    acc = U(0)
                    win = nw
                lo4, k4 = _window_check(chk, t0 + win * W, W, evt3_time(loops, th, 0))
            elif ti == VECT_BASE_X:
                bx = low12 & 0x7FF
                pol = low12 >> 11
            elif not is_ignored(ti):
                bad += 1
            j += 1
        lbad, nx, inside, wmax = _flush(acc, counts, win, nk, lbad, nx, inside, wmax)
        acc = U(0)
        if stop < n_words:
            break
    tl = _last_tl(words, stop, tl_pos, tl)
    y = st[ST_Y]
    for k in range(stop - 1, start - 1, -1):  # the row: the last EVT_ADDR_Y read, if any
        if words[k] >> 12 == ADDR_Y:
            y = np.int64(words[k]) & 0x7FF
            break
    st[ST_TH], st[ST_TL], st[ST_Y], st[ST_BX] = th, tl, y, bx
    st[ST_POL], st[ST_LOOPS], st[ST_BAD] = pol, loops, bad + lbad
    cs[CS_WMAX], cs[CS_OVERFLOW], cs[CS_IN] = wmax, 0, inside
    out[0], out[1], out[2] = nx - lbad, stop, need
