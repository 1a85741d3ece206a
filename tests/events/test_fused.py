"""The fused EVT 3.0 counter (fused, evt3_table, parallel): its table-driven kernel, the general one, two threads, growth of
the counts, all against the decoder + numpy route (which shares no counting code)."""

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ebvs_cert.events import KernelBox, count_file, decode_words, kernel_lut
from ebvs_cert.events.evt3 import N_STATE, ST_HAVE, evt3_advance
from ebvs_cert.events.evt3_table import Evt3Tables
from ebvs_cert.events.fused import evt3_count

from .window_bound import bounded_window

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
EVT3 = DATA / "evt3_sample.raw"
HEADER = b"% evt 3.0\n% format EVT3;height=720;width=1280\n% end\n"
TWO = [KernelBox(600, 300, 40, 40), KernelBox(620, 310, 60, 30)]


def same(a, b):
    np.testing.assert_array_equal(a.net, b.net)
    assert (a.t0_us, a.events, a.in_kernels, a.before_t0, a.corrupt) == (
        b.t0_us, b.events, b.in_kernels, b.before_t0, b.corrupt)


@pytest.mark.skipif(not EVT3.exists(), reason="../shared/data not present")
@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("t0_us", [None, 11_720_000])
def test_real_recording_two_kernels_any_chunking(threads, t0_us):
    kernels = [KernelBox(300, 150, 500, 400), KernelBox(500, 300, 300, 200)]
    ref = count_file(EVT3, kernels, 500, t0_us=t0_us, method="numpy")
    assert ref.in_kernels > 15_000
    for chunk in (4096, 10_002, 1 << 20):
        same(count_file(EVT3, kernels, 500, t0_us=t0_us, threads=threads, chunk_bytes=chunk), ref)


def words_window(words, window, t0_us=None):
    """``window`` bounded in rows (:func:`.window_bound.bounded_window`) over the words' events."""
    ev, _ = decode_words("evt3", np.asarray(words, np.uint16), np.zeros(N_STATE, np.int64), 1280, 720)
    if not len(ev):
        return window
    start = int(ev["t"][0]) if t0_us is None else min(t0_us, int(ev["t"].min()))
    return bounded_window(start, ev["t"].max(), window)


def words_file(tmp_path, words):
    f = tmp_path / "w.raw"
    f.write_bytes(HEADER + np.asarray(words, "<u2").tobytes())
    return f


# random EVT 3.0 words in plausible proportions: rows (some beyond the sensor, many in the
# kernels), x (some beyond the sensor), vectors (near the edge too), time words stepping
# forward, repeated, backward and wrapping, and words of unknown or ignored types
_word = st.one_of(
    st.builds(lambda y: 0x0000 | y, st.one_of(st.integers(290, 345), st.integers(0, 719), st.integers(700, 2047))),
    st.builds(lambda p, x: 0x2000 | p << 11 | x, st.integers(0, 1), st.one_of(st.integers(590, 690), st.integers(0, 2047))),
    st.builds(lambda p, x: 0x3000 | p << 11 | x, st.integers(0, 1), st.one_of(st.integers(590, 680), st.integers(1260, 2047))),
    st.builds(lambda m: 0x4000 | m, st.integers(0, 0xFFF)),
    st.builds(lambda m: 0x5000 | m, st.integers(0, 0xFF)),
    st.builds(lambda t: 0x6000 | t, st.integers(0, 0xFFF)),
    st.builds(lambda t: 0x8000 | t, st.sampled_from([0, 1, 2, 3, 5, 2048, 4000, 4095])),
    st.builds(lambda t, v: t << 12 | v, st.sampled_from([0x1, 0x7, 0x9, 0xA, 0xB, 0xE, 0xF]), st.integers(0, 0xFFF)),
)


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(words=st.lists(st.one_of(_word, _word, st.builds(lambda y: y, st.just(0x8001))), min_size=0, max_size=4000),
       window=st.sampled_from([1, 7, 300, 5000]), t0=st.sampled_from([None, 0, 5000, 40_000]),
       nk=st.sampled_from([1, 2, 3]))
def test_fused_matches_decoder_on_random_words(tmp_path, words, window, t0, nk):
    f = words_file(tmp_path, words)
    kernels = [KernelBox(600, 300, 40, 40), KernelBox(620, 310, 60, 30), KernelBox(0, 0, 1280, 720)][:nk]
    window = words_window(words, window, t0)
    ref = count_file(f, kernels, window, t0_us=t0, method="numpy")
    for threads, chunk in ((1, 1024), (2, 1024), (2, 3000), (1, 1 << 20)):
        same(count_file(f, kernels, window, t0_us=t0, threads=threads, chunk_bytes=chunk), ref)


@settings(max_examples=80, deadline=None)
@given(words=st.lists(_word, min_size=0, max_size=3000), cut=st.integers(0, 3000))
def test_advance_gives_the_decoders_state(words, cut):
    """evt3_advance (no decoding) against the full kernel's state at any cut."""

    w = np.asarray(words, np.uint16)
    w.flags.writeable = False
    cut = min(cut, len(w))
    lut = kernel_lut(TWO, 1280, 720)
    tb = Evt3Tables.build(lut)
    st_full = np.zeros(N_STATE, np.int64)
    cs = np.array([0, 1, -1, 0, 0, 0], np.int64)
    counts = np.zeros((1 << 16, 2), np.int64)
    out = np.zeros(3, np.int64)
    i = 0
    while i < cut:
        evt3_count(w[:cut], i, st_full, 1280, 720, lut, 1 << 12, counts, cs, 2, tb.rows, tb.codes, tb.lanes,
                   tb.pop, out)
        if out[2]:  # a window beyond the counts: grow them, go on from where it stopped
            counts = np.zeros((out[2], 2), np.int64)
        i = out[1]
    st_adv = np.zeros(N_STATE, np.int64)
    evt3_advance(w[:cut], np.zeros(N_STATE, np.int64), st_adv)
    np.testing.assert_array_equal(st_adv[:ST_HAVE + 1], st_full[:ST_HAVE + 1])


def test_counts_grow_over_a_long_sparse_stream(tmp_path):
    """One event every 4096 us for 10 s in 1 us windows: the counts grow thousands of times
    over, by the kernels' own stops before the time words that leave them."""
    words = []
    for k in range(2500):
        words += [0x8000 | (k & 0xFFF), 0x6000 | 7, 0x0000 | 310, 0x2000 | 1 << 11 | 625]
    f = words_file(tmp_path, words)
    for threads in (1, 2):
        res = count_file(f, TWO, 1, threads=threads, chunk_bytes=1024)
        assert res.events == res.in_kernels == 2500
        assert res.net.shape[0] == 2499 * 4096 + 1
        assert res.net[::4096, 0].sum() == 2500 and res.net[:, 0].sum() == 2500
        assert res.net[:, 1].sum() == 2500  # (625, 310) is in both kernels


def camera_like_words(seed, rare, n=24_000):
    """A long stream of mostly EVT_ADDR_Y / EVT_ADDR_X / EVT_TIME_LOW words, as a camera
    writes them (the time steps forward by a few us, sometimes back within its EVT_TIME_HIGH;
    EVT_TIME_HIGH at each carry, crossing the 24-bit wrap), with a rare word (vector, base x, corrupt or ignored
    type, a repeated time high) at random places, at rate ``rare``. Returns the words and
    the first time [us]."""
    rng = np.random.default_rng(seed)
    t = int(rng.choice([100, (1 << 24) - 3000, int(rng.integers(100, 1 << 24))]))
    out = [0x8000 | (t >> 12) & 0xFFF, 0x6000 | t & 0xFFF]
    rare_words = [0x3000 | 1 << 11 | 605, 0x3000 | 1275, 0x4000 | 0xA5F, 0x5000 | 0x3C, 0x1000 | 5, 0x9123,
                  0xA001, 0xE0FF, 0x7012, 0xF345]
    u = rng.random(n)
    pick = rng.choice(rare_words, n).tolist()
    dt = rng.choice([1, 1, 2, 3, 7, -1, -3], n).tolist()
    has_y = (rng.random(n) < 0.7).tolist()
    ys = np.where(rng.random(n) < 0.5, rng.integers(280, 350, n), rng.integers(0, 720, n))
    ys = np.where(rng.random(n) < 0.1, 900, ys).tolist()  # beyond the sensor
    xs = np.where(rng.random(n) < 0.5, rng.integers(590, 690, n), rng.integers(0, 1280, n))
    xs = (np.where(rng.random(n) < 0.1, 1500, xs) | rng.integers(0, 2, n) << 11).tolist()
    for i in range(n):
        if u[i] < rare:
            out.append(pick[i] if pick[i] != 0x9123 else 0x8000 | (t >> 12) & 0xFFF)
        elif u[i] < 0.25:
            t_new = t + dt[i] if (t + dt[i]) >> 12 >= t >> 12 else t + 1  # back only within a time high
            if t_new >> 12 != t >> 12:
                out.append(0x8000 | (t_new >> 12) & 0xFFF)
            out.append(0x6000 | t_new & 0xFFF)
            t = t_new
        else:
            if has_y[i]:
                out.append(ys[i])
            out.append(0x2000 | xs[i])
    return out, out[0] % 4096 << 12 | out[1] % 4096


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2**32 - 1), rare=st.sampled_from([0.0, 1e-4, 2e-3, 3e-2]),
       window=st.sampled_from([1, 5, 64, 997, 4096, 70_000]), t0=st.sampled_from([None, 0, 3000]),
       nk=st.sampled_from([1, 2]))
def test_fused_matches_decoder_on_camera_like_streams(tmp_path, seed, rare, window, t0, nk):
    """Long streams of common words, where the table kernel reads whole sub-blocks unchecked:
    window changes, time steps back, wraps and rare words fall anywhere in them."""
    words, start = camera_like_words(seed, rare)
    t0 = None if t0 is None else start + t0
    f = words_file(tmp_path, words)
    kernels = TWO[:nk]
    ref = count_file(f, kernels, window, t0_us=t0, method="numpy")
    assert ref.events > 5000
    for threads, chunk in ((1, 1 << 20), (1, 2050), (2, 4096)):
        same(count_file(f, kernels, window, t0_us=t0, threads=threads, chunk_bytes=chunk), ref)
