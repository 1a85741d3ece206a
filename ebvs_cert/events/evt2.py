"""EVT 2.0 and EVT 2.1 (Prophesee RAW, older sensors): the word rules, decoders and the fused counter.

EVT 2.0 words are little-endian 32-bit, the type in the top 4 bits: CD_OFF (0x0) and CD_ON
(0x1) carry the 6 low bits of the timestamp (bits 22-27), x (bits 11-21) and y (bits 0-10);
EVT_TIME_HIGH (0x8) carries the 28 high bits; EXT_TRIGGER (0xA), OTHERS (0xE) and CONTINUED
(0xF) carry no CD event; other types are corrupt. EVT 2.1 words are 64-bit: the same types,
a CD word holding a 32-pixel mask (low 32 bits) from x (bits 43-53) on, in row y (bits
32-42), the 6 low time bits at 54-59; EVT_TIME_HIGH its 28 bits at 32-59. Events before the
first EVT_TIME_HIGH or outside the sensor are corrupt.

Decoder state (int64, carried across chunks): ``[t_high, have_time, corrupt]``.

Examples
--------
>>> import numpy as np
>>> st = np.zeros(N_STATE2, np.int64)
>>> words = np.array([0x8000_0002, 0x1 << 28 | 5 << 22 | 7 << 11 | 3], np.uint32)
>>> words.flags.writeable = False  # read-only words, as the readers pass (one compiled version)
>>> t, x, y, p = (np.zeros(2, np.int64) for _ in range(4))
>>> int(evt2_decode(words, st, 640, 480, t, x, y, p)), int(t[0]), int(x[0]), int(y[0]), int(p[0])
(1, 133, 7, 3, 1)
"""

from __future__ import annotations

import numba
import numpy as np

from .windows import CS_OVERFLOW, count_event

__all__ = ["CD_OFF", "CD_ON", "TIME_HIGH2", "N_STATE2", "evt2_step", "evt2_decode", "evt21_decode",
           "evt2_count"]

CD_OFF = 0x0
CD_ON = 0x1
TIME_HIGH2 = 0x8
N_STATE2 = 3
_EXT_TRIGGER, _OTHERS, _CONTINUED = 0xA, 0xE, 0xF


@numba.njit(inline="always")
def _is_ignored(typ):
    return typ == _EXT_TRIGGER or typ == _OTHERS or typ == _CONTINUED


@numba.njit(inline="always")
def evt2_step(w, th, have):
    """Read one EVT 2.0 word.

    Parameters
    ----------
    w : int
        The word (as int64).
    th, have : int
        Time high part and whether one was seen, before the word.

    Returns
    -------
    th, have : int
        After the word.
    kind : int
        1: a CD event (valid or not, the caller checks ``have`` and the sensor), 2: corrupt,
        0: anything else.
    t, x, y, p : int
        The event's time [us], pixel and polarity (1 ON, 0 OFF) for kind 1.
    """
    typ = w >> 28
    if typ == CD_OFF or typ == CD_ON:
        return th, have, 1, (th << 6) | ((w >> 22) & 0x3F), (w >> 11) & 0x7FF, w & 0x7FF, typ
    if typ == TIME_HIGH2:
        return w & 0xFFFFFFF, 1, 0, 0, 0, 0, 0
    if _is_ignored(typ):
        return th, have, 0, 0, 0, 0, 0
    return th, have, 2, 0, 0, 0, 0


@numba.njit(cache=True)
def evt2_decode(words, st, width, height, out_t, out_x, out_y, out_p):
    """Decode EVT 2.0 words, the state carried across chunks.

    Parameters
    ----------
    words : numpy.ndarray
        uint32 words.
    st : numpy.ndarray
        int64 state ``[t_high, have_time, corrupt]`` (updated).
    width, height : int
        Sensor size [px].
    out_t, out_x, out_y, out_p : numpy.ndarray
        int64 outputs, one per word at least.

    Returns
    -------
    int
        Number of events written.
    """
    n = 0
    th, have, bad = st[0], st[1], st[2]
    for i in range(words.shape[0]):
        th, have, kind, t, x, y, p = evt2_step(np.int64(words[i]), th, have)
        if kind == 1:
            if have and x < width and y < height:
                out_t[n], out_x[n], out_y[n], out_p[n] = t, x, y, p
                n += 1
            else:
                bad += 1
        elif kind == 2:
            bad += 1
    st[0], st[1], st[2] = th, have, bad
    return n


@numba.njit(cache=True)
def evt2_count(words, st, width, height, lut, W, counts, cs, nk):
    """EVT 2.0 decode fused with counting; stops at an event beyond ``counts`` (overflow set).

    Parameters
    ----------
    words : numpy.ndarray
        uint32 words.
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
        Counting state (:mod:`~ebvs_cert.events.windows`, modified).
    nk : int
        Number of kernels.

    Returns
    -------
    int
        Events read.
    """
    th, have, bad = st[0], st[1], st[2]
    n = 0
    for i in range(words.shape[0]):
        th, have, kind, t, x, y, p = evt2_step(np.int64(words[i]), th, have)
        if kind == 1:
            if have and x < width and y < height:
                count_event(t, x, y, p, lut, W, counts, cs, nk)
                n += 1
            else:
                bad += 1
        elif kind == 2:
            bad += 1
        if cs[CS_OVERFLOW]:
            break
    st[0], st[1], st[2] = th, have, bad
    return n


@numba.njit(cache=True)
def evt21_decode(words, st, width, height, out_t, out_x, out_y, out_p):
    """Decode EVT 2.1 words (64-bit, 32-pixel masks), the state carried across chunks.

    Parameters
    ----------
    words : numpy.ndarray
        uint64 words.
    st : numpy.ndarray
        int64 state ``[t_high, have_time, corrupt]`` (updated).
    width, height : int
        Sensor size [px].
    out_t, out_x, out_y, out_p : numpy.ndarray
        int64 outputs, 32 per word at least.

    Returns
    -------
    int
        Number of events written.
    """
    n = 0
    th, have, bad = st[0], st[1], st[2]
    for i in range(words.shape[0]):
        w = words[i]
        typ = np.int64(w >> np.uint64(60))
        if typ == TIME_HIGH2:
            th = np.int64((w >> np.uint64(32)) & np.uint64(0xFFFFFFF))
            have = 1
        elif typ == CD_OFF or typ == CD_ON:
            ts = np.int64((w >> np.uint64(54)) & np.uint64(0x3F))
            x0 = np.int64((w >> np.uint64(43)) & np.uint64(0x7FF))
            y = np.int64((w >> np.uint64(32)) & np.uint64(0x7FF))
            m = np.int64(w & np.uint64(0xFFFFFFFF))
            for b in range(32):
                if (m >> b) & 1:
                    x = x0 + b
                    if have and x < width and y < height:
                        out_t[n] = (th << 6) | ts
                        out_x[n], out_y[n], out_p[n] = x, y, typ
                        n += 1
                    else:
                        bad += 1
        elif _is_ignored(typ):
            pass
        else:
            bad += 1
    st[0], st[1], st[2] = th, have, bad
    return n
