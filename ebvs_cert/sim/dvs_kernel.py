"""Compiled per-window kernels of the DVS model (:mod:`.dvs`): the kernel's columns on the
pattern, and one window of every pixel with the shot noise in it.

Both take and fill preallocated arrays, so a window costs no allocation; :class:`.dvs.KernelSensor`
owns the state and the buffers.
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["column_grid", "window_events", "flag_buffer"]

#: Multiplier of the de Bruijn sequence B(2, 6): (b * DEBRUIJN_MUL) >> 58 differs for every power
#: of two b < 2**64, so a table finds a word's lowest set bit in one multiplication.
DEBRUIJN_MUL = 0x03F79D71B4CB0A89
#: Bit index of each lowest set bit, by (b * DEBRUIJN_MUL) >> 58.
LOWEST_BIT = np.zeros(64, np.int64)
for _i in range(64):
    LOWEST_BIT[((1 << _i) * DEBRUIJN_MUL % (1 << 64)) >> 58] = _i
del _i


@numba.njit(cache=True)
def column_grid(x, g, u_cols, u):
    """Each sample's kernel columns on the pattern, u[k, c] = u_cols[c] - g x[k], in one pass.

    The same roundings as numpy's ``u_cols[None, :] - g * x[:, None]``; the extremes of the
    shift are exact (NaN if any shift is NaN, as numpy's ``min`` and ``max``).

    Parameters
    ----------
    x : numpy.ndarray
        Robot positions relative to the pattern [m], one per sample.
    g : float
        Pixels per metre on the monitor, fx / Z.
    u_cols : numpy.ndarray
        The kernel's column coordinates [px].
    u : numpy.ndarray
        (len(x), len(u_cols)) output, filled in.

    Returns
    -------
    tuple of float
        The smallest and the largest shift g x.
    """
    lo = math.inf
    hi = -math.inf
    bad = False
    for k in range(x.shape[0]):
        s = g * x[k]
        bad |= s != s
        lo = min(lo, s)
        hi = max(hi, s)
        for c in range(u_cols.shape[0]):
            u[k, c] = u_cols[c] - s
    return (math.nan, math.nan) if bad else (lo, hi)


@numba.njit(cache=True)
def window_events(L, times, ref, c_on, c_off, t_last, refr, leak, ev_t, ev_pix, ev_p, store, flags,
                  noise_t, noise_pix, noise_p, noise_pos):
    """One window of every pixel, and the shot noise in it, in one compiled call.

    The rule per sub-interval [times[k], times[k + 1]] and pixel: the reference moves down
    by the leak, then the pixel fires while the level at the sub-interval's end is a
    threshold away from the reference (the event at the interpolated crossing time, delayed
    to the end of the refractory period or, past the sub-interval's end, left to the next).

    Sub-interval by sub-interval, one pass over every pixel subtracts the leak and tests both
    thresholds without a branch (vectorised along each row: a row's pixels see consecutive
    columns); the pixels that pass are then found eight at a time from the byte flags and
    fire one by one. Every pixel gets the same operations in the same order as when taken
    alone (the leak's subtractions, the tests, the crossings), so the references, times and
    counts are bit-identical to advancing each pixel through each sub-interval; the events
    come out sub-interval by sub-interval, pixels in order.

    Parameters
    ----------
    L : numpy.ndarray
        (K + 1, nu) log intensity of each column at each sample (C order).
    times : numpy.ndarray
        The K + 1 sample times [s].
    ref, c_on, c_off, t_last : numpy.ndarray
        Per pixel, pixel p in row p // nu and column p % nu: reference level (updated), ON
        and OFF thresholds, time of the last event [s] (updated); C-contiguous.
    refr : float
        Refractory period [s].
    leak : float
        Fall of the reference per second.
    ev_t, ev_pix, ev_p : numpy.ndarray
        Event buffers (time [s], pixel, polarity); their length is the capacity.
    store : bool
        Fill the event buffers (else count only).
    flags : numpy.ndarray
        :func:`flag_buffer` of the pixels (zeros past the last pixel).
    noise_t, noise_pix, noise_p : numpy.ndarray
        The shot-noise stream (time [s], pixel, polarity), in time order.
    noise_pos : numpy.ndarray
        One integer: the stream's first event not yet used; moved past the window's.

    Returns
    -------
    tuple of int
        (pixel events, noise events, net count ON - OFF); the noise events of
        [times[0], times[-1]) follow the pixels' in the buffers.
    """
    K = times.shape[0] - 1
    npix = ref.shape[0]
    nu = L.shape[1]
    nv = npix // nu
    cap = ev_t.shape[0]
    words = flags.view(np.uint64)
    f2 = flags[:npix].reshape((nv, nu))
    r2 = ref.reshape((nv, nu))
    on2 = c_on.reshape((nv, nu))
    off2 = c_off.reshape((nv, nu))
    one = np.uint64(1)
    n_ev = 0
    net = 0
    for k in range(K):
        t0 = times[k]
        t1 = times[k + 1]
        d = leak * (t1 - t0)
        row = L[k + 1]
        for v in range(nv):
            for c in range(nu):
                r = r2[v, c] - d
                r2[v, c] = r
                l1 = row[c]
                f2[v, c] = np.uint8(l1 - r >= on2[v, c]) | np.uint8(r - l1 >= off2[v, c])
        for w in range(words.shape[0]):
            m = words[w]
            while m != 0:  # each set byte's pixel, in order
                b = m & (~m + one)
                m ^= b
                p = 8 * w + (LOWEST_BIT[(b * np.uint64(DEBRUIJN_MUL)) >> np.uint64(58)] >> 3)
                c = p % nu
                r = ref[p]
                con = c_on[p]
                coff = c_off[p]
                l1 = row[c]
                l0 = L[k, c]
                span = t1 - t0
                dl = l1 - l0
                tl = t_last[p]
                while True:
                    if l1 - r >= con:
                        level, pol = r + con, 1
                    elif r - l1 >= coff:
                        level, pol = r - coff, -1
                    else:
                        break
                    if dl != 0.0:
                        tc = t0 + (level - l0) / dl * span
                        if tc < t0:
                            tc = t0
                        elif tc > t1:
                            tc = t1
                    else:
                        tc = t0
                    te = max(tc, tl + refr)
                    if te > t1:
                        break  # refractory: the crossing waits for the next interval
                    r = level
                    tl = te
                    net += pol
                    if store and n_ev < cap:
                        ev_t[n_ev] = te
                        ev_pix[n_ev] = p
                        ev_p[n_ev] = pol
                    n_ev += 1
                ref[p] = r
                t_last[p] = tl
    n_nz = 0
    j = noise_pos[0]
    t_start = times[0]
    t_end = times[K]
    while j < noise_t.shape[0] and noise_t[j] < t_end:
        if noise_t[j] >= t_start:
            net += noise_p[j]
            m = n_ev + n_nz
            if store and m < cap:
                ev_t[m] = noise_t[j]
                ev_pix[m] = noise_pix[j]
                ev_p[m] = noise_p[j]
            n_nz += 1
        j += 1
    noise_pos[0] = j
    return n_ev, n_nz, net


def flag_buffer(npix: int) -> np.ndarray:
    """The byte flags :func:`window_events` needs for ``npix`` pixels, whole 64-bit words of zeros.

    Parameters
    ----------
    npix : int
        Pixels of the kernel.

    Returns
    -------
    numpy.ndarray
        uint8 zeros, ``npix`` rounded up to a multiple of 8, 8-byte aligned.
    """
    return np.zeros((npix + 7) // 8, np.uint64).view(np.uint8)
