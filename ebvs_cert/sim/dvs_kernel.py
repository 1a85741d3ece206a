"""Compiled per-window kernels of the DVS model (:mod:`.dvs`): the kernel's columns on the
pattern, and one window of every pixel with the shot noise in it.

Both take and fill preallocated arrays, so a window costs no allocation; :class:`.dvs.KernelSensor`
owns the state and the buffers.
"""

from __future__ import annotations

import math

import numba

__all__ = ["column_grid", "window_events"]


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
def window_events(L, times, col_of_pixel, ref, c_on, c_off, t_last, refr, leak, ev_t, ev_pix, ev_p, ev_k, store,
                  work, cand, noise_t, noise_pix, noise_p, noise_pos):
    """One window of every pixel, and the shot noise in it, in one compiled call.

    The rule per sub-interval [times[k], times[k + 1]] and pixel: the reference moves down
    by the leak, then the pixel fires while the level at the sub-interval's end is a
    threshold away from the reference (the event at the interpolated crossing time, delayed
    to the end of the refractory period or, past the sub-interval's end, left to the next).

    Most pixels fire nothing in a window: the reference only falls between events (by the
    leak), so a pixel whose reference at the window's end is more than its ON threshold below
    every level of its column, and whose reference at the start is less than its OFF
    threshold above every level, cannot fire. It gets the leak's subtractions only, in the
    same order, so its reference is bit-identical. The others go through the sub-intervals
    pixel by pixel; their events come out sub-interval by sub-interval, pixels in order
    (as advancing every pixel through every sub-interval gives them).

    Parameters
    ----------
    L : numpy.ndarray
        (K + 1, nu) log intensity of each column at each sample (C order).
    times : numpy.ndarray
        The K + 1 sample times [s].
    col_of_pixel : numpy.ndarray
        Each pixel's column.
    ref, c_on, c_off, t_last : numpy.ndarray
        Per pixel: reference level (updated), ON and OFF thresholds, time of the last event
        [s] (updated).
    refr : float
        Refractory period [s].
    leak : float
        Fall of the reference per second.
    ev_t, ev_pix, ev_p, ev_k : numpy.ndarray
        Event buffers (time [s], pixel, polarity, and each stored event's sub-interval, then
        its place); their length is the capacity.
    store : bool
        Fill the event buffers (else count only).
    work : numpy.ndarray
        K + 2 nu + npix floats (leak steps, column maxima and minima, references at the
        window's end).
    cand : numpy.ndarray
        npix + K integers (candidates, events per sub-interval).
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
    cap = ev_t.shape[0]
    dk = work[:K]
    l_max = work[K:K + nu]
    l_min = work[K + nu:K + 2 * nu]
    ref_end = work[K + 2 * nu:K + 2 * nu + npix]
    per_k = cand[npix:npix + K]
    screen = True
    for k in range(K):
        d = leak * (times[k + 1] - times[k])
        dk[k] = d
        per_k[k] = 0
        if not d >= 0.0:  # a rising reference: no screening
            screen = False
    n_ev = 0
    net = 0
    for c in range(nu):  # each column's range of the levels the sub-intervals test
        l_max[c] = L[1, c] if K > 0 else 0.0
        l_min[c] = l_max[c]
    for k in range(2, K + 1):
        for c in range(nu):
            v = L[k, c]
            l_max[c] = max(l_max[c], v)
            l_min[c] = min(l_min[c], v)
    for p in range(npix):
        ref_end[p] = ref[p]
    for k in range(K):  # the leak alone, every pixel
        d = dk[k]
        for p in range(npix):
            ref_end[p] -= d
    nc = 0
    for p in range(npix):
        c = col_of_pixel[p]
        r0 = ref[p]
        r1 = ref_end[p]
        fire = (l_max[c] - r1 >= c_on[p]) | (r0 - l_min[c] >= c_off[p]) | (not screen)
        cand[nc] = p
        nc += fire
        ref[p] = r0 if fire else r1
    for i in range(nc):
        p = cand[i]
        c = col_of_pixel[p]
        r = ref[p]
        con = c_on[p]
        coff = c_off[p]
        tl = t_last[p]
        for k in range(K):
            r -= dk[k]
            l1 = L[k + 1, c]
            if l1 - r >= con or r - l1 >= coff:
                t0 = times[k]
                t1 = times[k + 1]
                span = t1 - t0
                l0 = L[k, c]
                dl = l1 - l0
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
                        ev_k[n_ev] = k
                        per_k[k] += 1
                    n_ev += 1
        ref[p] = r
        t_last[p] = tl
    if store and n_ev <= cap and n_ev > 0:  # sub-interval by sub-interval, pixels in order (stable)
        start = 0
        for k in range(K):
            m = per_k[k]
            per_k[k] = start
            start += m
        for j in range(n_ev):  # each event's place, marked not moved yet (negative)
            k = ev_k[j]
            ev_k[j] = -1 - per_k[k]
            per_k[k] += 1
        for j in range(n_ev):  # move along the permutation's cycles, in place
            if ev_k[j] >= 0:
                continue
            tj, pj, sj = ev_t[j], ev_pix[j], ev_p[j]
            q = -1 - ev_k[j]
            ev_k[j] = q
            while q != j:
                ev_t[q], tj = tj, ev_t[q]
                ev_pix[q], pj = pj, ev_pix[q]
                ev_p[q], sj = sj, ev_p[q]
                nq = -1 - ev_k[q]
                ev_k[q] = nq
                q = nq
            ev_t[j], ev_pix[j], ev_p[j] = tj, pj, sj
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
