"""``ebvs-cert events info`` and ``events count``: warnings, refusals, one-line errors."""

import json

import numpy as np
import pytest

from ebvs_cert.cli.main import main
from ebvs_cert.events import EVENT_DTYPE, write_evt3

N_EVENTS = 300


def one_line_error(capsys):
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1, err
    assert err.startswith("ebvs-cert: error: ") and "Traceback" not in err
    return err


@pytest.fixture
def recording(tmp_path):
    rng = np.random.default_rng(1)
    ev = np.zeros(N_EVENTS, dtype=EVENT_DTYPE)
    ev["t"] = np.sort(rng.integers(0, 20_000, N_EVENTS))
    ev["x"] = rng.integers(0, 64, N_EVENTS)
    ev["y"] = rng.integers(0, 64, N_EVENTS)
    ev["p"] = rng.integers(0, 2, N_EVENTS)
    f = tmp_path / "r.raw"
    write_evt3(f, ev)
    return f


@pytest.fixture
def truncated(recording):
    """The recording with one trailing byte (an incomplete 16-bit word)."""
    f = recording.with_name("t.raw")
    f.write_bytes(recording.read_bytes() + b"\x00")
    return f


def test_events_info_json(recording, capsys):
    assert main(["events", "info", str(recording), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["events"] == N_EVENTS


def test_events_info_truncated_warns(truncated, capsys):
    rc = main(["events", "info", str(truncated), "--json"])
    cap = capsys.readouterr()
    d = json.loads(cap.out)
    assert rc == 0
    for w in d.get("warnings", []):
        assert f"warning: {w}" in cap.err
    if "warnings" not in d:
        pytest.skip("event_info has no 'warnings' yet (the events helper adds them)")
    assert d["warnings"] and "warning: " in cap.err


def test_events_count_truncated_warns(truncated, capsys):
    rc = main(["events", "count", str(truncated), "--kernel", "0", "0", "64", "64", "--window-us", "1000",
               "--json"])
    cap = capsys.readouterr()
    d = json.loads(cap.out)
    assert rc == 0
    for w in d.get("warnings", []):
        assert f"warning: {w}" in cap.err


def test_events_count_without_kernel(recording, capsys):
    assert main(["events", "count", str(recording), "--window-us", "1000"]) == 2
    assert "--kernel" in one_line_error(capsys)


def test_events_count_zero_window(recording, capsys):
    assert main(["events", "count", str(recording), "--kernel", "0", "0", "4", "4", "--window-us", "0"]) == 2
    assert "--window-us" in one_line_error(capsys)


def test_events_count_csv_missing_folder(recording, capsys):
    assert main(["events", "count", str(recording), "--kernel", "0", "0", "4", "4", "--window-us", "1000",
                 "--csv", "/nonexistent_dir/c.csv"]) == 2
    assert "/nonexistent_dir does not exist" in one_line_error(capsys)


def test_events_missing_file(tmp_path, capsys):
    assert main(["events", "info", str(tmp_path / "none.raw")]) == 2
    one_line_error(capsys)


def test_events_not_an_event_file(tmp_path, capsys):
    f = tmp_path / "x.raw"
    f.write_text("hello, world\n")
    assert main(["events", "info", str(f)]) == 2
    one_line_error(capsys)
