"""The public counting API: CountResult (to_dict, CSV, warnings), the three routes agreeing,
truncated and corrupt recordings reported, bad arguments refused."""

import csv
import json

import numpy as np
import pytest

from ebvs_cert.events import (
    EVENT_DTYPE,
    CountResult,
    KernelBox,
    count_arrays,
    count_file,
    kernel_lut,
    write_evt3,
)
from ebvs_cert.exceptions import EventFormatError

METHODS = [("fused", 1), ("fused", 2), ("compiled", None), ("numpy", None)]
EVT2_HEADER = b"% evt 2.0\n% geometry 640x480\n% end\n"


def events(n=2000, seed=0):
    rng = np.random.default_rng(seed)
    ev = np.zeros(n, EVENT_DTYPE)
    ev["t"] = np.sort(rng.integers(0, 50_000, n)) + 20_000
    ev["x"], ev["y"] = rng.integers(0, 64, n), rng.integers(0, 64, n)
    ev["p"] = np.where(rng.random(n) < 0.5, 1, -1)
    return ev


@pytest.fixture
def recording(tmp_path):
    f = tmp_path / "r.raw"
    write_evt3(f, events(), width=64, height=64)
    return f


@pytest.mark.parametrize("method, threads", METHODS)
def test_clean_file_has_no_warnings(recording, method, threads):
    res = count_file(recording, [KernelBox(0, 0, 32, 32)], 1000, method=method, threads=threads)
    assert res.warnings == () and res.to_dict()["warnings"] == []
    assert res.events == 2000


@pytest.mark.parametrize("method, threads", METHODS)
def test_truncated_recording_warns(recording, method, threads):
    recording.write_bytes(recording.read_bytes() + b"\x01")  # the file ends inside a word
    res = count_file(recording, [KernelBox(0, 0, 32, 32)], 1000, method=method, threads=threads,
                     chunk_bytes=1024)
    assert res.warnings == ("file ends inside a word: 1 trailing byte ignored (truncated recording?)",)
    assert res.to_dict()["warnings"] == list(res.warnings)
    assert res.events == 2000


@pytest.mark.parametrize("method, threads", METHODS)
def test_corrupt_words_warn(recording, method, threads):
    data = bytearray(recording.read_bytes())
    data += np.array([0x1234, 0x9000, 0xB001], "<u2").tobytes()  # three words of no known type
    recording.write_bytes(bytes(data))
    res = count_file(recording, [KernelBox(0, 0, 32, 32)], 1000, method=method, threads=threads)
    assert res.corrupt == 3
    assert len(res.warnings) == 1 and res.warnings[0].startswith("3 corrupt words skipped")


def test_evt2_truncated_and_corrupt(tmp_path):
    words = [0x8000_0001, 0x1 << 28 | 5 << 11 | 3, 0x3000_0000]  # time, an ON event, a corrupt word
    f = tmp_path / "e2.raw"
    f.write_bytes(EVT2_HEADER + np.array(words, "<u4").tobytes() + b"\x00\x00")
    for method in ("fused", "numpy"):
        res = count_file(f, [KernelBox(0, 0, 640, 480)], 100, method=method)
        assert (res.events, res.corrupt) == (1, 1)
        assert [w.split(":")[0] for w in res.warnings] == ["file ends inside a word", "1 corrupt word skipped (unknown word type, event before the first time word, or address outside the sensor)"]


def test_to_dict_is_json_and_csv(recording, tmp_path):
    res = count_file(recording, [KernelBox(0, 0, 32, 32), KernelBox(10, 10, 5, 5)], 1000)
    d = json.loads(json.dumps(res.to_dict()))
    assert d["kernels"] == [[0, 0, 32, 32], [10, 10, 5, 5]] and len(d["net"]) == res.net.shape[0]
    assert {"window_us", "t0_us", "events", "events_in_kernels", "events_before_t0", "corrupt_words",
            "warnings"} <= set(d)
    res.write_csv(tmp_path / "c.csv")
    rows = list(csv.reader(open(tmp_path / "c.csv")))
    assert rows[0] == ["window", "t_start_us", "kernel0", "kernel1"] and len(rows) == res.net.shape[0] + 1
    assert int(rows[2][1]) == res.t0_us + 1000


def test_routes_agree_with_a_given_t0(recording):
    kernels = [KernelBox(0, 0, 32, 32), KernelBox(16, 16, 48, 48), KernelBox(0, 0, 64, 64)]
    ref = count_file(recording, kernels, 700, t0_us=40_000, method="numpy")
    assert ref.before_t0 > 0 and ref.t0_us == 40_000
    for method, threads in METHODS[:-1]:
        res = count_file(recording, kernels, 700, t0_us=40_000, method=method, threads=threads)
        np.testing.assert_array_equal(res.net, ref.net)
        assert (res.events, res.in_kernels, res.before_t0) == (ref.events, ref.in_kernels, ref.before_t0)


def test_count_arrays_continues_across_chunks():
    ev = events(5000, seed=3)
    lut = kernel_lut([KernelBox(0, 0, 32, 64)], 64, 64)
    whole, st = count_arrays(ev["t"], ev["x"], ev["y"], ev["p"], lut, 10)
    counts, state = None, None
    for i in range(0, len(ev), 777):
        e = ev[i:i + 777]
        counts, state = count_arrays(e["t"], e["x"], e["y"], e["p"], lut, 10, None, state, counts)
    np.testing.assert_array_equal(counts[: state[2] + 1], whole[: st[2] + 1])


@pytest.mark.parametrize("window", [0, -5, 1.5, "10"])
def test_bad_window_refused(recording, window):
    with pytest.raises(EventFormatError, match="window"):
        count_file(recording, [KernelBox(0, 0, 8, 8)], window)


def test_bad_method_refused(recording):
    with pytest.raises(EventFormatError, match="method"):
        count_file(recording, [KernelBox(0, 0, 8, 8)], 100, method="gpu")


def test_result_is_frozen(recording):
    res = count_file(recording, [KernelBox(0, 0, 8, 8)], 100)
    assert isinstance(res, CountResult)
    with pytest.raises(AttributeError):
        res.events = 3  # type: ignore[misc]
