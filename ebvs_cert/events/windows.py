"""Counting into windows: the counting state, one event's count, growing the counts.

Windows are [t0 + k W, t0 + (k + 1) W) [us]; ``counts[k, j]`` is the net count (ON minus
OFF) of window k in kernel j, a pixel's kernels given by the bits of its entry in
:func:`~ebvs_cert.events.types.kernel_lut`. The counting state is an int64 array of
:data:`N_COUNT_STATE` fields, indexed by the ``CS_`` names.

Examples
--------
>>> import numpy as np
>>> cs = count_state(None)
>>> counts = np.zeros((4, 1), np.int64)
>>> lut = np.ones((2, 2), np.uint8)
>>> for t in (100, 150, 2100):
...     count_event(t, 1, 1, 1, lut, 1000, counts, cs, 1)
>>> counts[:, 0].tolist(), int(cs[CS_T0]), int(cs[CS_WMAX])
([2, 0, 1, 0], 100, 2)
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["CS_T0", "CS_HAVE_T0", "CS_WMAX", "CS_OVERFLOW", "CS_IN", "CS_BEFORE", "N_COUNT_STATE",
           "count_state", "add_bits", "count_event", "grow"]

#: Counting state: t0 [us], t0 known, largest window with an event, overflow (a window beyond
#: the counts was reached: grow and count again), events in some kernel, events before t0.
CS_T0, CS_HAVE_T0, CS_WMAX, CS_OVERFLOW, CS_IN, CS_BEFORE = range(6)
N_COUNT_STATE = 6


def count_state(t0_us: int | None) -> np.ndarray:
    """A fresh counting state.

    Parameters
    ----------
    t0_us : int or None
        Start of window 0 [us]; None: the first event's time.

    Returns
    -------
    numpy.ndarray
        int64 array of :data:`N_COUNT_STATE` fields.
    """
    cs = np.zeros(N_COUNT_STATE, np.int64)
    if t0_us is not None:
        cs[CS_T0], cs[CS_HAVE_T0] = int(t0_us), 1
    cs[CS_WMAX] = -1
    return cs


@numba.njit(inline="always")
def add_bits(counts, win, m, sgn, nk):
    """``counts[win, k] += sgn`` for every kernel bit k set in the pixel's mask.

    Parameters
    ----------
    counts : numpy.ndarray
        int64 (windows, kernels) counts (modified).
    win : int
        Window index.
    m : int
        Kernel bit mask of the pixel.
    sgn : int
        +1 (ON) or -1 (OFF).
    nk : int
        Number of kernels.
    """
    for k in range(nk):
        if (m >> k) & 1:
            counts[win, k] += sgn


@numba.njit(cache=True)
def count_event(t, x, y, p, lut, W, counts, cs, nk):
    """Count one decoded event (sets ``cs[CS_OVERFLOW]`` when its window is beyond ``counts``).

    Parameters
    ----------
    t : int
        Time [us].
    x, y : int
        Pixel.
    p : int
        Polarity (nonzero ON).
    lut : numpy.ndarray
        (height, width) kernel bit masks.
    W : int
        Window [us].
    counts : numpy.ndarray
        int64 (windows, kernels) counts (modified).
    cs : numpy.ndarray
        Counting state (modified).
    nk : int
        Number of kernels.
    """
    if cs[CS_HAVE_T0] == 0:
        cs[CS_T0] = t
        cs[CS_HAVE_T0] = 1
    if t < cs[CS_T0]:
        cs[CS_BEFORE] += 1
        return
    m = lut[y, x]
    if m == 0:
        return
    w = (t - cs[CS_T0]) // W
    if w >= counts.shape[0]:
        cs[CS_OVERFLOW] = 1
        return
    if w > cs[CS_WMAX]:
        cs[CS_WMAX] = w
    add_bits(counts, w, m, 1 if p else -1, nk)
    cs[CS_IN] += 1


def grow(counts: np.ndarray, need: int) -> np.ndarray:
    """The counts with at least ``need + 1`` rows (at least twice as many), the old ones kept.

    Parameters
    ----------
    counts : numpy.ndarray
        (windows, kernels) counts.
    need : int
        Rows needed.

    Returns
    -------
    numpy.ndarray
        The grown copy.
    """
    new = np.zeros((max(need + 1, 2 * counts.shape[0]), counts.shape[1]), counts.dtype)
    new[: counts.shape[0]] = counts
    return new
