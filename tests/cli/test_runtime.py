"""``ebvs-cert calibrate``, ``run`` and ``sim-in-the-loop``: refusals and one-line errors.

The successful runs are in tests/runtime (``test_cli_run_replay``, ``test_calibrate_from_recording``).
"""

import pytest

from ebvs_cert.cli.main import main
from ebvs_cert.cli.runtime import read_truth
from ebvs_cert.exceptions import ConfigError


def one_line_error(capsys):
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1, err
    assert err.startswith("ebvs-cert: error: ") and "Traceback" not in err
    return err


@pytest.fixture
def events_file(tmp_path):
    f = tmp_path / "e.raw"
    f.write_bytes(b"")
    return f


@pytest.mark.parametrize("content", ["hello\nworld\n", "t_us\n1\n2\n3\n", "t_us,x_m\n", "\x00\xff\xfe binary"])
def test_calibrate_truth_not_a_csv(tmp_path, events_file, capsys, content):
    truth = tmp_path / "truth.txt"
    truth.write_bytes(content.encode("latin-1"))
    assert main(["calibrate", "--events", str(events_file), "--truth", str(truth)]) == 2
    assert "ground truth" in one_line_error(capsys)


def test_calibrate_truth_missing(tmp_path, events_file, capsys):
    assert main(["calibrate", "--events", str(events_file), "--truth", str(tmp_path / "none.csv")]) == 2
    assert "cannot read ground truth" in one_line_error(capsys)


def test_calibrate_out_missing_folder(tmp_path, events_file, capsys):
    truth = tmp_path / "truth.csv"
    truth.write_text("t_us,x_m\n0,0\n1000,0.1\n")
    assert main(["calibrate", "--events", str(events_file), "--truth", str(truth),
                 "--out", "/nonexistent_dir/s.toml"]) == 2
    assert "--out" in one_line_error(capsys)


def test_read_truth(tmp_path):
    f = tmp_path / "t.csv"
    f.write_text("t_us,x_m\n0,0.0\n1000,0.5\n")
    t, x = read_truth(str(f))
    assert list(t) == [0.0, 1000.0] and list(x) == [0.0, 0.5]
    f.write_text("t_us,x_m\n0,nan\n1000,0.5\n")
    with pytest.raises(ConfigError, match="not finite"):
        read_truth(str(f))


def test_run_missing_source(tmp_path, capsys):
    assert main(["run", "--source", str(tmp_path / "none.raw")]) == 2
    one_line_error(capsys)


def test_run_bad_actuator(tmp_path, capsys):
    assert main(["run", "--source", "udp://nohost", "--actuator", "can0"]) == 2
    one_line_error(capsys)


def test_sim_in_the_loop_log_missing_folder(capsys):
    assert main(["sim-in-the-loop", "--duration", "1", "--log", "/nonexistent_dir/l.csv"]) == 2
    assert "--log" in one_line_error(capsys)
