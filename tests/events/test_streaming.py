"""Chunk-by-chunk counting (the runtime's path) against count_file on the same words."""

import numpy as np
import pytest

from ebvs_cert.events import (
    EVENT_DTYPE,
    KernelBox,
    count_file,
    encode_evt3,
    evt3_stream_count,
    evt3_time_span,
    kernel_lut,
    stream_count,
    write_evt3,
)
from ebvs_cert.events.evt3 import N_STATE

KERNELS = [KernelBox(0, 0, 32, 32), KernelBox(16, 0, 48, 64)]
WINDOW = 500


def events(n=20_000, seed=1):
    rng = np.random.default_rng(seed)
    ev = np.zeros(n, EVENT_DTYPE)
    ev["t"] = np.sort(rng.integers(0, 300_000, n)) + 16_700_000  # crosses the 24-bit wrap
    ev["x"], ev["y"] = rng.integers(0, 64, n), rng.integers(0, 64, n)
    ev["p"] = np.where(rng.random(n) < 0.5, 1, -1)
    return ev


@pytest.mark.parametrize("chunk", [64, 1000, 1 << 20])
def test_evt3_stream_count_matches_count_file(tmp_path, chunk):
    ev = events()
    f = tmp_path / "s.raw"
    write_evt3(f, ev, 64, 64)
    ref = count_file(f, KERNELS, WINDOW, method="numpy")
    words = encode_evt3(ev)
    words.flags.writeable = False  # as the runtime passes them (one compiled version)
    lut = kernel_lut(KERNELS, 64, 64)
    base = int(ev["t"][0])
    st, info = np.zeros(N_STATE, np.int64), np.zeros(7, np.int64)
    rows = (int(ev["t"][-1]) - base) // WINDOW + 1
    counts, totals = np.zeros((rows, 2), np.int64), np.zeros(rows, np.int64)
    for i in range(0, len(words), chunk):
        w = words[i:i + chunk]
        assert evt3_time_span(w, st) <= int(ev["t"][-1])
        assert evt3_stream_count(w, st, 64, 64, lut, base, WINDOW, counts, totals, 2, info) >= 0
    np.testing.assert_array_equal(counts[: ref.net.shape[0]], ref.net)
    assert totals.sum() == info[0] == len(ev)
    assert info[2] == ev["t"][-1] and info[3] == np.diff(ev["t"]).max()


def test_evt3_stream_count_signals_a_short_buffer():
    ev = events(2000)
    words = encode_evt3(ev)
    words.flags.writeable = False  # as the runtime passes them (one compiled version)
    lut = kernel_lut(KERNELS, 64, 64)
    st, info = np.zeros(N_STATE, np.int64), np.zeros(7, np.int64)
    counts, totals = np.zeros((3, 2), np.int64), np.zeros(3, np.int64)
    assert evt3_stream_count(words, st, 64, 64, lut, int(ev["t"][0]), WINDOW, counts, totals, 2, info) == -1
    assert evt3_time_span(words, np.zeros(N_STATE, np.int64)) == ev["t"][-1]


def test_stream_count_of_decoded_events():
    ev = events(5000)
    lut = kernel_lut(KERNELS, 64, 64)
    base = int(ev["t"][100])
    rows = (int(ev["t"][-1]) - base) // WINDOW + 1
    counts, totals = np.zeros((rows, 2), np.int64), np.zeros(rows, np.int64)
    before = stream_count(ev["t"], ev["x"], ev["y"], ev["p"], lut, base, WINDOW, counts, totals, 2)
    assert before == int((ev["t"] < base).sum()) and totals.sum() == len(ev) - before
    inside = (ev["x"] < 32) & (ev["y"] < 32) & (ev["t"] >= base)
    assert counts[:, 0].sum() == ev["p"][inside].sum()
