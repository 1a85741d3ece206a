"""The compiled DVS window against the kernel it replaced (kept here as the oracle), bit for bit."""

import numba
import numpy as np
import pytest

from ebvs_cert.sim.dvs_kernel import column_grid, flag_buffer, window_events


@numba.njit
def _screened_window(L, times, col_of_pixel, ref, c_on, c_off, t_last, refr, leak, ev_t, ev_pix, ev_p, ev_k, store,
                     work, cand, noise_t, noise_pix, noise_p, noise_pos):
    """The simulator's previous kernel, unchanged: whole-window screen, pixel-major walk, then a sort."""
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
        if not d >= 0.0:
            screen = False
    n_ev = 0
    net = 0
    for c in range(nu):
        l_max[c] = L[1, c] if K > 0 else 0.0
        l_min[c] = l_max[c]
    for k in range(2, K + 1):
        for c in range(nu):
            v = L[k, c]
            l_max[c] = max(l_max[c], v)
            l_min[c] = min(l_min[c], v)
    for p in range(npix):
        ref_end[p] = ref[p]
    for k in range(K):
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
                        break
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
    if store and n_ev <= cap and n_ev > 0:
        start = 0
        for k in range(K):
            m = per_k[k]
            per_k[k] = start
            start += m
        for j in range(n_ev):
            k = ev_k[j]
            ev_k[j] = -1 - per_k[k]
            per_k[k] += 1
        for j in range(n_ev):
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


class _Pixels:
    """One kernel's state and buffers, for either kernel."""

    def __init__(self, rng, nu, nv, C, mismatch, cap):
        n = nu * nv
        self.nu = nu
        self.col = np.tile(np.arange(nu), nv).astype(np.int64)
        self.c_on = np.clip(rng.normal(C, mismatch * C, n), 0.1 * C, None)
        self.c_off = np.clip(rng.normal(C, mismatch * C, n), 0.1 * C, None)
        self.ref = rng.uniform(-C, C, n)
        self.t_last = np.full(n, -1e9)
        self.ev = (np.empty(cap), np.empty(cap, np.int64), np.empty(cap, np.int8))
        self.ev_k = np.empty(cap, np.int32)
        self.flags = flag_buffer(n)

    def copy(self):
        other = object.__new__(_Pixels)
        other.__dict__.update({k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in self.__dict__.items()})
        other.ev = tuple(a.copy() for a in self.ev)
        return other


def _levels(rng, K, nu, C, reversals):
    """(K + 1, nu) levels: a column gradient moving by a random walk (sign changes if ``reversals``)."""
    step = rng.normal(0.4 * C, 0.3 * C, K) * (rng.choice([-1.0, 1.0], K) if reversals else 1.0)
    shift = np.concatenate([[0.0], np.cumsum(step)])
    return np.ascontiguousarray(np.linspace(-3 * C, 3 * C, nu)[None, :] + shift[:, None]
                                + rng.normal(0, 0.05 * C, (K + 1, nu)))


CASES = {
    "defaults": dict(nu=40, nv=40, K=20, mismatch=0.15, refr=5e-4, leak_rate=0.1, noise=0.5, reversals=False),
    "reversals-strong-leak": dict(nu=13, nv=7, K=20, mismatch=0.15, refr=2e-3, leak_rate=30.0, noise=5.0,
                                  reversals=True),
    "ideal": dict(nu=9, nv=11, K=5, mismatch=0.0, refr=0.0, leak_rate=0.0, noise=0.0, reversals=True),
    "one-step": dict(nu=5, nv=3, K=1, mismatch=0.3, refr=1e-4, leak_rate=1.0, noise=50.0, reversals=True),
}


@pytest.mark.parametrize("store", [True, False], ids=["store", "count"])
@pytest.mark.parametrize("name", list(CASES))
def test_window_events_matches_previous_kernel(name, store):
    """Counts, references, event times and the stored events in order: identical over many windows."""
    cfg = CASES[name]
    rng = np.random.default_rng(sorted(CASES).index(name))
    C, dt = 0.05, 0.005
    nu, nv, K = cfg["nu"], cfg["nv"], cfg["K"]
    new = _Pixels(rng, nu, nv, C, cfg["mismatch"], 1 << 14)
    old = new.copy()
    rate = cfg["noise"] * nu * nv
    m = rng.poisson(rate * 0.5) + 1
    nz = (np.sort(rng.uniform(0, 0.5, m)), rng.integers(0, nu * nv, m), rng.choice(np.array([-1, 1], np.int8), m))
    pos_new, pos_old = np.zeros(1, np.int64), np.zeros(1, np.int64)
    work = np.empty(K + 2 * nu + nu * nv)
    cand = np.empty(nu * nv + K, np.int64)
    leak = cfg["leak_rate"] * C
    n_events = 0
    for w in range(100):
        times = w * dt + np.linspace(0, dt, K + 1)
        L = _levels(rng, K, nu, C, cfg["reversals"])
        got = window_events(L, times, new.ref, new.c_on, new.c_off, new.t_last, cfg["refr"], leak, *new.ev, store,
                            new.flags, *nz, pos_new)
        want = _screened_window(L, times, old.col, old.ref, old.c_on, old.c_off, old.t_last, cfg["refr"], leak,
                                *old.ev, old.ev_k, store, work, cand, *nz, pos_old)
        assert got == want, f"window {w}"
        n = got[0] + got[1]
        if store:
            assert all(np.array_equal(a[:n], b[:n]) for a, b in zip(new.ev, old.ev)), f"window {w}"
        n_events += got[0]
    np.testing.assert_array_equal(new.ref, old.ref)
    np.testing.assert_array_equal(new.t_last, old.t_last)
    assert pos_new[0] == pos_old[0]
    assert n_events > 20 * nu * nv // 40  # the case exercises the crossings


def test_rising_reference_and_repeated_samples():
    """Backward and repeated sample times (a negative leak step): the same rule as the previous kernel."""
    rng = np.random.default_rng(11)
    C, nu, nv = 0.05, 6, 4
    new = _Pixels(rng, nu, nv, C, 0.15, 4096)
    old = new.copy()
    empty = (np.empty(0), np.empty(0, np.int64), np.empty(0, np.int8))
    for times in (np.array([0.0, 0.001, 0.001, 0.002]), np.array([0.002, 0.003, 0.0025, 0.004])):
        L = _levels(rng, 3, nu, C, True)
        got = window_events(L, times, new.ref, new.c_on, new.c_off, new.t_last, 1e-4, 5.0, *new.ev, True,
                            new.flags, *empty, np.zeros(1, np.int64))
        want = _screened_window(L, times, old.col, old.ref, old.c_on, old.c_off, old.t_last, 1e-4, 5.0, *old.ev,
                                old.ev_k, True, np.empty(3 + 2 * nu + nu * nv), np.empty(nu * nv + 3, np.int64),
                                *empty, np.zeros(1, np.int64))
        assert got == want and got[0] > 0
        assert all(np.array_equal(a[:got[0]], b[:got[0]]) for a, b in zip(new.ev, old.ev))
    np.testing.assert_array_equal(new.ref, old.ref)


def test_flag_buffer_whole_words():
    f = flag_buffer(35)
    assert f.dtype == np.uint8 and len(f) == 40 and not f.any() and f.ctypes.data % 8 == 0


def test_column_grid_is_numpys_arithmetic():
    rng = np.random.default_rng(2)
    x = rng.normal(0, 0.2, 21)
    u_cols = np.arange(-20.0, 20.0) + 0.5
    g = 1234.567
    u = np.empty((21, 40))
    lo, hi = column_grid(x, g, u_cols, u)
    shift = g * x
    np.testing.assert_array_equal(u, u_cols[None, :] - shift[:, None])
    assert (lo, hi) == (shift.min(), shift.max())
    x[3] = np.nan
    assert all(np.isnan(column_grid(x, g, u_cols, u)))
