"""``ebvs-cert paper-check``."""

import json

from ebvs_cert.cli.main import main


def run_json(capsys, *argv):
    rc = main(list(argv))
    out = capsys.readouterr().out
    return rc, json.loads(out)


def test_paper_check_json(capsys):
    rc, data = run_json(capsys, "paper-check", "--json")
    assert rc == 0
    ids = {c["id"]: c for c in data["claims"]}
    for cid in ("cor1.delta", "cor1.eta_dagger", "cor1.delta_dagger", "cor1.mu", "cor1.alpha",
                "cor1.kappa", "cor2.iss_bound"):
        assert cid in ids
    assert any(k.startswith("thm1.") for k in ids)
    for cid in ("cor1.eta_dagger", "cor1.mu", "cor1.alpha", "cor1.kappa"):
        assert ids[cid]["status"] == "match" and ids[cid]["rel_error"] < 5e-6
    assert ids["cor2.iss_bound"]["status"] == "differs"
    assert "1.30221" in ids["cor2.iss_bound"]["note"]
    assert all(c["status"] in {"match", "differs"} for c in data["claims"])


def test_paper_check_simulation_creates_the_figure_directory(tmp_path, monkeypatch, capsys):
    """--out may name a directory that does not exist yet (the experiments themselves are
    replaced by a stub here; paper_checks/check_fig5a.py and friends run them)."""
    import ebvs_cert.paper.claims as pc

    seen = []
    monkeypatch.setattr(pc, "simulation_claims", lambda out_dir=None: seen.append(out_dir) or [])
    out = tmp_path / "new" / "figs"
    assert main(["paper-check", "--simulation", "--out", str(out), "--json"]) == 0
    assert out.is_dir() and seen == [str(out)]
    capsys.readouterr()


def test_paper_check_out_blocked_by_a_file(tmp_path, monkeypatch, capsys):
    """A file where the figure folder should go: refused before the experiments run."""
    import ebvs_cert.paper.claims as pc

    monkeypatch.setattr(pc, "simulation_claims", lambda out_dir=None: pytest_fail())
    f = tmp_path / "file"
    f.write_text("")
    assert main(["paper-check", "--simulation", "--out", str(f / "figs"), "--json"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ebvs-cert: error: --out") and len(err.splitlines()) == 1


def pytest_fail():
    raise AssertionError("the experiments ran before the output folder was checked")
