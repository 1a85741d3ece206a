"""``ebvs-cert certify``, ``certify-ltv``, ``stability-map`` and ``robust``."""

import json

import pytest

from ebvs_cert.cli.main import main

MATHIEU = "[[0, 1], [-(2.5 - 2*1.0*cos(2*t)), -0.2]]"
UNSTABLE = "[[-1 + 1.5*cos(t)**2, 1 - 1.5*sin(t)*cos(t)], [-1 - 1.5*sin(t)*cos(t), -1 + 1.5*sin(t)**2]]"


def run_json(capsys, *argv):
    rc = main(list(argv))
    out = capsys.readouterr().out
    return rc, json.loads(out)


def one_line_error(capsys):
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1, err
    assert err.startswith("ebvs-cert: error: ") and "Traceback" not in err
    return err


@pytest.fixture(scope="module")
def paper_json():
    """``certify --model paper --json`` run once for the tests that read its output."""
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(["certify", "--model", "paper", "--json"])
    return rc, json.loads(buf.getvalue())


def test_certify_json(paper_json):
    rc, data = paper_json
    assert rc == 0
    assert data["constant_P"]["alpha"] == pytest.approx(0.116941, rel=5e-6)


def test_bad_config_exit_code(tmp_path, capsys):
    f = tmp_path / "x.toml"
    f.write_text("[orbit]\nzz = 1\n")
    assert main(["certify", "--config", str(f)]) == 2
    assert "unknown key" in capsys.readouterr().err


def test_certify_json_acceptance(paper_json):
    """Issue 3 acceptance on the paper's setup (the paper's model)."""
    rc, d = paper_json
    assert rc == 0
    assert d["certified"] is True
    assert d["certified_rate"] >= 0.99 * d["floquet_rate"]
    assert d["certified_rate"] < d["floquet_rate"]
    assert [round(m[0], 4) for m in d["floquet_multipliers"]] == [0.8738, 0.1716]
    k = d["kappa"]
    assert k["alpha"] == pytest.approx(0.116941, rel=5e-6)
    assert k["kappa_star"] <= k["value"] < 0.6 * 2.638806
    iss = d["iss"]
    assert iss["paper_bound"] / iss["certified_radius"] >= 8
    assert iss["certified_radius"] >= iss["worst_case_lower"]
    assert d["constant_P"]["kappa"] == pytest.approx(2.638806, rel=5e-6)


def test_certify_ltv_mathieu_json(capsys):
    rc, d = run_json(capsys, "certify-ltv", "--matrix", "[[0, 1], [-(2.5 - 2*1.0*cos(2*t)), -0.2]]",
                     "--period", "pi", "--json")
    assert rc == 0
    for key in ("floquet_multipliers", "floquet_rate", "certified", "certified_rate", "kappa",
                "status", "solve_seconds"):
        assert key in d
    assert all(len(m) == 2 for m in d["floquet_multipliers"])
    assert d["floquet_rate"] == pytest.approx(0.1, rel=1e-9)  # complex pair: rate = c/2 exactly
    assert d["certified"] and d["certified_rate"] < d["floquet_rate"]


def test_certify_ltv_unstable_not_certified(capsys):
    rc, d = run_json(capsys, "certify-ltv", "--matrix",
                     "[[-1 + 1.5*cos(t)**2, 1 - 1.5*sin(t)*cos(t)], [-1 - 1.5*sin(t)*cos(t), -1 + 1.5*sin(t)**2]]",
                     "--period", "pi", "--json")
    assert rc == 1 and d["certified"] is False and d["certified_rate"] is None  # issue 9: exit 1
    assert "unstable" in d["status"]


def test_certify_ltv_bad_matrix(capsys):
    assert main(["certify-ltv", "--matrix", "[[0, 1], [-q, 0]]", "--period", "pi"]) == 2
    assert "substitute numbers" in capsys.readouterr().err


def test_stability_map_cli(tmp_path, capsys):
    out = tmp_path / "m.png"
    rc, d = run_json(capsys, "stability-map", "--out", str(out), "--n", "5", "--sdp-n", "0", "--json")
    assert rc == 0 and out.exists() and d["grid"] == 5


def test_robust_cli(capsys, tmp_path, monkeypatch):
    """The command's plumbing: the box, the proved region, the sampled one through the default
    executor and the store. The proved region runs without its Nelder-Mead search and its
    simulated comparison (8 of its 10 s): tests/certify/test_roa.py checks both in full."""
    import ebvs_cert.cli.certify as cli_certify
    from ebvs_cert.certify.roa import certify_region

    monkeypatch.setattr(cli_certify, "certify_region",
                        lambda setup: certify_region(setup, max_evals=0, simulate=False))
    store = tmp_path / "store"
    rc, d = run_json(capsys, "robust", "--roa", "--samples", "1", "--store", str(store), "--json")
    assert rc == 0 and d["box"]["certified"] and d["roa_certified"]["ball_radius"] > 0
    # one direction, 14 radii: each simulation kept in the store (default executor: local processes)
    assert len(d["roa_sampled"]["angles"]) == 1 and len(list(store.glob("*.pkl"))) == 14


def test_certify_ltv_unstable_exit_1_with_reason(capsys):
    """Not certified: exit 1 and the reason on stderr (also without --json)."""
    assert main(["certify-ltv", "--matrix", UNSTABLE, "--period", "pi"]) == 1
    err = capsys.readouterr().err
    assert "ebvs-cert: not certified:" in err and "unstable" in err


def test_certify_ltv_failed_certificate_exit_1(capsys):
    """A rate above the Floquet rate cannot be certified: exit 1."""
    rc, d = run_json(capsys, "certify-ltv", "--matrix", MATHIEU, "--period", "pi", "--alpha", "0.5",
                     "--json")
    assert rc == 1 and d["certified"] is False and d["kappa_alpha"] == 0.5


def test_certify_ltv_not_trigonometric_exit_1(capsys):
    rc, d = run_json(capsys, "certify-ltv", "--matrix", "[[-1, 0], [0, -1 + 0.5*sign(sin(2*t))]]",
                     "--period", "pi", "--json")
    assert rc == 1 and not d["certified"] and "only Floquet" in d["status"]


def test_certify_degree_cap(capsys):
    """--degree 100 ran out of 24 GB: refused up front, naming the limit."""
    assert main(["certify", "--model", "paper", "--degree", "100"]) == 2
    err = one_line_error(capsys)
    assert "degree 100" in err and "degree <= 24 fits here" in err and "too large" in err


def test_certify_ltv_degree_cap(capsys):
    assert main(["certify-ltv", "--matrix", MATHIEU, "--period", "pi", "--degree", "40"]) == 2
    assert "too large" in one_line_error(capsys)


def test_robust_degree_cap(capsys):
    assert main(["robust", "--degree", "31"]) == 2
    assert "fits here" in one_line_error(capsys)


def test_certify_negative_degree(capsys):
    assert main(["certify", "--model", "paper", "--degree", "-1"]) == 2
    assert "--degree" in one_line_error(capsys)


def test_stability_map_n_zero(capsys):
    assert main(["stability-map", "--n", "0"]) == 2
    assert "--n: must be >= 2" in one_line_error(capsys)


def test_stability_map_missing_folder_refused_up_front(capsys):
    assert main(["stability-map", "--n", "3", "--sdp-n", "0", "--out", "/nonexistent_dir/m.png"]) == 2
    assert "/nonexistent_dir does not exist" in one_line_error(capsys)


def test_stability_map_reversed_omega(capsys):
    assert main(["stability-map", "--omega", "5", "1"]) == 2
    assert "--omega: LO must be below HI, got 5 1" in one_line_error(capsys)


def test_stability_map_negative_delta(capsys):
    assert main(["stability-map", "--delta", "-1", "1"]) == 2
    assert "must be positive" in one_line_error(capsys)


def test_stability_map_without_extension_reports_png(tmp_path, capsys):
    """--out FILE writes FILE.png and says so."""
    rc, d = run_json(capsys, "stability-map", "--out", str(tmp_path / "m"), "--n", "2", "--sdp-n", "0",
                     "--json")
    assert rc == 0 and (tmp_path / "m.png").exists() and d["out"] == str((tmp_path / "m.png").resolve())


def test_stability_map_default_out_states_where(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["stability-map", "--n", "2", "--sdp-n", "0"]) == 0
    out = capsys.readouterr().out
    assert str(tmp_path / "stability_map.png") in out and (tmp_path / "stability_map.png").exists()


def test_robust_reversed_box(capsys):
    assert main(["robust", "--p1", "5", "1"]) == 2
    assert "LO must be at most HI" in one_line_error(capsys)


def test_negative_pattern_parameter_in_config(tmp_path, capsys):
    """sigma = -5.0 in a pattern (Pattern refuses it): one line, exit 2."""
    f = tmp_path / "neg.toml"
    f.write_text('[pattern_q]\nexpr = "-u**2/(2*sigma**2)"\nparams = { sigma = -5.0 }\n')
    assert main(["certify", "--config", str(f)]) == 2
    assert "sigma" in one_line_error(capsys)


def test_certify_model_plant_json(capsys):
    """--model plant: the continuous loop on the switched plant, with the same top-level keys."""
    assert main(["certify", "--model", "plant", "--law-switch", "reference", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["model"] == "plant" and d["certified"]
    assert 0.97 * d["floquet_rate"] <= d["certified_rate"] <= d["floquet_rate"]
    assert {"floquet_rate", "certified", "certified_rate", "kappa", "iss"} <= set(d)


@pytest.mark.parametrize("model, header", [("plant", "continuous time, exact feedback"),
                                           ("sampled", "window 5 ms, median 3")])
def test_loop_table_header_names_what_the_model_uses(capsys, model, header):
    """The plant model has no window and no median: its header does not name them."""
    from ebvs_cert.cli.loops import print_loop_table

    print_loop_table({"model": model, "setup": {"switch": "reference", "dt": 0.005, "median": 3},
                      "floquet_rate": 0.1, "certified_rate": 0.099, "certified_fraction_of_floquet": 0.99,
                      "kappa": 10.0, "cases": [], "iss": None, "notes": [], "covers": "-", "status": "certified"})
    first = capsys.readouterr().out.splitlines()[0]
    assert first.endswith(f"{model} (switch reference, {header})"), first


def test_certify_default_is_the_sampled_loop(capsys):
    """The default certify: the loop that runs, the same top-level keys plus model, radii included."""
    assert main(["certify", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["model"] == "sampled" and d["certified"] and d["setup"]["switch"] == "reference"
    assert {"floquet_rate", "certified", "certified_rate", "kappa", "iss"} <= set(d)
    assert 0.97 * d["floquet_rate"] <= d["certified_rate"] < d["floquet_rate"]
    assert d["floquet_rate"] == min(c["rate"] for c in d["cases"])  # the worst phase
    assert 0 < d["iss"]["position_lower"] <= d["iss"]["position_upper"]
    assert "between grid phases the rate is not proved" in d["covers"]
    assert d["running_phase"]["phase"] == 0.0 and d["running_phase"]["rate"] >= d["floquet_rate"]


def test_certify_degree_belongs_to_the_paper_model(capsys):
    assert main(["certify", "--degree", "6"]) == 2
    assert "--model paper" in one_line_error(capsys)


def test_certify_all_models_side_by_side(capsys):
    assert main(["certify", "--model", "all", "--no-iss"]) == 0
    out = capsys.readouterr().out
    header = out.splitlines()[0].split()
    assert header == ["paper", "plant", "sampled"]
    assert "exact rate" in out and "certified rate" in out


def test_models_table_keeps_wide_cells_apart(capsys):
    """A radius with its error bound is wider than a rate: its column widens, cells never touch."""
    from ebvs_cert.cli.certify import print_models_table

    iss = {"position_lower": 0.09637, "position_upper": 0.09646}
    models = {"paper": {"floquet_rate": 0.18, "certified_rate": 0.17, "certified_fraction_of_floquet": 0.99,
                        "kappa": {"value": 1.35}, "iss": {"exact_gain_radius": 0.137, "disturbance_bound": 0.0577}},
              "plant": {"floquet_rate": 0.12, "certified_rate": 0.11, "certified_fraction_of_floquet": 0.99,
                        "kappa": 464.0, "iss": iss},
              "sampled": {"floquet_rate": 0.10, "certified_rate": 0.09, "certified_fraction_of_floquet": 0.99,
                          "kappa": 2308.0, "iss": iss}}
    print_models_table(models)
    row = next(line for line in capsys.readouterr().out.splitlines() if line.startswith("worst-case"))
    cells = [c for c in row[24:].split("  ") if c.strip()]
    assert [c.strip() for c in cells] == ["0.137 (|d| <= 0.0577 m/s^2)", "0.09637..0.09646 (per-window errors)",
                                          "0.09637..0.09646 (per-window errors)"]


def test_theorem1_error_bound_belongs_to_the_sampled_model(capsys):
    assert main(["certify", "--model", "plant", "--error-bound", "theorem1"]) == 2
    assert "sampled model" in one_line_error(capsys)


# ------------------------------------------------------------------ --executor and --store
MAP_ARGS = ("--n", "3", "--sdp-n", "1", "--json")


def _map_json(capsys, tmp_path, *extra):
    rc, d = run_json(capsys, "stability-map", "--out", str(tmp_path / "m.png"), *MAP_ARGS, *extra)
    assert rc == 0
    m = d["map"]
    m.pop("seconds")
    return m


@pytest.fixture(scope="module")
def serial_map_json(tmp_path_factory):
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["stability-map", "--out", str(tmp_path_factory.mktemp("s") / "m.png"), *MAP_ARGS,
                     "--executor", "serial"]) == 0
    m = json.loads(buf.getvalue())["map"]
    m.pop("seconds")
    return m


def test_stability_map_processes_same_json_as_serial(tmp_path, capsys, serial_map_json):
    assert _map_json(capsys, tmp_path, "--executor", "processes:2") == serial_map_json


def test_stability_map_dask_address_same_json_as_serial(tmp_path, capsys, serial_map_json):
    """--executor dask:ADDRESS against a running scheduler (a LocalCluster in this process)."""
    distributed = pytest.importorskip("distributed")
    import logging

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address="127.0.0.1:0",
                                  silence_logs=logging.ERROR) as cluster:
        assert _map_json(capsys, tmp_path, "--executor", f"dask:{cluster.scheduler_address}") == serial_map_json


@pytest.mark.slow
def test_stability_map_dask_local_same_json_as_serial(tmp_path, capsys, serial_map_json):
    """The acceptance line: --executor dask-local:2 (2 worker processes, each importing the package)."""
    pytest.importorskip("distributed")
    assert _map_json(capsys, tmp_path, "--executor", "dask-local:2") == serial_map_json


def test_stability_map_store_resumes(tmp_path, capsys, serial_map_json):
    store = tmp_path / "store"
    assert _map_json(capsys, tmp_path, "--store", str(store)) == serial_map_json
    files = sorted(store.glob("*.pkl"))
    assert len(files) == 3 + 1  # 3 rows and 1 SDP point
    files[0].unlink()  # as if interrupted before that task finished
    assert main(["stability-map", "--out", str(tmp_path / "m.png"), "--n", "3", "--sdp-n", "1",
                 "--store", str(store)]) == 0
    err = capsys.readouterr().err
    # the progress line starts at 3 of 4 (from the store) and the missing task is back
    assert "stability map (serial): 3/4" in err and "4/4 (100 %)" in err and "0/4" not in err
    assert len(list(store.glob("*.pkl"))) == 4


@pytest.mark.parametrize("command", ["stability-map", "robust"])
@pytest.mark.parametrize("spec", ["threads:2", "processes:0", "dask:"])
def test_bad_executor_exit_2(capsys, command, spec):
    assert main([command, "--executor", spec]) == 2
    assert "executor" in one_line_error(capsys)



def test_certify_plot_writes_the_rate_against_the_phase(tmp_path, capsys):
    out = tmp_path / "rates"
    assert main(["certify", "--phases", "2", "--no-iss", "--plot", str(out), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["plot"] == str((tmp_path / "rates.png").absolute())
    assert (tmp_path / "rates.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("model", ["plant", "paper"])
def test_certify_plot_is_the_sampled_models(model, tmp_path, capsys):
    assert main(["certify", "--model", model, "--plot", str(tmp_path / "r.png")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--plot" in err[0] and "sampled" in err[0]
    assert not (tmp_path / "r.png").exists()


@pytest.mark.parametrize("bad", ["0", "-3", "many", "2.5"])
def test_certify_phases_bad_value(capsys, bad):
    assert main(["certify", "--phases", bad]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--phases" in err[0] and "'us'" in err[0]


def test_certify_bad_executor_one_line(capsys):
    assert main(["certify", "--phases", "2", "--no-iss", "--executor", "nowhere"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nowhere" in err[0]


def test_certify_phases_us_table_and_json(capsys, monkeypatch):
    """--phases us through the CLI, on a coarse quantum (0.5 ms: ten phases) so that it is quick."""
    from ebvs_cert.certify import loop_models, phase_scan

    monkeypatch.setattr(phase_scan, "PHASE_QUANTUM", 5e-4)
    monkeypatch.setattr(loop_models, "PHASE_QUANTUM", 5e-4)
    assert main(["certify", "--phases", "us", "--no-iss", "--executor", "serial"]) == 0
    out = capsys.readouterr().out
    assert "every whole-microsecond phase" in out and "proved at every whole-microsecond phase (10" in out
    assert "11 of the 11 phases" not in out  # eleven phases fit the table: none left out
    assert main(["certify", "--phases", "us", "--no-iss", "--executor", "serial", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["certified"] and len(d["cases"]) in (10, 11)


def test_certify_all_refuses_us_phases_of_a_fractional_window_before_work(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text("[control]\ndt = 0.0049833887043189366\n")  # 1.5 s / 301: no whole microseconds
    for model in ("all", "paper", "sampled"):
        assert main(["certify", "--model", model, "--phases", "us", "--config", str(f), "--no-iss"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "whole microseconds" in err[0]
    assert main(["certify", "--model", "paper", "--executor", "nowhere"]) == 2
