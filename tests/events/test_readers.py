"""Readers and counters on the real recordings, against independent decoders; fuzzing."""

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ebvs_cert.events import (
    EVENT_DTYPE,
    KernelBox,
    count_arrays_numpy,
    count_file,
    detect_format,
    event_info,
    open_events,
    write_aedat4,
    write_evt3,
)
from ebvs_cert.exceptions import EventFormatError

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
EVT3 = DATA / "evt3_sample.raw"
EVT2 = DATA / "evt2_sample.raw"
needs_data = pytest.mark.skipif(not EVT3.exists(), reason="../shared/data not present")
evt3 = pytest.importorskip("evt3")


def independent_evt2(path):
    """A vectorised numpy decode of EVT 2.0 (no state machine shared with ours)."""
    raw = path.read_bytes()
    pos = 0
    while raw[pos:pos + 1] == b"%":
        pos = raw.index(b"\n", pos) + 1
    w = np.frombuffer(raw[pos: pos + (len(raw) - pos) // 4 * 4], "<u4").astype(np.int64)
    typ = w >> 28
    th = np.where(typ == 8, w & 0xFFFFFFF, -1)
    seen = np.maximum.accumulate(np.where(th >= 0, np.arange(len(w)), -1))
    cd = ((typ == 0) | (typ == 1)) & (seen >= 0)
    ev = np.empty(int(cd.sum()), EVENT_DTYPE)
    ev["t"] = (th[seen[cd]] << 6) | ((w[cd] >> 22) & 0x3F)
    ev["x"] = (w[cd] >> 11) & 0x7FF
    ev["y"] = w[cd] & 0x7FF
    ev["p"] = np.where(typ[cd] == 1, 1, -1)
    return ev


@needs_data
def test_evt3_info_and_events_match_evt3_package():
    ref = evt3.decode_file(str(EVT3))
    info = event_info(EVT3)
    assert info["format"] == "evt3" and (info["width"], info["height"]) == (1280, 720)
    assert info["events"] == len(ref) == 219_596
    assert info["positive"] == int((ref.p > 0).sum())
    assert info["t_first_us"] == int(ref.t[0]) and info["t_last_us"] == int(ref.t[-1])
    assert info["t_last_us"] - info["t_first_us"] < 9_000  # 8.8 ms: the decoder timestamp trap avoided
    ev = np.concatenate(list(open_events(EVT3, chunk_bytes=4096)))
    np.testing.assert_array_equal(ev["t"], ref.t.astype(np.int64))
    np.testing.assert_array_equal(ev["x"], ref.x)
    np.testing.assert_array_equal(ev["y"], ref.y)
    np.testing.assert_array_equal(ev["p"] > 0, ref.p > 0)


@needs_data
def test_evt2_matches_independent_decode():
    ref = independent_evt2(EVT2)
    info = event_info(EVT2)
    assert info["format"] == "evt2" and (info["width"], info["height"]) == (640, 480)
    assert info["events"] == len(ref) == 539_481
    ev = np.concatenate(list(open_events(EVT2, chunk_bytes=10_000)))
    for f in ("t", "x", "y", "p"):
        np.testing.assert_array_equal(ev[f], ref[f])


@needs_data
@pytest.mark.parametrize("method", ["fused", "compiled", "numpy"])
@pytest.mark.parametrize("window_us", [100, 1000, 3333])
def test_counts_match_independent_decoders_every_window(method, window_us):
    ref3 = evt3.decode_file(str(EVT3))
    e3 = np.empty(len(ref3), EVENT_DTYPE)
    e3["t"], e3["x"], e3["y"], e3["p"] = ref3.t, ref3.x, ref3.y, np.where(ref3.p > 0, 1, -1)
    for path, ref, kernels in (
        (EVT3, e3, [KernelBox(600, 300, 40, 40), KernelBox(0, 0, 1280, 720), KernelBox(620, 310, 30, 30)]),
        (EVT2, independent_evt2(EVT2), [KernelBox(300, 200, 40, 40), KernelBox(0, 0, 640, 480)]),
    ):
        res = count_file(path, kernels, window_us, method=method)
        want, t0 = count_arrays_numpy(ref, kernels, window_us)
        assert res.t0_us == t0 == int(ref["t"][0])
        np.testing.assert_array_equal(res.net, want)
        # kernel 1 is the whole sensor: its counts add up to ON - OFF of the file
        assert res.net[:, 1].sum() == (ref["p"] > 0).sum() - (ref["p"] < 0).sum()


@needs_data
def test_count_with_given_t0(tmp_path):
    res = count_file(EVT3, [KernelBox(0, 0, 1280, 720)], 1000, t0_us=11_720_000)
    assert res.t0_us == 11_720_000 and res.before_t0 > 0
    assert res.before_t0 + res.in_kernels == 219_596


def test_cli_events_json(capsys):
    import json

    from ebvs_cert.cli.main import main

    if not EVT3.exists():
        pytest.skip("no data")
    assert main(["events", "info", str(EVT3), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert {"format", "width", "height", "events", "positive", "negative", "t_first_us", "t_last_us"} <= set(d)
    assert main(["events", "count", str(EVT3), "--kernel", "600", "300", "40", "40", "--window-us", "1000",
                 "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert {"window_us", "t0_us", "kernels", "net"} <= set(d) and len(d["net"]) == 9


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize("content, match", [
    (b"", "unknown event format"),
    (b"\x00\x01\x02\x03" * 100, "unknown event format"),
    (b"% Date today\n% nothing here\n" + b"\x00" * 64, "header names no known event format"),
    (b"% evt 3.0\n% truncated header without newline", "without newline"),
])
def test_bad_files_clear_errors(tmp_path, content, match):
    f = tmp_path / "bad.raw"
    f.write_bytes(content)
    with pytest.raises(EventFormatError, match=match):
        event_info(f)


def test_missing_file():
    with pytest.raises(EventFormatError, match="no such file"):
        detect_format("/nonexistent.raw")


def test_truncated_file_reports_trailing_bytes(tmp_path):
    ev = np.zeros(10, EVENT_DTYPE)
    ev["t"] = np.arange(10) * 5
    ev["x"], ev["y"], ev["p"] = 3, 4, 1
    f = tmp_path / "t.raw"
    write_evt3(f, ev)
    f.write_bytes(f.read_bytes() + b"\x01")  # one stray byte
    info = event_info(f)
    assert info["events"] == 10 and info["trailing_bytes"] == 1
    assert info["warnings"] == ["file ends inside a word: 1 trailing byte ignored (truncated recording?)"]


def test_out_of_sensor_addresses_counted_as_corrupt(tmp_path):
    ev = np.zeros(5, EVENT_DTYPE)
    ev["t"] = np.arange(5)
    ev["x"] = [1, 2, 1500, 3, 2000]  # beyond a 1280 x 720 sensor
    ev["y"], ev["p"] = 1, 1
    f = tmp_path / "c.raw"
    write_evt3(f, ev, width=1280, height=720)
    info = event_info(f)
    assert info["events"] == 3 and info["corrupt_words"] == 2
    assert info["warnings"] == ["2 corrupt words skipped (unknown word type, event before the first time word, "
                                "or address outside the sensor)"]


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(payload=st.binary(min_size=0, max_size=3000), fmt=st.sampled_from(["evt 3.0", "evt 2.0", "evt 2.1"]))
def test_fuzz_decoders_never_crash(tmp_path, payload, fmt):
    f = tmp_path / "fuzz.raw"
    f.write_bytes(f"% {fmt}\n% geometry 1280x720\n% end\n".encode() + payload)
    info = event_info(f)
    assert info["events"] >= 0 and info["corrupt_words"] >= 0
    res = count_file(f, [KernelBox(0, 0, 1280, 720)], 1000, method="fused")
    ref = count_file(f, [KernelBox(0, 0, 1280, 720)], 1000, method="numpy")
    np.testing.assert_array_equal(res.net, ref.net)
    assert res.net.sum() == info["positive"] - info["negative"] or res.before_t0 > 0


def test_csv_npz_roundtrip(tmp_path):
    ev = np.zeros(100, EVENT_DTYPE)
    ev["t"] = np.arange(100) * 7 + 5000
    ev["x"], ev["y"] = np.arange(100) % 30, np.arange(100) % 20
    ev["p"] = np.where(np.arange(100) % 3, 1, -1)
    np.savetxt(tmp_path / "a.csv", np.c_[ev["t"], ev["x"], ev["y"], (ev["p"] > 0)], fmt="%d", delimiter=",",
               header="t,x,y,p", comments="")
    np.savetxt(tmp_path / "b.csv", np.c_[ev["x"], ev["y"], (ev["p"] > 0), ev["t"]], fmt="%d", delimiter=",")
    np.savez(tmp_path / "c.npz", t=ev["t"], x=ev["x"], y=ev["y"], p=ev["p"])
    for name in ("a.csv", "b.csv", "c.npz"):
        got = np.concatenate(list(open_events(tmp_path / name)))
        for f in ("t", "x", "y", "p"):
            np.testing.assert_array_equal(got[f], ev[f])


def test_dat_reader(tmp_path):
    n = 50
    t = np.arange(n, dtype="<u4") * 3
    x, y, p = np.arange(n) % 40, np.arange(n) % 30, np.arange(n) % 2
    data = (x | (y << 14) | (p << 28)).astype("<u4")
    body = np.empty(2 * n, "<u4")
    body[0::2], body[1::2] = t, data
    f = tmp_path / "e.dat"
    f.write_bytes(b"% Data file containing CD events.\n% Height 480\n% Width 640\n" + bytes([12, 8]) + body.tobytes())
    assert detect_format(f) == "dat"
    ev = np.concatenate(list(open_events(f)))
    np.testing.assert_array_equal(ev["t"], t)
    np.testing.assert_array_equal(ev["x"], x)
    np.testing.assert_array_equal(ev["p"], np.where(p, 1, -1))


def test_aedat4_roundtrip_through_the_aedat_package(tmp_path):
    """Our AEDAT 4 writer, read back by the aedat package (which verifies the flatbuffers):
    every event, the sensor size, info and counts as for the same events in EVT 3.0."""
    pytest.importorskip("aedat")
    rng = np.random.default_rng(3)
    n = 20_000
    ev = np.zeros(n, EVENT_DTYPE)
    ev["t"] = np.sort(rng.integers(0, 2_000_000, n)) + 7_000_000
    ev["x"], ev["y"] = rng.integers(0, 640, n), rng.integers(0, 480, n)
    ev["p"] = np.where(rng.random(n) < 0.4, 1, -1)
    f = tmp_path / "e.aedat4"
    write_aedat4(f, ev, 640, 480, packet_events=3000)
    assert detect_format(f) == "aedat4"
    r = open_events(f)
    assert (r.width, r.height) == (640, 480)
    got = np.concatenate(list(r))
    for k in ("t", "x", "y", "p"):
        np.testing.assert_array_equal(got[k], ev[k])
    info = event_info(f)
    assert (info["format"], info["events"], info["positive"]) == ("aedat4", n, int((ev["p"] > 0).sum()))
    kernels = [KernelBox(100, 100, 200, 200), KernelBox(0, 0, 640, 480)]
    want, _ = count_arrays_numpy(ev, kernels, 1000)
    for method in ("compiled", "numpy"):
        np.testing.assert_array_equal(count_file(f, kernels, 1000, method=method).net, want)


def test_aedat4_bad_files(tmp_path, monkeypatch):
    pytest.importorskip("aedat")
    ev = np.zeros(100, EVENT_DTYPE)
    ev["t"] = np.arange(100)
    f = tmp_path / "e.aedat4"
    write_aedat4(f, ev, 64, 64, packet_events=40)
    cut = tmp_path / "cut.aedat4"
    cut.write_bytes(f.read_bytes()[:-30])  # the last packet truncated
    with pytest.raises(EventFormatError, match="corrupt AEDAT 4 packet"):
        list(open_events(cut))
    head = tmp_path / "head.aedat4"
    head.write_bytes(f.read_bytes()[:40])  # the header itself truncated
    with pytest.raises(EventFormatError, match="not a readable AEDAT 4"):
        open_events(head)
    bad = ev.copy()
    bad["x"][5] = 70
    with pytest.raises(EventFormatError, match="outside"):
        write_aedat4(tmp_path / "x.aedat4", bad, 64, 64)
    import sys

    monkeypatch.setitem(sys.modules, "aedat", None)
    with pytest.raises(EventFormatError, match="pip install"):
        open_events(f)
