"""The EVT 3.0 core against two oracles that share no code with it: the `evt3` package (on a
real recording) and a small pure-Python decoder written here from the format's description
(docs of ebvs_cert.events.evt3 and ../shared/data/README.md), on real and random words."""

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ebvs_cert.events import EVENT_DTYPE, KernelBox, count_arrays_numpy, count_file, decode_words
from ebvs_cert.events.evt3 import N_STATE, ST_BAD

from .window_bound import bounded_window

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
EVT3 = DATA / "evt3_sample.raw"
HEADER = b"% evt 3.0\n% format EVT3;height=720;width=1280\n% end\n"
WIDTH, HEIGHT = 1280, 720
evt3 = pytest.importorskip("evt3")


def oracle_decode(words, width=WIDTH, height=HEIGHT):
    """EVT 3.0 read from the spec, one Python int at a time: (events as a list of
    (t, x, y, on) tuples, corrupt words and invalid events)."""
    out, corrupt = [], 0
    high = None  # no EVT_TIME_HIGH yet: events have no time base
    low = epoch = row = base = base_on = 0

    def emit(columns, on):
        nonlocal corrupt
        for x in columns:
            if high is None or x >= width or row >= height:
                corrupt += 1
            else:
                out.append((epoch * 2**24 + high * 4096 + low, x, row, on))

    for word in (int(w) for w in words):
        kind, payload = word >> 12, word & 0xFFF
        if kind == 0x8:  # EVT_TIME_HIGH: a drop of at least 2^11 is a 24-bit wrap
            if high is not None and high - payload >= 2048:
                epoch += 1
            high = payload
        elif kind == 0x6:  # EVT_TIME_LOW
            low = payload
        elif kind == 0x0:  # EVT_ADDR_Y
            row = payload % 2048
        elif kind == 0x2:  # EVT_ADDR_X: one event
            emit([payload % 2048], payload // 2048)
        elif kind == 0x3:  # VECT_BASE_X
            base, base_on = payload % 2048, payload // 2048
        elif kind in (0x4, 0x5):  # VECT_12 / VECT_8
            n = 12 if kind == 0x4 else 8
            emit([base + b for b in range(n) if payload >> b & 1], base_on)
            base += n
        elif kind in (0x7, 0xA, 0xE, 0xF):  # continued, trigger, others: no CD event
            pass
        else:
            corrupt += 1
    return out, corrupt


def as_events(tuples):
    ev = np.zeros(len(tuples), EVENT_DTYPE)
    if tuples:
        a = np.array(tuples, np.int64)
        ev["t"], ev["x"], ev["y"], ev["p"] = a[:, 0], a[:, 1], a[:, 2], np.where(a[:, 3] > 0, 1, -1)
    return ev


def ours(words, chunk=None):
    st = np.zeros(N_STATE, np.int64)
    w = np.asarray(words, np.uint16)
    chunk = chunk or max(len(w), 1)
    parts = [decode_words("evt3", w[i:i + chunk], st, WIDTH, HEIGHT)[0] for i in range(0, len(w), chunk)]
    return (np.concatenate(parts) if parts else np.zeros(0, EVENT_DTYPE)), int(st[ST_BAD])


def payload_words(path):
    raw = path.read_bytes()
    pos = 0
    while raw[pos:pos + 1] == b"%":
        pos = raw.index(b"\n", pos) + 1
    return np.frombuffer(raw[pos: pos + (len(raw) - pos) // 2 * 2], "<u2")


@pytest.mark.skipif(not EVT3.exists(), reason="../shared/data not present")
def test_oracle_and_decoder_agree_on_the_real_recording():
    words = payload_words(EVT3)
    ref, corrupt = oracle_decode(words)
    ref = as_events(ref)
    pkg = evt3.decode_file(str(EVT3))  # the oracle itself checked against the evt3 package
    np.testing.assert_array_equal(ref["t"], pkg.t.astype(np.int64))
    np.testing.assert_array_equal(ref["x"], pkg.x)
    got, bad = ours(words, chunk=4097)
    assert bad == corrupt == 0
    for f in ("t", "x", "y", "p"):
        np.testing.assert_array_equal(got[f], ref[f])


_word = st.one_of(
    st.builds(lambda y: y, st.one_of(st.integers(0, 719), st.integers(700, 2047))),
    st.builds(lambda p, x: 0x2000 | p << 11 | x, st.integers(0, 1), st.integers(0, 2047)),
    st.builds(lambda p, x: 0x3000 | p << 11 | x, st.integers(0, 1), st.one_of(st.integers(0, 40), st.integers(1260, 2047))),
    st.builds(lambda m: 0x4000 | m, st.integers(0, 0xFFF)),
    st.builds(lambda m: 0x5000 | m, st.integers(0, 0xFFF)),  # bits 8-11 of VECT_8 are not events
    st.builds(lambda t: 0x6000 | t, st.integers(0, 0xFFF)),
    st.builds(lambda t: 0x8000 | t, st.sampled_from([0, 1, 2, 2047, 2048, 4000, 4095])),
    st.builds(lambda k, v: k << 12 | v, st.integers(0, 15), st.integers(0, 0xFFF)),  # any type at all
)


@settings(max_examples=150, deadline=None)
@given(words=st.lists(_word, max_size=2000), chunk=st.sampled_from([None, 1, 7, 500]))
def test_decoder_matches_the_oracle_on_random_words(words, chunk):
    ref, corrupt = oracle_decode(words)
    got, bad = ours(words, chunk)
    assert bad == corrupt
    ref = as_events(ref)
    for f in ("t", "x", "y", "p"):
        np.testing.assert_array_equal(got[f], ref[f])


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(words=st.lists(_word, max_size=3000), window=st.sampled_from([1, 300, 5000]))
def test_fused_counts_match_the_oracle(tmp_path, words, window):
    """Counting with the oracle's events and numpy against the fused kernels (either thread count)."""
    f = tmp_path / "w.raw"
    f.write_bytes(HEADER + np.asarray(words, "<u2").tobytes())
    ref, corrupt = oracle_decode(words)
    ref = as_events(ref)
    if len(ref):
        window = bounded_window(ref["t"][0], ref["t"].max(), window)
    kernels = [KernelBox(0, 0, 40, 720), KernelBox(0, 0, 1280, 720)]
    # the oracle's events may step back in time (a real stream's TIME_LOW does); count_file
    # keeps the file order, as count_arrays_numpy does on the same events
    want, t0 = count_arrays_numpy(ref, kernels, window)
    for threads in (1, 2):
        res = count_file(f, kernels, window, threads=threads, chunk_bytes=1024)
        assert (res.events, res.corrupt, res.t0_us) == (len(ref), corrupt, t0)
        np.testing.assert_array_equal(res.net, want)
