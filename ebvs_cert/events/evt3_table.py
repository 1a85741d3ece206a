"""The table-driven EVT 3.0 counting kernel: the fused counter's steady state (up to two kernels).

Most words are EVT_ADDR_Y / EVT_ADDR_X pairs in an order no branch predictor can follow, so
this kernel treats both without a branch: every word looks up its row, its pixel code and a
packed increment indexed by its type, polarity and code (zero unless EVT_ADDR_X). The
increments are four 16-bit lanes of one int64: kernel 0 and 1 (signed net counts), events
inside a kernel, and invalid events (x beyond the sensor, or a row beyond it). Lanes are
unpacked at each window change and every :data:`BLOCK` words, before any lane can overflow
(a word adds at most 12 events). An EVT_TIME_LOW that stays in the current window takes no
branch either (its low part is selected by a mask, the window tested by one unsigned
comparison; a division only when the window changes). The rarer words take plain branches, with the decoder's
word types, state layout, wrap rule and time helper (:mod:`~ebvs_cert.events.evt3`).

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

__all__ = ["BLOCK", "Evt3Tables", "evt3_count_table"]

#: Words between two unpackings of the lanes (a word adds at most 12 events to a lane).
BLOCK = 2048
_LANE_IN = np.int64(1) << 32
_LANE_BAD = np.int64(1) << 48
_ROW_PLAIN, _ROW_BAD = 0, 2048  # offsets in the code table: a row without kernels, a bad row
_CODE_BAD = 0x80
_ADDR_X_LANES = ADDR_X << 9  # offset of EVT_ADDR_X in the increment table: (type << 1 | pol) << 8
#: word types the hot loop reads without a branch (a bit per type)
_COMMON = np.uint64((1 << ADDR_Y) | (1 << ADDR_X) | (1 << TIME_LOW))


@dataclass(frozen=True)
class Evt3Tables:
    """Look-up tables of the table-driven EVT 3.0 kernel (at most two kernels)."""

    rows: np.ndarray   # uint64[2048]: y -> offset of its row in ``codes``
    codes: np.ndarray  # uint8: per row, 2048 pixel codes (kernel bits, or _CODE_BAD)
    lanes: np.ndarray  # uint64[8192]: (type << 1 | polarity) << 8 | code -> packed increment
    types: np.ndarray  # uint64[32]: [type] all ones for EVT_ADDR_Y, [16 + type] 1 for EVT_ADDR_X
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
        krows = np.flatnonzero(lut.any(axis=1))
        rows = np.full(2048, _ROW_BAD, np.int64)
        rows[:height] = _ROW_PLAIN
        rows[krows] = (np.arange(len(krows)) + 2) * 2048
        codes = np.zeros((len(krows) + 2, 2048), np.uint8)
        codes[:, width:] = _CODE_BAD
        codes[1, :] = _CODE_BAD
        codes[2:, :width] = lut[krows]
        lanes = np.zeros(16 * 512, np.int64)
        for pol in (0, 1):
            for code in range(256):
                if code & _CODE_BAD:
                    v = _LANE_BAD
                elif code:
                    sgn = 1 if pol else -1
                    v = _LANE_IN + sum(sgn << (16 * k) for k in range(2) if code >> k & 1)
                else:
                    v = 0
                lanes[_ADDR_X_LANES + pol * 256 + code] = v
        types = np.zeros(32, np.uint64)
        types[ADDR_Y] = np.uint64(0xFFFF_FFFF_FFFF_FFFF)
        types[16 + ADDR_X] = 1
        pop = np.array([bin(m).count("1") for m in range(4096)], np.uint8)
        return cls(rows.view(np.uint64), codes.ravel(), lanes.view(np.uint64), types, pop)


@numba.njit(inline="always")
def _unpack(acc):
    """The four lanes of a packed increment (kernel 0, kernel 1, inside, invalid)."""
    c0 = acc & 0xFFFF
    if c0 >= 0x8000:
        c0 -= 0x10000
    acc = (acc - c0) >> 16
    c1 = acc & 0xFFFF
    if c1 >= 0x8000:
        c1 -= 0x10000
    acc = (acc - c1) >> 16
    return c0, c1, acc & 0xFFFF, acc >> 16


# the kernel's rarely used state lives in memory (``rs``), so that the hot loop keeps its few
# values in registers: spilling them made every word wait on a store-to-load
_R_TH, _R_BX, _R_POL, _R_LOOPS, _R_BAD, _R_WIN, _R_WMAX, _R_IN, _R_LBAD, _R_NEED = range(10)


@numba.njit(inline="always")
def _flush(acc, rs, counts, nk):
    """Add the unpacked lanes of ``acc`` to the current window."""
    c0, c1, cin, cbad = _unpack(np.int64(acc))
    rs[_R_LBAD] += cbad
    if cin:
        win = rs[_R_WIN]
        counts[win, 0] += c0
        if nk > 1:
            counts[win, 1] += c1
        rs[_R_IN] += cin
        if win > rs[_R_WMAX]:
            rs[_R_WMAX] = win


@numba.njit(cache=True, nogil=True)
def evt3_count_table(words, start, st, width, tb_rows, codes, lanes, types, pop, W, counts, cs, nk, out):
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
    tb_rows, codes, lanes, types, pop : numpy.ndarray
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
    rs = np.zeros(10, np.int64)
    rs[_R_TH], rs[_R_BX], rs[_R_POL] = st[ST_TH], st[ST_BX], st[ST_POL]
    rs[_R_LOOPS], rs[_R_BAD] = st[ST_LOOPS], st[ST_BAD]
    win = (evt3_time(st[ST_LOOPS], st[ST_TH], st[ST_TL]) - t0) // W
    rs[_R_WIN] = win
    rs[_R_WMAX], rs[_R_IN] = cs[CS_WMAX], cs[CS_IN]
    roff = tb_rows[st[ST_Y] & 0x7FF]
    # the time in registers: its low part, its high part and wraps (hi), the current window's
    # start (wlo); an EVT_TIME_LOW that stays in the window takes no branch either
    tl = U(st[ST_TL])
    hi = U(evt3_time(st[ST_LOOPS], st[ST_TH], 0))
    wlo = U(t0 + win * W)
    uw = U(W)
    nx = U(0)
    acc = U(0)
    n_words = words.shape[0]
    stop = n_words
    j0 = start
    while j0 < n_words and stop == n_words:
        end = min(n_words, j0 + BLOCK)
        for j in range(U(j0), U(end)):  # unsigned: no wrap-around code on the indices
            w = U(words[j])
            typ = w >> U(12)
            low = w & U(0x7FF)
            # EVT_ADDR_Y sets the row, EVT_ADDR_X adds its increment, EVT_TIME_LOW sets the
            # low time part; none branches
            roff = roff ^ ((roff ^ tb_rows[low]) & types[typ])
            acc += lanes[((w >> U(11)) << U(8)) + U(codes[roff + low])]
            nx += types[U(16) + typ]
            ntl = tl ^ ((tl ^ (w & U(0xFFF))) & (U(0) - U(typ == U(TIME_LOW))))
            if ((_COMMON >> typ) & U(1)) & U((hi | ntl) - wlo < uw):  # one branch, rarely taken
                tl = ntl
                continue
            # a rare word (vector, time leaving the window, base x, other): plain branches
            wi, ti, ro = np.int64(w), np.int64(typ), np.int64(roff)
            low12 = wi & 0xFFF
            if ti == VECT_12 or ti == VECT_8:
                nb = 12 if ti == VECT_12 else 8
                msk = wi & (0xFFF if nb == 12 else 0xFF)
                bx = rs[_R_BX]
                if ro == _ROW_PLAIN and bx + nb <= width:
                    nx += U(pop[msk])
                else:
                    base = _ADDR_X_LANES + rs[_R_POL] * 256
                    for b in range(nb):
                        if (msk >> b) & 1:
                            x = bx + b
                            acc += lanes[base + (codes[ro + x] if x < 2048 else _CODE_BAD)]
                            nx += U(1)
                rs[_R_BX] = bx + nb
            elif ti == TIME_LOW or ti == TIME_HIGH:
                th, loops, itl = rs[_R_TH], rs[_R_LOOPS], np.int64(tl)
                if ti == TIME_LOW:
                    itl = low12
                else:
                    loops = wrap_loops(th, low12, loops, 1)
                    th = low12
                t = evt3_time(loops, th, itl)
                if t < t0:  # the general kernel reads this word again
                    stop = np.int64(j)
                    break
                nw = (t - t0) // W
                if nw >= counts.shape[0]:  # the caller grows the counts and calls again
                    rs[_R_NEED] = nw + 1
                    stop = np.int64(j)
                    break
                rs[_R_TH], rs[_R_LOOPS] = th, loops
                tl, hi = U(itl), U(evt3_time(loops, th, 0))
                if nw != rs[_R_WIN]:
                    _flush(acc, rs, counts, nk)
                    acc = U(0)
                    rs[_R_WIN] = nw
                    wlo = U(t0 + nw * W)
            elif ti == VECT_BASE_X:
                rs[_R_BX] = low12 & 0x7FF
                rs[_R_POL] = low12 >> 11
            elif is_ignored(ti):
                pass
            else:
                rs[_R_BAD] += 1
        _flush(acc, rs, counts, nk)
        acc = U(0)
        j0 = end
    y = st[ST_Y]
    for k in range(stop - 1, start - 1, -1):  # the row: the last EVT_ADDR_Y read, if any
        if words[k] >> 12 == ADDR_Y:
            y = np.int64(words[k]) & 0x7FF
            break
    st[ST_TH], st[ST_TL], st[ST_Y], st[ST_BX] = rs[_R_TH], np.int64(tl), y, rs[_R_BX]
    st[ST_POL], st[ST_LOOPS], st[ST_BAD] = rs[_R_POL], rs[_R_LOOPS], rs[_R_BAD] + rs[_R_LBAD]
    cs[CS_WMAX], cs[CS_OVERFLOW], cs[CS_IN] = rs[_R_WMAX], 0, rs[_R_IN]
    out[0], out[1], out[2] = np.int64(nx) - rs[_R_LBAD], stop, rs[_R_NEED]
