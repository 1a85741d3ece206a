"""The EVT 3.0 core: word types, decoder state, the time rules and one per-word step.

EVT 3.0 (Prophesee RAW, the format an EVK4 records by default) is a stream of little-endian
16-bit words, the type in the top 4 bits:

========================  ====  ==========================================================
word                      type  payload
========================  ====  ==========================================================
EVT_ADDR_Y                0x0   row y (11 bits)
EVT_ADDR_X                0x2   column x (11 bits), polarity in bit 11 (1 = ON): one event
VECT_BASE_X               0x3   base column (11 bits) and polarity of the vector words
VECT_12                   0x4   12-bit mask: events at base x + b for each set bit b
VECT_8                    0x5   8-bit mask, likewise; both move the base on by 12 / 8
EVT_TIME_LOW              0x6   the 12 low bits of the 24-bit timestamp [us]
CONTINUED_4, CONTINUED_12 0x7,  payload of the words before (not CD events)
                          0xF
EVT_TIME_HIGH             0x8   the 12 high bits of the 24-bit timestamp
EXT_TRIGGER, OTHERS       0xA,  not CD events
                          0xE
========================  ====  ==========================================================

Every other type is a corrupt word. An event's time is ``loops << 24 | high << 12 | low``:
the 24-bit timestamp wraps every 2^24 us, and only a drop of EVT_TIME_HIGH by at least 2^11
is a wrap (real streams repeat EVT_TIME_HIGH and step EVT_TIME_LOW back by a few us, as
OpenEB decodes them). Events before the first EVT_TIME_HIGH, or outside the sensor, are
counted as corrupt.

Every decoder and counter of the package reads words with :func:`evt3_step` (inlined by
numba, so sharing it costs nothing), except the branch-free table kernel and the advance
pass, which share the constants, the state layout and :func:`evt3_time`.

Note for developers: numba's on-disk cache (``cache=True``) keys a kernel on its own source
file only. After editing an inlined helper here, delete ``ebvs_cert/events/__pycache__/*.nb[ic]``
(or set ``NUMBA_CACHE_DIR`` to a fresh directory), or the kernels of the other modules keep
the old code.

Examples
--------
>>> import numpy as np
>>> st = np.zeros(N_STATE, np.int64)
>>> words = np.array([0x8001, 0x6002, 0x0005, 0x2800 | 7], np.uint16)  # t = 4098 us, (7, 5), ON
>>> words.flags.writeable = False  # read-only words, as the readers pass (one compiled version)
>>> t, x, y, p = (np.zeros(4, np.int64) for _ in range(4))
>>> int(evt3_decode(words, st, 1280, 720, t, x, y, p)), int(t[0]), int(x[0]), int(y[0]), int(p[0])
(1, 4098, 7, 5, 1)
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["ADDR_Y", "ADDR_X", "VECT_BASE_X", "VECT_12", "VECT_8", "TIME_LOW", "CONTINUED_4", "TIME_HIGH",
           "EXT_TRIGGER", "OTHERS", "CONTINUED_12", "WRAP_DROP", "ST_TH", "ST_TL", "ST_Y", "ST_BX", "ST_POL",
           "ST_LOOPS", "ST_HAVE", "ST_BAD", "N_STATE", "STEP_NONE", "STEP_EVENTS", "STEP_ROW", "STEP_TIME",
           "STEP_CORRUPT", "evt3_time", "evt3_time_py", "wrap_loops", "load_state", "store_state", "state_time", "is_ignored",
           "evt3_step", "evt3_decode", "evt3_advance"]

# --------------------------------------------------------------------------- word types
ADDR_Y = 0x0
ADDR_X = 0x2
VECT_BASE_X = 0x3
VECT_12 = 0x4
VECT_8 = 0x5
TIME_LOW = 0x6
CONTINUED_4 = 0x7
TIME_HIGH = 0x8
EXT_TRIGGER = 0xA
OTHERS = 0xE
CONTINUED_12 = 0xF

#: A drop of EVT_TIME_HIGH by at least this much is a 24-bit wrap of the timestamp.
WRAP_DROP = 1 << 11

# ------------------------------------------------------------------- decoder state layout
#: Decoder state (int64 array of N_STATE, carried across chunks): time high and low parts,
#: row, vector base column and polarity, 24-bit wraps seen, a time word seen, corrupt words.
ST_TH, ST_TL, ST_Y, ST_BX, ST_POL, ST_LOOPS, ST_HAVE, ST_BAD = range(8)
N_STATE = 8

# ---------------------------------------------------------------- what a word was, to a step
STEP_NONE, STEP_EVENTS, STEP_ROW, STEP_TIME, STEP_CORRUPT = range(5)


def evt3_time_py(loops: int, th: int, tl: int) -> int:
    """Timestamp [us] from its parts.

    Parameters
    ----------
    loops : int
        24-bit wraps seen.
    th, tl : int
        The EVT_TIME_HIGH and EVT_TIME_LOW parts (12 bits each).

    Returns
    -------
    int
        ``loops << 24 | th << 12 | tl``.
    """
    return (loops << 24) | (th << 12) | tl


#: :func:`evt3_time_py` compiled for the kernels (inlined). Python code calls
#: :func:`evt3_time_py`: a jitted function called from Python is compiled at run time.
evt3_time = numba.njit(inline="always")(evt3_time_py)


@numba.njit(inline="always")
def wrap_loops(th, nth, loops, have):
    """The wrap count after an EVT_TIME_HIGH word: the only place of the 24-bit wrap rule.

    Parameters
    ----------
    th : int
        The high part before the word.
    nth : int
        The word's high part.
    loops : int
        Wraps seen before the word.
    have : int
        Whether a time word was seen before (no wrap before the first one).

    Returns
    -------
    int
        ``loops + 1`` when the high part drops by at least :data:`WRAP_DROP`, else ``loops``.
    """
    if have and nth < th and th - nth >= WRAP_DROP:
        return loops + 1
    return loops


@numba.njit(inline="always")
def load_state(st):
    """The decoder state array as a tuple (every field but the corrupt count).

    Parameters
    ----------
    st : numpy.ndarray
        int64 state of :data:`N_STATE` fields.

    Returns
    -------
    tuple of int
        Fields ``ST_TH`` to ``ST_HAVE``, indexed by the same names.
    """
    return (st[ST_TH], st[ST_TL], st[ST_Y], st[ST_BX], st[ST_POL], st[ST_LOOPS], st[ST_HAVE])


@numba.njit(inline="always")
def store_state(st, s, bad):
    """Write a state tuple and the corrupt count back into the state array.

    Parameters
    ----------
    st : numpy.ndarray
        int64 state of :data:`N_STATE` fields (modified).
    s : tuple of int
        State from :func:`load_state` / :func:`evt3_step`.
    bad : int
        Corrupt words and invalid events so far.
    """
    st[ST_TH], st[ST_TL], st[ST_Y], st[ST_BX] = s[ST_TH], s[ST_TL], s[ST_Y], s[ST_BX]
    st[ST_POL], st[ST_LOOPS], st[ST_HAVE], st[ST_BAD] = s[ST_POL], s[ST_LOOPS], s[ST_HAVE], bad


@numba.njit(inline="always")
def state_time(s):
    """The current timestamp [us] of a state tuple.

    Parameters
    ----------
    s : tuple of int
        State from :func:`load_state` / :func:`evt3_step`.

    Returns
    -------
    int
        The time events of the next event word get.
    """
    return evt3_time(s[ST_LOOPS], s[ST_TH], s[ST_TL])


@numba.njit(inline="always")
def is_ignored(typ):
    """A valid word type that carries no CD event (triggers, continued payloads, others).

    Parameters
    ----------
    typ : int
        Word type (top 4 bits).

    Returns
    -------
    bool
        Whether the word is skipped without counting it as corrupt.
    """
    return typ == EXT_TRIGGER or typ == OTHERS or typ == CONTINUED_4 or typ == CONTINUED_12


@numba.njit(inline="always")
def evt3_step(w, s):
    """Read one word: the new state and what the word was.

    Parameters
    ----------
    w : int
        The word (as int64).
    s : tuple of int
        State before the word (:func:`load_state`).

    Returns
    -------
    s : tuple of int
        State after the word (a vector word moves the base column on).
    kind : int
        ``STEP_EVENTS`` (EVT_ADDR_X, VECT_12, VECT_8), ``STEP_ROW`` (EVT_ADDR_Y),
        ``STEP_TIME`` (EVT_TIME_LOW / HIGH), ``STEP_NONE`` (VECT_BASE_X, ignored types) or
        ``STEP_CORRUPT`` (unknown type).
    x0, mask, nbits, pol : int
        For ``STEP_EVENTS``: events at columns ``x0 + b`` for the set bits b < nbits of
        ``mask``, polarity ``pol`` (1 ON, 0 OFF); the caller checks them against the
        sensor and ``s[ST_HAVE]``. Zero otherwise.
    """
    typ = w >> 12
    th, tl, y, bx, pol, loops, have = s
    if typ == ADDR_X:
        return s, STEP_EVENTS, w & 0x7FF, 1, 1, (w >> 11) & 1
    if typ == ADDR_Y:
        return (th, tl, w & 0x7FF, bx, pol, loops, have), STEP_ROW, 0, 0, 0, 0
    if typ == VECT_12:
        return (th, tl, y, bx + 12, pol, loops, have), STEP_EVENTS, bx, w & 0xFFF, 12, pol
    if typ == VECT_8:
        return (th, tl, y, bx + 8, pol, loops, have), STEP_EVENTS, bx, w & 0xFF, 8, pol
    if typ == TIME_LOW:
        return (th, w & 0xFFF, y, bx, pol, loops, have), STEP_TIME, 0, 0, 0, 0
    if typ == TIME_HIGH:
        nth = w & 0xFFF
        return (nth, tl, y, bx, pol, wrap_loops(th, nth, loops, have), 1), STEP_TIME, 0, 0, 0, 0
    if typ == VECT_BASE_X:
        return (th, tl, y, w & 0x7FF, (w >> 11) & 1, loops, have), STEP_NONE, 0, 0, 0, 0
    if is_ignored(typ):
        return s, STEP_NONE, 0, 0, 0, 0
    return s, STEP_CORRUPT, 0, 0, 0, 0


@numba.njit(cache=True, nogil=True)
def evt3_decode(words, st, width, height, out_t, out_x, out_y, out_p):
    """Decode EVT 3.0 words into event arrays, the state carried across chunks.

    Parameters
    ----------
    words : numpy.ndarray
        uint16 words of one chunk.
    st : numpy.ndarray
        int64 decoder state of :data:`N_STATE` fields (updated; corrupt words counted).
    width, height : int
        Sensor size [px]; events outside it are corrupt.
    out_t, out_x, out_y, out_p : numpy.ndarray
        int64 outputs, at least 12 per word: time [us], column, row, polarity (1 ON, 0 OFF).

    Returns
    -------
    int
        Number of events written.
    """
    n = 0
    s = load_state(st)
    bad = st[ST_BAD]
    for i in range(words.shape[0]):
        s, kind, x0, msk, nb, pp = evt3_step(np.int64(words[i]), s)
        if kind == STEP_EVENTS:
            t = state_time(s)
            y = s[ST_Y]
            ok = s[ST_HAVE] != 0 and y < height
            for b in range(nb):
                if (msk >> b) & 1:
                    x = x0 + b
                    if ok and x < width:
                        out_t[n], out_x[n], out_y[n], out_p[n] = t, x, y, pp
                        n += 1
                    else:
                        bad += 1
        elif kind == STEP_CORRUPT:
            bad += 1
    store_state(st, s, bad)
    return n


#: Bits 15 and 12 of four words: set in EVT_TIME_HIGH, VECT_BASE_X, VECT_8 and the rarer types.
_RARE4 = np.uint64(0x9000_9000_9000_9000)
#: Bit 14 of four words: with bit 13 clear, VECT_12.
_BIT14 = np.uint64(0x4000_4000_4000_4000)


@numba.njit(cache=True, nogil=True)
def evt3_advance(words, st, new):
    """The decoder state after ``words`` without decoding them (its corrupt count 0).

    Forward, blocks of 256 words are tested four words at a time, without a branch, for a
    word that moves the time's high part (EVT_TIME_HIGH: the 24-bit wrap needs each of them)
    or the vector base (VECT_BASE_X, VECT_12, VECT_8); only blocks holding one are read word
    by word. The last EVT_TIME_LOW and EVT_ADDR_Y are found backward. The second thread of
    the fused counter starts from this state.

    Parameters
    ----------
    words : numpy.ndarray
        uint16 words.
    st : numpy.ndarray
        State before the words (not modified).
    new : numpy.ndarray
        State after them (written).
    """
    th, tl, y, bx, pol, loops, have = load_state(st)
    U = np.uint64
    n = words.shape[0]
    n4 = n // 4
    q = words[: 4 * n4].view(np.uint64)
    full = n4 // 64
    for blk in range(full + 1):
        lo, hi = 256 * blk, n
        if blk < full:
            r = U(0)
            a = U(64 * blk)
            for i in range(U(64)):  # unsigned indices, fixed trip count: no branch
                x = q[a + i]
                r |= (x & _RARE4) | (x & ~(x << U(1)) & _BIT14)
            if not r:
                continue
            hi = lo + 256
        for i in range(lo, hi):
            w = np.int64(words[i])
            typ = w >> 12
            if typ == TIME_HIGH:
                nth = w & 0xFFF
                loops = wrap_loops(th, nth, loops, have)
                th, have = nth, 1
            elif typ == VECT_BASE_X:
                bx, pol = w & 0x7FF, (w >> 11) & 1
            elif typ == VECT_12:
                bx += 12
            elif typ == VECT_8:
                bx += 8
    need_tl, need_y = True, True
    for i in range(n - 1, -1, -1):
        if not (need_tl or need_y):
            break
        w = np.int64(words[i])
        typ = w >> 12
        if typ == TIME_LOW and need_tl:
            tl, need_tl = w & 0xFFF, False
        elif typ == ADDR_Y and need_y:
            y, need_y = w & 0x7FF, False
    store_state(new, (th, tl, y, bx, pol, loops, have), 0)
