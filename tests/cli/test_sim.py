"""``ebvs-cert simulate`` and ``codegen``: refusals before the long run starts."""

import pytest

from ebvs_cert.cli.main import main


def one_line_error(capsys):
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1, err
    assert err.startswith("ebvs-cert: error: ") and "Traceback" not in err
    return err


@pytest.fixture
def no_simulation(monkeypatch):
    """Fail if the simulation starts: these inputs must be refused before it."""
    import ebvs_cert.cli.sim as cli_sim

    def boom(*a, **k):
        raise AssertionError("the simulation started before the input was checked")

    monkeypatch.setattr(cli_sim, "simulate", boom)


@pytest.mark.parametrize("duration", ["0.001", "0.004"])
def test_simulate_too_short(capsys, no_simulation, duration):
    """Shorter than one window (0.001) or than the two the metrics need (0.004)."""
    assert main(["simulate", "--duration", duration]) == 2
    err = one_line_error(capsys)
    assert f"--duration {duration} s is shorter than 2 counting windows" in err


def test_simulate_zero_duration(capsys):
    assert main(["simulate", "--duration", "0"]) == 2
    assert "must be positive" in one_line_error(capsys)


def test_simulate_plot_missing_folder(capsys, no_simulation):
    assert main(["simulate", "--duration", "1", "--plot", "/nonexistent_dir/x.png"]) == 2
    assert "/nonexistent_dir does not exist" in one_line_error(capsys)


def test_simulate_plot_unknown_format(tmp_path, capsys, no_simulation):
    assert main(["simulate", "--duration", "1", "--plot", str(tmp_path / "x.foo")]) == 2
    assert "cannot write '.foo' figures" in one_line_error(capsys)


def test_simulate_events_out_missing_folder(capsys, no_simulation):
    assert main(["simulate", "--duration", "1", "--events-out", "/nonexistent_dir/e.raw"]) == 2
    assert "--events-out" in one_line_error(capsys)


def test_simulate_events_out_with_ideal(tmp_path, capsys, no_simulation):
    assert main(["simulate", "--ideal", "--events-out", str(tmp_path / "e.raw")]) == 2
    assert "drop --ideal" in one_line_error(capsys)


def test_simulate_even_median(capsys, no_simulation):
    assert main(["simulate", "--median", "4"]) == 2
    assert "odd" in one_line_error(capsys)


def test_simulate_plot_without_extension(tmp_path, capsys):
    """--plot FILE writes FILE.png and reports FILE.png."""
    import json

    rc = main(["simulate", "--ideal", "--duration", "0.5", "--plot", str(tmp_path / "run"), "--json"])
    d = json.loads(capsys.readouterr().out)
    assert rc == 0 and d["plot"] == str(tmp_path / "run.png") and (tmp_path / "run.png").exists()


def test_codegen_out_blocked_by_a_file(tmp_path, capsys):
    f = tmp_path / "f"
    f.write_text("")
    assert main(["codegen", "--out", str(f / "gen")]) == 2
    one_line_error(capsys)
