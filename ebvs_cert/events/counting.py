"""Per-window net event counts (ON minus OFF) inside pixel kernels: the runtime's hot path.

Windows are [t0 + k W, t0 + (k + 1) W) with t0 the first event's timestamp unless
given. For RAW files the decoding is fused with the counting (numba): no event
array is built at all. From decoded arrays a compiled loop counts, and a pure
numpy route (masks and bincount) gives identical results where numba is absent
or for checking.

Kernels are sensor pixel boxes (x0, y0, width, height); they may overlap (up
to 8), an event then counts in each.

EVT 3.0 files, the cameras' own format, take a table-driven kernel (up to two kernels:
EVT_ADDR_Y and EVT_ADDR_X words without a branch) and, on a machine with two cores, two
threads: the second derives the decoder state at its starting point without decoding
(_evt3_advance). The counts grow by the kernels stopping before a time word whose window
lies beyond them, so no chunk is ever counted twice.
"""

from __future__ import annotations

import csv
import os
import threading
from collections.abc import Iterable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np

from ..exceptions import EbvsError, EventFormatError
from .io import RawReader, open_events
from .types import KernelBox, kernel_lut

__all__ = ["CountResult", "count_file", "count_arrays", "count_arrays_numpy", "stream_count",
           "evt3_stream_count"]

@dataclass(frozen=True)
class CountResult:
    """Net counts per window (rows) and kernel (columns)."""

    window_us: int
    t0_us: int | None
    kernels: tuple[KernelBox, ...]
    net: np.ndarray
    events: int
    in_kernels: int
    before_t0: int
    corrupt: int

    def to_dict(self) -> dict[str, Any]:
        return {
            "window_us": self.window_us,
            "t0_us": self.t0_us,
            "kernels": [[k.x0, k.y0, k.width, k.height] for k in self.kernels],
            "net": self.net.tolist(),
            "events": self.events,
            "events_in_kernels": self.in_kernels,
            "events_before_t0": self.before_t0,
            "corrupt_words": self.corrupt,
        }

    def write_csv(self, path: str | os.PathLike) -> None:
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["window", "t_start_us"] + [f"kernel{k}" for k in range(len(self.kernels))])
            for i, row in enumerate(self.net):
                w.writerow([i, (self.t0_us or 0) + i * self.window_us, *row.tolist()])


# ---------------------------------------------------------------------- compiled kernels
@numba.njit(inline="always")
def _add_bits(counts, win, m, sgn, nk):
    """counts[win, k] += sgn for every kernel bit k set in the pixel's mask m."""
    for k in range(nk):
        if (m >> k) & 1:
            counts[win, k] += sgn


# counting state: [t0, have_t0, max_window, overflow, in_kernels, before_t0]
@numba.njit(cache=True)
def _count_event(t, x, y, p, lut, W, counts, cs, nk):
    if cs[1] == 0:
        cs[0] = t
        cs[1] = 1
    if t < cs[0]:
        cs[5] += 1
        return
    m = lut[y, x]
    if m == 0:
        return
    w = (t - cs[0]) // W
    if w >= counts.shape[0]:
        cs[3] = 1
        return
    if w > cs[2]:
        cs[2] = w
    _add_bits(counts, w, m, 1 if p else -1, nk)
    cs[4] += 1


@numba.njit(cache=True)
def _evt3_count_general(words, start, until_ready, st, width, height, lut, W, counts, cs, nk, out):
    """EVT 3.0 decode fused with counting, every case (any number of kernels, before the first
    time word, events before a given t0). The window index and the before-t0 test change only
    with the time words, the kernel row only with EVT_ADDR_Y, so an event costs a table look-up.

    Words ``start:`` are read; with ``until_ready`` it stops after the word that makes the
    table-driven kernel applicable (:func:`_ready`). It also stops before a time word whose
    window is beyond ``counts``. ``out`` = [events, next word, rows needed (0: none)]; the
    caller must give ``counts`` a row for the window current at ``start``."""
    th, tl, y, bx, pol, loops, have, bad = st[0], st[1], st[2], st[3], st[4], st[5], st[6], st[7]
    t0, have_t0, wmax, inside, before = cs[0], cs[1], cs[2], cs[4], cs[5]
    cap = counts.shape[0]
    n = 0
    t = (loops << 24) | (th << 12) | tl
    win = (t - t0) // W if have_t0 else 0
    early = have_t0 and t < t0
    yok = y < height
    flat = lut.ravel()
    roff = y * width if yok else 0
    overflow = False
    stop = words.shape[0]
    need = 0
    for i in range(start, words.shape[0]):
        w = np.int64(words[i])
        typ = w >> 12
        if typ == 0x2 or typ == 0x4 or typ == 0x5:  # EVT_ADDR_X (one event) or VECT_12 / VECT_8
            if typ == 0x2:
                nb, msk, x0, pp = 1, 1, w & 0x7FF, (w >> 11) & 1
            else:
                nb = 12 if typ == 0x4 else 8
                msk, x0, pp = w & (0xFFF if nb == 12 else 0xFF), bx, pol
                bx += nb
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
                    _add_bits(counts, win, m, 1 if pp else -1, nk)
                    inside += 1
                    if win > wmax:
                        wmax = win
            if overflow:
                break
        elif typ == 0x0:  # EVT_ADDR_Y
            y = w & 0x7FF
            yok = y < height
            if yok:
                roff = y * width
        elif typ == 0x6 or typ == 0x8:  # EVT_TIME_LOW / EVT_TIME_HIGH
            nth, nloops, ntl, nhave = th, loops, tl, have
            if typ == 0x6:
                ntl = w & 0xFFF
            else:
                nth = w & 0xFFF
                if have and nth < th and th - nth >= (1 << 11):
                    nloops += 1
                nhave = 1
            nt = (nloops << 24) | (nth << 12) | ntl
            if have_t0 and nt >= t0 and (nt - t0) // W >= cap:
                need = (nt - t0) // W + 1  # stop before this word: the caller grows the counts
                stop = i
                break
            th, tl, loops, have, t = nth, ntl, nloops, nhave, nt
            if have_t0:
                early = t < t0
                win = (t - t0) // W
        elif typ == 0x3:  # VECT_BASE_X
            bx = w & 0x7FF
            pol = (w >> 11) & 1
        elif typ == 0xA or typ == 0xE or typ == 0x7 or typ == 0xF:
            pass
        else:
            bad += 1
        if until_ready and have and have_t0 and not early:
            stop = i + 1
            break
    st[0], st[1], st[2], st[3], st[4], st[5], st[6], st[7] = th, tl, y, bx, pol, loops, have, bad
    cs[0], cs[1], cs[2], cs[3], cs[4], cs[5] = t0, have_t0, wmax, 1 if overflow else 0, inside, before
    out[0], out[1], out[2] = n, stop, need


# ---------------------------------------------------------------- EVT 3.0, table-driven kernel
# Most words are EVT_ADDR_Y / EVT_ADDR_X pairs in an order no branch predictor can follow, so
# the kernel below treats both without a branch: every word looks up its row, its pixel code
# and a packed increment indexed by its type, polarity and code (zero unless EVT_ADDR_X). The
# increments are four 16-bit lanes of one int64: kernel 0 and 1 (signed net counts), events
# inside a kernel, and invalid events (x beyond the sensor, or a row beyond it). Lanes are
# unpacked at each window change and every _BLOCK words, before any lane can overflow (a
# word adds at most 12 events).
_BLOCK = 2048
_LANE_IN = np.int64(1) << 32
_LANE_BAD = np.int64(1) << 48
_ROW_PLAIN, _ROW_BAD = 0, 2048  # offsets in the code table: a row without kernels, a bad row
_CODE_BAD = 0x80
_ADDR_X_LANES = 0x2 << 9  # offset of EVT_ADDR_X in the increment table: (type << 1 | pol) << 8


@dataclass(frozen=True)
class _Evt3Tables:
    """Look-up tables of the table-driven EVT 3.0 kernel (at most two kernels)."""

    rows: np.ndarray   # uint64[2048]: y -> offset of its row in ``codes``
    codes: np.ndarray  # uint8: per row, 2048 pixel codes (kernel bits, or _CODE_BAD)
    lanes: np.ndarray  # uint64[8192]: (type << 1 | polarity) << 8 | code -> packed increment
    types: np.ndarray  # uint64[32]: [type] all ones for EVT_ADDR_Y, [16 + type] 1 for EVT_ADDR_X
    pop: np.ndarray    # uint8[4096]: popcount of a vector word's mask

    @classmethod
    def build(cls, lut: np.ndarray) -> _Evt3Tables:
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
        types[0x0] = np.uint64(0xFFFF_FFFF_FFFF_FFFF)
        types[16 + 0x2] = 1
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


# the table kernel's rarely used state lives in memory (``rs``), so that the hot loop keeps
# its few values in registers: spilling them made every word wait on a store-to-load
_R_TH, _R_TL, _R_BX, _R_POL, _R_LOOPS, _R_BAD, _R_WIN, _R_WMAX, _R_IN, _R_LBAD, _R_NEED = range(11)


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


@numba.njit(cache=True)
def _evt3_count_table(words, start, st, width, tb_rows, codes, lanes, types, pop, W, counts, cs, nk, out):
    """The steady-state kernel: needs a time word seen, t0 known, at most two kernels, and a
    row of ``counts`` for the current window. Stops at a time word that would put events
    before t0 (the general kernel takes over there) or beyond ``counts``. Same state,
    results and ``out`` as :func:`_evt3_count_general`."""
    U = np.uint64
    t0 = cs[0]
    rs = np.zeros(11, np.int64)
    rs[_R_TH], rs[_R_TL], rs[_R_BX], rs[_R_POL], rs[_R_LOOPS], rs[_R_BAD] = st[0], st[1], st[3], st[4], st[5], st[7]
    rs[_R_WIN] = (((st[5] << 24) | (st[0] << 12) | st[1]) - t0) // W
    rs[_R_WMAX], rs[_R_IN] = cs[2], cs[4]
    roff = tb_rows[st[2] & 0x7FF]
    nx = U(0)
    acc = U(0)
    n_words = words.shape[0]
    stop = n_words
    j0 = start
    while j0 < n_words and stop == n_words:
        end = min(n_words, j0 + _BLOCK)
        for j in range(U(j0), U(end)):  # unsigned: no wrap-around code on the indices
            w = U(words[j])
            typ = w >> U(12)
            low = w & U(0x7FF)
            # EVT_ADDR_Y sets the row, EVT_ADDR_X adds its increment; neither branches
            roff = roff ^ ((roff ^ tb_rows[low]) & types[typ])
            acc += lanes[((w >> U(11)) << U(8)) + U(codes[roff + low])]
            nx += types[U(16) + typ]
            if (typ | U(0x2)) == U(0x2):
                continue
            # a rare word (vector, time, base x, other): plain branches, state in ``rs``
            wi, ti, ro = np.int64(w), np.int64(typ), np.int64(roff)
            low12 = wi & 0xFFF
            if ti == 0x4 or ti == 0x5:
                nb = 12 if ti == 0x4 else 8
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
            elif ti == 0x6 or ti == 0x8:
                th, loops, tl = rs[_R_TH], rs[_R_LOOPS], rs[_R_TL]
                if ti == 0x6:
                    tl = low12
                else:
                    if low12 < th and th - low12 >= (1 << 11):
                        loops += 1
                    th = low12
                t = (loops << 24) | (th << 12) | tl
                if t < t0:  # the general kernel reads this word again
                    stop = np.int64(j)
                    break
                nw = (t - t0) // W
                if nw >= counts.shape[0]:  # the caller grows the counts and calls again
                    rs[_R_NEED] = nw + 1
                    stop = np.int64(j)
                    break
                rs[_R_TH], rs[_R_LOOPS], rs[_R_TL] = th, loops, tl
                if nw != rs[_R_WIN]:
                    _flush(acc, rs, counts, nk)
                    acc = U(0)
                    rs[_R_WIN] = nw
            elif ti == 0x3:
                rs[_R_BX] = low12 & 0x7FF
                rs[_R_POL] = low12 >> 11
            elif ti == 0xA or ti == 0xE or ti == 0x7 or ti == 0xF:
                pass
            else:
                rs[_R_BAD] += 1
        _flush(acc, rs, counts, nk)
        acc = U(0)
        j0 = end
    y = st[2]
    for k in range(stop - 1, start - 1, -1):  # the row: the last EVT_ADDR_Y read, if any
        if words[k] >> 12 == 0x0:
            y = np.int64(words[k]) & 0x7FF
            break
    st[0], st[1], st[2], st[3], st[4], st[5], st[7] = (rs[_R_TH], rs[_R_TL], y, rs[_R_BX], rs[_R_POL], rs[_R_LOOPS],
                                                       rs[_R_BAD] + rs[_R_LBAD])
    cs[2], cs[3], cs[4] = rs[_R_WMAX], 0, rs[_R_IN]
    out[0], out[1], out[2] = np.int64(nx) - rs[_R_LBAD], stop, rs[_R_NEED]


@numba.njit(inline="always")
def _ready(st, cs):
    """The table-driven kernel applies: a time word seen, t0 known, the time not before it."""
    if not (st[6] and cs[1]):
        return False
    return ((st[5] << 24) | (st[0] << 12) | st[1]) >= cs[0]


@numba.njit(cache=True, nogil=True)
def _evt3_count(words, start, st, width, height, lut, W, counts, cs, nk, rows, codes, lanes, types, pop, out):
    """EVT 3.0 decode fused with counting of ``words[start:]``: the table-driven kernel
    wherever it applies, the general one elsewhere. ``out`` = [events, next word, rows
    needed]: with rows needed > 0 the caller grows ``counts`` and calls again from next word."""
    n = 0
    i = start
    general = False  # the table kernel stopped at a time word before t0: the general one reads it
    while i < words.shape[0]:
        if nk <= 2 and not general and _ready(st, cs):
            _evt3_count_table(words, i, st, width, rows, codes, lanes, types, pop, W, counts, cs, nk, out)
            general = out[1] < words.shape[0] and out[2] == 0
        else:
            _evt3_count_general(words, i, nk <= 2, st, width, height, lut, W, counts, cs, nk, out)
            general = False
        n += out[0]
        i = out[1]
        if cs[3] or out[2]:
            break
    out[0], out[1] = n, i


@numba.njit(inline="always")
def _advance_time_high(words, th, loops, have):
    for i in range(words.shape[0]):
        w = np.int64(words[i])
        if w >> 12 == 0x8:
            nth = w & 0xFFF
            if have and nth < th and th - nth >= (1 << 11):
                loops += 1
            th = nth
            have = 1
    return th, loops, have


@numba.njit(cache=True, nogil=True)
def _evt3_advance(words, st, new):
    """The decoder state after ``words`` without decoding them, into ``new`` (its invalid-word
    count 0). Blocks of 256 words are first tested by a vectorised count; only blocks holding
    an EVT_TIME_HIGH (the 24-bit wrap needs each of them) are read word by word. The last
    EVT_TIME_LOW, EVT_ADDR_Y and VECT_BASE_X (with the vector words after it) are found
    backward."""
    th, tl, y, bx, pol, loops, have = st[0], st[1], st[2], st[3], st[4], st[5], st[6]
    n = words.shape[0]
    n_base = 0
    full = n // 256
    for blk in range(full):
        v = words[blk * 256:(blk + 1) * 256]
        h_th = 0
        h_bx = 0
        for i in range(256):  # fixed trip count: vectorised
            h_th += (v[i] >> 12) == 0x8
            h_bx += (v[i] >> 12) == 0x3
        n_base += h_bx
        if h_th:
            th, loops, have = _advance_time_high(v, th, loops, have)
    rest = words[full * 256:]
    th, loops, have = _advance_time_high(rest, th, loops, have)
    for i in range(rest.shape[0]):
        n_base += (rest[i] >> 12) == 0x3
    inc = 0
    need_tl, need_y, need_bx = True, True, n_base > 0
    for i in range(n - 1, -1, -1):
        if not (need_tl or need_y or need_bx):
            break
        w = np.int64(words[i])
        typ = w >> 12
        if typ == 0x6 and need_tl:
            tl, need_tl = w & 0xFFF, False
        elif typ == 0x0 and need_y:
            y, need_y = w & 0x7FF, False
        elif need_bx and (typ == 0x4 or typ == 0x5):
            inc += 12 if typ == 0x4 else 8
        elif need_bx and typ == 0x3:
            bx, pol, need_bx = w & 0x7FF, (w >> 11) & 1, False
    if n_base == 0:  # no VECT_BASE_X: every vector word moves the base on
        for i in range(n):
            typ = words[i] >> 12
            inc += 12 * (typ == 0x4) + 8 * (typ == 0x5)
    new[0], new[1], new[2], new[3], new[4], new[5], new[6], new[7] = th, tl, y, bx + inc, pol, loops, have, 0

@numba.njit(cache=True)
def _evt2_count(words, st, width, height, lut, W, counts, cs, nk):
    th, have, bad = st[0], st[1], st[2]
    n = 0
    for i in range(words.shape[0]):
        w = np.int64(words[i])
        typ = w >> 28
        if typ == 0x8:
            th = w & 0xFFFFFFF
            have = 1
        elif typ == 0x0 or typ == 0x1:
            x = (w >> 11) & 0x7FF
            y = w & 0x7FF
            if have and x < width and y < height:
                _count_event((th << 6) | ((w >> 22) & 0x3F), x, y, typ, lut, W, counts, cs, nk)
                n += 1
            else:
                bad += 1
        elif typ == 0xA or typ == 0xE or typ == 0xF:
            pass
        else:
            bad += 1
        if cs[3]:
            break
    st[0], st[1], st[2] = th, have, bad
    return n


@numba.njit(cache=True)
def _arrays_count(t, x, y, p, lut, W, counts, cs, nk):
    """Counting of decoded events; the window index follows the (sorted) time by boundary steps."""
    t0, have_t0, wmax, inside, before = cs[0], cs[1], cs[2], cs[4], cs[5]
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
            cs[3] = 1
            done = i
            break
        _add_bits(counts, win, m, 1 if p[i] > 0 else -1, nk)
        inside += 1
        if win > wmax:
            wmax = win
    cs[0], cs[1], cs[2], cs[4], cs[5] = t0, have_t0, wmax, inside, before
    return done


@numba.njit(cache=True)
def stream_count(t, x, y, p, lut, t0, W, counts, totals, nk):
    """Counts of one chunk into windows relative to t0 (row 0 = [t0, t0 + W)); events before
    t0 are returned as the second value, events outside the buffer would be a bug (sized by
    the caller from the chunk's largest time)."""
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
            _add_bits(counts, w, m, 1 if p[i] > 0 else -1, nk)
    return before


@numba.njit(cache=True)
def _evt3_time_span(words, st):
    """Largest event timestamp a chunk reaches (the state is not modified)."""
    th, tl, loops, have = st[0], st[1], st[5], st[6]
    t = (loops << 24) | (th << 12) | tl
    tmax = t
    for i in range(words.shape[0]):
        w = np.int64(words[i])
        typ = w >> 12
        if typ == 0x8:
            nth = w & 0xFFF
            if have and nth < th and th - nth >= (1 << 11):
                loops += 1
            th = nth
            have = 1
        elif typ == 0x6:
            tl = w & 0xFFF
        elif typ == 0x2 or typ == 0x4 or typ == 0x5:
            t = (loops << 24) | (th << 12) | tl
            if t > tmax:
                tmax = t
    return tmax


@numba.njit(cache=True)
def evt3_stream_count(words, st, width, height, lut, base, W, counts, totals, nk, info):
    """EVT 3.0 words of one chunk straight into windows relative to ``base`` (row 0 = [base,
    base + W)); ``info`` = [n_events, before_base, last_t, max_gap, gap_start, have_last, now].
    ``now`` is a lower bound of the stream time: after EVT_TIME_HIGH alone the low part is
    taken as 0 (the decoder keeps the old low part for events, as OpenEB does, which can run
    ahead of the true time until the next EVT_TIME_LOW). The caller sizes ``counts`` from
    :func:`_evt3_time_span`.

    The time, hence the window, the before-base test and the gap, changes only with the time
    words: an event compares its time with the last event's (equal for most), and the
    window's total is kept in a register until the window changes."""
    th, tl, y, bx, pol, loops, have, bad = st[0], st[1], st[2], st[3], st[4], st[5], st[6], st[7]
    n, before, last_t, max_gap, gap_start, have_last, now = info[0], info[1], info[2], info[3], info[4], info[5], info[6]
    flat = lut.ravel()
    yok = y < height
    roff = y * width if yok else 0
    t = (loops << 24) | (th << 12) | tl
    win = (t - base) // W
    early = t < base
    cap = counts.shape[0]
    wmax = 0
    tot = 0  # events of window ``win`` not yet added to ``totals``
    for i in range(words.shape[0]):
        w = np.int64(words[i])
        typ = w >> 12
        if typ == 0x2 or typ == 0x4 or typ == 0x5:
            if typ == 0x2:
                nb, msk, x0, pp = 1, 1, w & 0x7FF, (w >> 11) & 1
            else:
                nb = 12 if typ == 0x4 else 8
                msk, x0, pp = w & (0xFFF if nb == 12 else 0xFF), bx, pol
                bx += nb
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
                    _add_bits(counts, win, m, 1 if pp else -1, nk)
        elif typ == 0x0:
            y = w & 0x7FF
            yok = y < height
            if yok:
                roff = y * width
        elif typ == 0x6 or typ == 0x8:
            if typ == 0x6:
                tl = w & 0xFFF
            else:
                nth = w & 0xFFF
                if have and nth < th and th - nth >= (1 << 11):
                    loops += 1
                th = nth
                have = 1
            t = (loops << 24) | (th << 12) | tl
            nw = (t - base) // W
            if nw != win:
                if tot:
                    totals[win] += tot
                    tot = 0
                win = nw
            early = t < base
            lower = t if typ == 0x6 else (loops << 24) | (th << 12)
            if lower > now:
                now = lower
        elif typ == 0x3:
            bx = w & 0x7FF
            pol = (w >> 11) & 1
        elif typ == 0xA or typ == 0xE or typ == 0x7 or typ == 0xF:
            pass
        else:
            bad += 1
    if tot:
        totals[win] += tot
    st[0], st[1], st[2], st[3], st[4], st[5], st[6], st[7] = th, tl, y, bx, pol, loops, have, bad
    info[0], info[1], info[2], info[3], info[4], info[5], info[6] = (n, before, last_t, max_gap, gap_start,
                                                                    have_last, now)
    return wmax


_FUSED = {"evt2": (_evt2_count, 3)}  # EVT 3.0 has its own driver, _run_fused_evt3
_FUSED_FORMATS = ("evt3", *_FUSED)


def _grow(counts: np.ndarray, need: int) -> np.ndarray:
    new = np.zeros((max(need + 1, 2 * counts.shape[0]), counts.shape[1]), counts.dtype)
    new[: counts.shape[0]] = counts
    return new


class _Evt3Lane:
    """Counts and counting state of one thread of the EVT 3.0 pass (windows are absolute:
    the lanes' counts add up)."""

    def __init__(self, nk: int, t0_us: int | None, window_us: int, reader: RawReader, lut, tb) -> None:
        self.counts = np.zeros((1024, nk), np.int64)
        self.cs = np.array([0 if t0_us is None else t0_us, 0 if t0_us is None else 1, -1, 0, 0, 0], np.int64)
        self.W = window_us
        self.args = (reader.width, reader.height, lut)
        self.tables = (tb.rows, tb.codes, tb.lanes, tb.types, tb.pop)
        self.out = np.zeros(3, np.int64)

    def run(self, words, st) -> int:
        """Count ``words`` from state ``st`` (updated); returns the number of events."""
        if self.cs[1]:  # the counts need a row for the window current at the start
            t = (int(st[5]) << 24) | (int(st[0]) << 12) | int(st[1])
            if t >= self.cs[0] and (t - self.cs[0]) // self.W >= self.counts.shape[0]:
                self.counts = _grow(self.counts, (t - int(self.cs[0])) // self.W + 1)
        n, i, out = 0, 0, self.out
        while True:
            _evt3_count(words, i, st, *self.args, self.W, self.counts, self.cs, self.counts.shape[1],
                        *self.tables, out)
            n += int(out[0])
            if self.cs[3]:  # cannot happen: the kernels stop before leaving the counts
                raise EbvsError("internal error: EVT 3.0 counts overran their rows")
            if not out[2]:
                return n
            self.counts = _grow(self.counts, int(out[2]))
            i = int(out[1])


def _pread_words(fd: int, buf: np.ndarray, offset: int) -> tuple[np.ndarray, int]:
    """Read up to ``buf``'s size at ``offset`` into it: (read-only view of the whole words,
    bytes read). Positional reads, so two threads can read one file; reused buffers, so no
    page faults and no unmapping per chunk."""
    mv = memoryview(buf).cast("B")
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


def _run_fused_evt3(reader: RawReader, lut, window_us, t0_us, nk, threads):
    """EVT 3.0 files. With two threads the file is cut in two (see :class:`_Cut`): the first
    thread counts the first part; the second derives the state at the cut with
    :func:`_evt3_advance` (no decoding) and counts the rest. Results do not depend on the
    number of threads: the state the first thread decodes up to the cut is checked against
    the derived one."""
    tb = _Evt3Tables.build(lut)
    lanes = [_Evt3Lane(nk, t0_us, window_us, reader, lut, tb) for _ in range(2)]
    step = reader.chunk_bytes - reader.chunk_bytes % 2
    start = reader.header.size
    end = os.path.getsize(reader.path)
    two = threads > 1 and end - start >= 4 * step
    cut = _Cut(start, end)
    fd = os.open(reader.path, os.O_RDONLY)
    t0_known = threading.Event()
    trailing = [0]

    def read(buf, pos):
        words, got = _pread_words(fd, buf[: (min(step, end - pos) + 1) // 2], pos)
        if pos + got >= end:
            trailing[0] = got % 2
        return words, got

    def first(st):
        buf = np.empty(step // 2, np.uint16)
        events, pos = 0, start
        while cut.claim(pos, step):
            words, got = read(buf, pos)
            if got == 0:
                break
            pos += got
            events += lanes[0].run(words, st)
            if lanes[0].cs[1]:
                t0_known.set()
        return events

    def second():
        buf = np.empty(step // 2, np.uint16)
        st, nxt = np.zeros(8, np.int64), np.zeros(8, np.int64)
        pos = start
        while not cut.offer(pos):
            words, got = read(buf, pos)
            if got == 0:
                return None  # no cut: the first thread counts everything
            pos += got
            _evt3_advance(words, st, nxt)
            nxt[7] = st[7]
            st[:] = nxt
        at_cut = st.copy()
        t0_known.wait()
        if lanes[0].cs[1]:
            lanes[1].cs[0], lanes[1].cs[1] = lanes[0].cs[0], 1
        events = 0
        while pos < end:
            words, got = read(buf, pos)
            if got == 0:
                break
            pos += got
            events += lanes[1].run(words, st)
        return at_cut, st, events

    st = np.zeros(8, np.int64)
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
                if not np.array_equal(at_cut[:7], st[:7]):
                    raise EbvsError(f"internal error: EVT 3.0 state derived {at_cut[:7]} != decoded {st[:7]}")
                events += n2
                st2[7] += st[7]
                st = st2
        else:
            events = first(st)
    finally:
        os.close(fd)
    reader.stats.trailing_bytes = trailing[0]
    reader.stats.corrupt = int(st[7])
    c0, c1 = lanes[0].cs, lanes[1].cs
    t0 = int(c0[0]) if c0[1] else (int(c1[0]) if c1[1] else None)
    rows = max(lanes[0].counts.shape[0], lanes[1].counts.shape[0])
    counts = np.zeros((rows, nk), np.int64)
    for ln in lanes:
        counts[: ln.counts.shape[0]] += ln.counts
    wmax = max(c0[2], c1[2])
    return counts[: wmax + 1], t0, events, int(c0[4] + c1[4]), int(c0[5] + c1[5])


def _run_fused(reader: RawReader, lut, window_us, t0_us, nk, threads=1):
    if reader.format == "evt3":
        return _run_fused_evt3(reader, lut, window_us, t0_us, nk, threads)
    fn, nstate = _FUSED[reader.format]
    st = np.zeros(nstate, np.int64)
    cs = np.array([0 if t0_us is None else t0_us, 0 if t0_us is None else 1, -1, 0, 0, 0], np.int64)
    counts = np.zeros((1024, nk), np.int64)
    events = 0
    for words in reader.word_chunks():
        while True:
            st_save, cs_save, counts_save = st.copy(), cs.copy(), counts.copy()
            n = fn(words, st, reader.width, reader.height, lut, window_us, counts, cs, nk)
            if not cs[3]:
                events += n
                break
            # a window beyond the array: grow and re-run this chunk from its saved state
            st, cs = st_save, cs_save
            counts = _grow(counts_save, counts_save.shape[0] * 2)
    reader.stats.corrupt = int(st[-1])
    return counts[: cs[2] + 1], (int(cs[0]) if cs[1] else None), events, int(cs[4]), int(cs[5])


def count_arrays(t, x, y, p, lut: np.ndarray, window_us: int, t0_us: int | None = None,
                 state: np.ndarray | None = None, counts: np.ndarray | None = None):
    """Compiled counting of decoded events; returns (counts, state) to continue on the next chunk."""
    nk = int(np.max([int(v).bit_length() for v in np.unique(lut)]))
    cs = state if state is not None else np.array(
        [0 if t0_us is None else t0_us, 0 if t0_us is None else 1, -1, 0, 0, 0], np.int64)
    counts = counts if counts is not None else np.zeros((1024, max(nk, 1)), np.int64)
    # the fields are used as they come (any integer type, strided views of a structured
    # array included): converting them would copy every event once more
    start = 0
    while start < len(t):
        cs[3] = 0
        done = _arrays_count(t[start:], x[start:], y[start:], p[start:], lut, window_us, counts, cs, counts.shape[1])
        if cs[3]:
            counts = _grow(counts, counts.shape[0] * 2)
            start += done  # the event that overflowed is re-counted after growing
        else:
            break
    cs[3] = 0
    return counts, cs


def count_arrays_numpy(events: np.ndarray, kernels: Sequence[KernelBox], window_us: int,
                       t0_us: int | None = None) -> tuple[np.ndarray, int | None]:
    """Reference route: masks and bincount (the numpy baseline of the benchmarks).

    Rows run up to the last window holding an event of some kernel, as in the compiled route.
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


def count_file(path: str | os.PathLike, kernels: Iterable[KernelBox], window_us: int,
               t0_us: int | None = None, method: str = "fused", chunk_bytes: int = 1 << 20,
               threads: int | None = None) -> CountResult:
    """Net counts per window of an event file.

    ``method``: "fused" (decode and count in one compiled pass, RAW EVT 3.0 / 2.0), "compiled"
    (decode, then the compiled counter) or "numpy" (decode, then masks and bincount).
    ``threads``: the fused EVT 3.0 pass splits the file between two threads (default: two
    where the machine has them); the results do not depend on it.
    """
    kernels = tuple(kernels)
    if not isinstance(window_us, (int, np.integer)) or window_us <= 0:
        raise EventFormatError(f"window must be a positive number of microseconds, got {window_us!r}")
    reader = open_events(path, chunk_bytes=chunk_bytes)
    if reader.width is None:
        raise EventFormatError(f"{path}: sensor size unknown; needed to place the kernels")
    lut = kernel_lut(kernels, reader.width, reader.height)
    nk = len(kernels)
    if method == "fused" and isinstance(reader, RawReader) and reader.format in _FUSED_FORMATS:
        threads = min(2, os.cpu_count() or 1) if threads is None else int(threads)
        counts, t0, events, inside, before = _run_fused(reader, lut, int(window_us), t0_us, nk, threads)
        return CountResult(int(window_us), t0, kernels, counts, events, inside, before, reader.stats.corrupt)
    if method not in ("fused", "compiled", "numpy"):
        raise EventFormatError(f"unknown counting method {method!r}")
    if method == "numpy":
        chunks = [ev for ev in reader if len(ev)]
        ev = np.concatenate(chunks) if chunks else np.empty(0, dtype=np.dtype([("t", "<i8"), ("x", "<u2"),
                                                                                ("y", "<u2"), ("p", "i1")]))
        counts, t0 = count_arrays_numpy(ev, kernels, int(window_us), t0_us)
        after = ev["t"] >= t0 if t0 is not None else np.zeros(len(ev), bool)
        inside = int((lut[ev["y"][after], ev["x"][after]] != 0).sum())
        return CountResult(int(window_us), t0, kernels, counts, len(ev), inside, int((~after).sum()),
                           reader.stats.corrupt)
    state, counts, events = None, None, 0
    for ev in reader:
        if not len(ev):
            continue
        counts, state = count_arrays(ev["t"], ev["x"], ev["y"], ev["p"], lut, int(window_us), t0_us,
                                     state, counts)
        events += len(ev)
    if state is None:
        return CountResult(int(window_us), t0_us, kernels, np.zeros((0, nk), np.int64), 0, 0, 0,
                           reader.stats.corrupt)
    return CountResult(int(window_us), int(state[0]) if state[1] else None, kernels,
                       counts[: state[2] + 1, :nk], events, int(state[4]), int(state[5]), reader.stats.corrupt)
