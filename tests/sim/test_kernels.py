"""The simulator's compiled kernels (C): the DVS window bit for bit against an earlier numba kernel (kept here
as the oracle), the plant against plain Python, the portable build against the native one, and the argument checks."""

import ctypes

import numba
import numpy as np
import pytest

from ebvs_cert.sim.kernels import column_grid, flag_buffer, window_events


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


def _rk4_python(x, v, u, t0, dt, nsub, pf, pb, beta):
    """The plant's RK4 window in plain Python floats: the arithmetic the C kernel must round alike."""
    import math

    def accel(vs):
        sw = 0.5 * (1.0 + math.tanh(beta * vs))
        p1 = sw * pf[0] + (1 - sw) * pb[0]
        p2 = sw * pf[1] + (1 - sw) * pb[1]
        p3 = sw * pf[2] + (1 - sw) * pb[2]
        return -p1 * vs + p2 * u - p3

    h = dt / nsub
    ts, xs, vs = [t0], [x], [v]
    for k in range(nsub):
        v1 = v
        a1 = accel(v1)
        v2 = v + 0.5 * h * a1
        a2 = accel(v2)
        v3 = v + 0.5 * h * a2
        a3 = accel(v3)
        v4 = v + h * a3
        a4 = accel(v4)
        x += h / 6 * (v1 + 2 * v2 + 2 * v3 + v4)
        v += h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        ts.append(t0 + (k + 1) * h)
        xs.append(x)
        vs.append(v)
    return ts, xs, vs


@pytest.mark.parametrize("beta", [0.0, 50.0, 5000.0])
def test_rk4_window_is_the_python_arithmetic(beta):
    """The compiled plant window, bound or not, rounds every step as plain Python does (switch included)."""
    from ebvs_cert.sim.kernels import bind_plant, rk4_window

    rng = np.random.default_rng(int(beta))
    pf = np.array([3.1, 2.2, 0.4])
    pb = np.array([2.7, 2.5, -0.6])
    nsub = 10
    bt, bx, bv = (np.empty(nsub + 1) for _ in range(3))
    plant = bind_plant(nsub, pf, pb, beta, bt, bx, bv)
    for _ in range(30):
        x, v, u = rng.normal(0, 0.1), rng.normal(0, 0.02), rng.normal(0, 0.5)  # through v = 0 often
        want = _rk4_python(x, v, u, 0.125, 0.005, nsub, pf, pb, beta)
        assert rk4_window(x, v, u, 0.125, 0.005, nsub, pf, pb, beta, bt, bx, bv) == (want[1][-1], want[2][-1])
        assert [bt.tolist(), bx.tolist(), bv.tolist()] == [list(w) for w in want]
        assert plant(x, v, u, 0.125, 0.005) == (want[1][-1], want[2][-1])


def test_portable_build_is_bit_identical_to_the_native_one():
    """The build for this processor's vectors and the portable one give the same events, references and plant."""
    from ebvs_cert.sim import kernels

    native, portable = kernels._load(True), kernels._load(False)
    assert native._name != portable._name  # two builds
    cfg = CASES["defaults"]
    rng = np.random.default_rng(5)
    C = 0.05
    a = _Pixels(rng, 43, 9, C, cfg["mismatch"], 1 << 14)  # 43 columns: vectors of eight and a remainder
    b = a.copy()
    nz = (np.sort(rng.uniform(0, 0.5, 40)), rng.integers(0, 43 * 9, 40), rng.choice(np.array([-1, 1], np.int8), 40))
    pos_a, pos_b = np.zeros(1, np.int64), np.zeros(1, np.int64)
    wa = kernels.bind_window(a.ref, a.c_on, a.c_off, a.t_last, 5e-4, 0.1 * C, *a.ev, True, a.flags, *nz, pos_a)
    wb = kernels.bind_window(b.ref, b.c_on, b.c_off, b.t_last, 5e-4, 0.1 * C, *b.ev, True, b.flags, *nz, pos_b)
    wa._fn, wb._fn = native.ebvs_window_events, portable.ebvs_window_events
    for w in range(50):
        times = w * 0.005 + np.linspace(0, 0.005, 11)
        L = _levels(rng, 10, 43, C, True)
        got, want = wa(L, times), wb(L, times)
        assert got == want
        n = got[0] + got[1]
        assert all(np.array_equal(x[:n], y[:n]) for x, y in zip(a.ev, b.ev))
    np.testing.assert_array_equal(a.ref, b.ref)
    np.testing.assert_array_equal(a.t_last, b.t_last)
    pf, pb = np.array([3.1, 2.2, 0.4]), np.array([2.7, 2.5, -0.6])
    outs = []
    for lib in (native, portable):
        bt, bx, bv = (np.empty(11) for _ in range(3))
        end = (ctypes.c_double * 2)()
        lib.ebvs_rk4_window(0.01, 0.002, 0.3, 0.0, 0.005, 10, pf.ctypes.data, pb.ctypes.data, 500.0,
                            bt.ctypes.data, bx.ctypes.data, bv.ctypes.data, end)
        outs.append((tuple(end), bt.tolist(), bx.tolist(), bv.tolist()))
    assert outs[0] == outs[1]


def test_kernels_refuse_bad_arrays():
    """Wrong dtypes, layouts and lengths are refused in Python, before any address reaches C."""
    from ebvs_cert.sim.kernels import bind_window, rk4_window

    rng = np.random.default_rng(0)
    px = _Pixels(rng, 8, 4, 0.05, 0.1, 64)
    nz = (np.empty(0), np.empty(0, np.int64), np.empty(0, np.int8))
    pos = np.zeros(1, np.int64)
    args = [px.ref, px.c_on, px.c_off, px.t_last, 0.0, 0.0, *px.ev, True, px.flags, *nz, pos]
    w = bind_window(*args)
    times = np.linspace(0, 1e-3, 3)
    with pytest.raises(TypeError, match="float64"):
        w(np.zeros((3, 8), np.float32), times)
    with pytest.raises(ValueError, match="C-contiguous"):
        w(np.zeros((8, 3)).T, times)
    with pytest.raises(ValueError, match="rows"):
        w(np.zeros((4, 8)), times)
    with pytest.raises(ValueError, match="whole rows"):
        w(np.zeros((3, 5)), times)
    with pytest.raises(ValueError, match="2-D"):
        w(np.zeros(3), times)
    bad = list(args)
    bad[1] = px.c_on[:-1].copy()
    with pytest.raises(ValueError, match="c_on has 31 elements"):
        bind_window(*bad)
    bad = list(args)
    bad[7] = px.ev[1].astype(np.int32)
    with pytest.raises(TypeError, match="ev_pix"):
        bind_window(*bad)
    bad = list(args)
    bad[10] = np.zeros(8, np.uint8)
    with pytest.raises(ValueError, match="flags"):
        bind_window(*bad)
    ro = px.ref.copy()
    ro.flags.writeable = False
    with pytest.raises(ValueError, match="writable"):
        bind_window(ro, *args[1:])
    buf = np.empty(11)
    pf = np.zeros(3)
    with pytest.raises(ValueError, match="out_x has 11 elements, expected 6"):
        rk4_window(0.0, 0.0, 0.0, 0.0, 0.005, 5, pf, pf, 1.0, np.empty(6), buf, np.empty(6))
    with pytest.raises(ValueError, match="nsub"):
        rk4_window(0.0, 0.0, 0.0, 0.0, 0.005, 0, pf, pf, 1.0, buf, buf, buf)
    with pytest.raises(TypeError, match="pf"):
        rk4_window(0.0, 0.0, 0.0, 0.0, 0.005, 10, [0.0, 0.0, 0.0], pf, 1.0, buf, buf, buf)


def test_a_simulation_loads_no_jit_or_symbolic_stack(two_fresh_processes):
    """A simulation's process imports neither numba nor scipy (nor, the second time, sympy or CasADi)."""
    code = ("import sys\n"
            "from ebvs_cert.sim.closed_loop import SimConfig, simulate\n"
            "r = simulate(cfg=SimConfig(duration=0.3))\n"
            "print(*[m in sys.modules for m in ('numba', 'scipy', 'sympy', 'casadi')], r.x[-1].hex())")
    first, second = two_fresh_processes(code)
    assert first[:2] == ["False", "False"]
    assert second == ["False"] * 4 + [first[-1]]


def test_flag_bytes_past_the_last_pixel_and_a_bad_noise_position_reach_no_memory():
    """Stale bytes past the last pixel are not pixels; a negative stream position is refused."""
    from ebvs_cert.sim.kernels import bind_window

    buf = np.full(16, 111.0)  # three pixels, then sentinels the kernel must not touch
    ref, t_last = buf[:3], np.full(16, -5.0)
    ref[:] = 0.0
    cap = 64
    ev = (np.empty(cap), np.empty(cap, np.int64), np.empty(cap, np.int8))
    flags = np.ones(8, np.uint8)  # every byte set, five of them past the pixels
    nz = (np.empty(0), np.empty(0, np.int64), np.empty(0, np.int8))
    pos = np.zeros(1, np.int64)
    w = bind_window(ref, np.full(3, 0.05), np.full(3, 0.05), t_last[:3], 0.0, 0.0, *ev, True, flags, *nz, pos)
    n_ev, _, _ = w(np.array([[0.0, 0.0, 0.0], [0.2, 0.2, 0.2]]), np.array([0.0, 1e-3]))
    assert n_ev > 0 and set(ev[1][:n_ev].tolist()) <= {0, 1, 2}
    assert np.all(buf[3:] == 111.0) and np.all(t_last[3:] == -5.0)
    pos[0] = -5
    with pytest.raises(ValueError, match="noise_pos"):
        w(np.zeros((2, 3)), np.array([1e-3, 2e-3]))


def test_camera_takes_strided_samples_and_copies(paper):
    """Non-contiguous sample arrays are taken (copied), and a camera can be deep-copied mid-run: the copy
    binds its own window and both continue identically."""
    import copy

    from ebvs_cert.sim.dvs import DvsCamera, DvsParams

    cam = DvsCamera(paper, DvsParams(), store_events=False)
    cam.start(0.0)
    t = np.linspace(0, 0.005, 11)
    x = 0.01 * np.sin(40 * t)
    wide_t, wide_x = np.repeat(t, 2)[::2], np.repeat(x, 2)[::2]  # strided views of the same samples
    assert not wide_t.flags.c_contiguous
    first = cam.advance(wide_t, wide_x)
    twin = copy.deepcopy(cam)
    t2 = t + 0.005
    x2 = 0.01 * np.sin(40 * t2)
    assert first != (0, 0) and cam.advance(t2, x2) == twin.advance(t2, x2)
