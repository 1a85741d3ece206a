import json

import pytest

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

def test_estimator_quadratic_prints_Cq_form(capsys):
    rc = main(["estimator", "--profile", "-u**2/(2*sigma**2)"])
    out = capsys.readouterr().out
    assert rc == 0
    assert "M        = -N_u*N_v*fx**2*x*xdot/(C*Z**2*sigma**2)" in out
    assert "isolates : x*xdot" in out


def test_estimator_linear_json(capsys):
    rc, data = run_json(capsys, "estimator", "--profile", "k*u", "--json")
    assert rc == 0
    assert data["M"] == "-N_u*N_v*fx*k*xdot/(C*Z)"
    assert data["isolates"] == "xdot"
    assert data["bounds"]["eps_paper"] > 0


def test_estimator_bad_profile(capsys):
    assert main(["estimator", "--profile", "x*u"]) == 2
    assert "function of u alone" in capsys.readouterr().err


def test_certify_json(capsys):
    rc, data = run_json(capsys, "certify", "--json")
    assert rc == 0
    assert data["constant_P"]["alpha"] == pytest.approx(0.116941, rel=5e-6)


def test_bad_config_exit_code(tmp_path, capsys):
    f = tmp_path / "x.toml"
    f.write_text("[orbit]\nzz = 1\n")
    assert main(["certify", "--config", str(f)]) == 2
    assert "unknown key" in capsys.readouterr().err


def test_certify_json_acceptance(capsys):
    """Issue 3 acceptance on the paper's setup."""
    rc, d = run_json(capsys, "certify", "--json")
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
    assert rc == 0 and d["certified"] is False and d["certified_rate"] is None
    assert "unstable" in d["status"]


def test_certify_ltv_bad_matrix(capsys):
    assert main(["certify-ltv", "--matrix", "[[0, 1], [-q, 0]]", "--period", "pi"]) == 2
    assert "substitute numbers" in capsys.readouterr().err


def test_stability_map_cli(tmp_path, capsys):
    out = tmp_path / "m.png"
    rc, d = run_json(capsys, "stability-map", "--out", str(out), "--n", "5", "--sdp-n", "0", "--json")
    assert rc == 0 and out.exists() and d["grid"] == 5


def test_robust_cli(capsys):
    rc, d = run_json(capsys, "robust", "--roa", "--json")
    assert rc == 0 and d["box"]["certified"] and d["roa_certified"]["ball_radius"] > 0
