"""``ebvs-cert paper-check``."""

import json
import math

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


#: Table 1 runs of these tests [s]: the claims' structure and statistics are what is checked.
TABLE1_TEST_SECONDS = 0.4
#: The ratios the issue quotes from the printed Table 1 (two decimals).
PRINTED_VMAX_RATIOS = {"e_q": (1.95, 2.55, 1.50, 1.56), "e_l": (1.61, 2.01, 1.48, 1.56)}


@pytest.fixture(scope="module")
def table1(paper):
    from ebvs_cert.paper.table1 import table1_claims

    return table1_claims(duration=TABLE1_TEST_SECONDS, seeds=2, repeats=1)


def test_printed_table1_ratios():
    from ebvs_cert.paper.printed import TABLE1

    assert [r["trial"] for r in TABLE1] == list(range(1, 9))
    for m, expected in PRINTED_VMAX_RATIOS.items():
        got = [TABLE1[hi - 1][m] / TABLE1[lo - 1][m] for lo, hi in ((1, 2), (3, 4), (5, 6), (7, 8))]
        assert [round(g, 2) for g in got] == list(expected)


def test_table1_claims_trial_by_trial(table1):
    from ebvs_cert.paper.printed import TABLE1

    ids = {c.id: c for c in table1}
    for n in range(1, 9):
        for m in ("e_q", "e_l"):
            c = ids[f"table1.trial{n}.{m}"]
            assert c.printed == TABLE1[n - 1][m]
            d = c.detail
            assert d["paper_norm"]["n"] == 2 and d["rms"]["n"] == 2 and d["runs"] == 2
            assert c.reproduced == d["paper_norm"]["mean"]
            assert d["paper_norm"]["mean"] == pytest.approx(d["rms"]["mean"] / math.sqrt(d["N_s"]), rel=1e-12)
            assert d["N_s_matching_rms"] == pytest.approx((d["rms"]["mean"] / c.printed) ** 2)
            assert c.status in {"match", "differs", "mismatch"}
    for m in ("e_q", "e_l"):
        for (lo, hi), printed in zip(((1, 2), (3, 4), (5, 6), (7, 8)), PRINTED_VMAX_RATIOS[m]):
            c = ids[f"table1.vmax_ratio.{m}.trial{hi}_over_{lo}"]
            assert round(c.printed, 2) == printed and c.detail["ours"]["n"] == 2
        for effect in ("vmax", "sigma", "k"):
            c = ids[f"table1.{effect}_effect.{m}"]
            assert len(c.detail["printed_pairs"]) == 4 and c.tolerance > 0
    assert {"table1.errors_grow_with_vmax", "table1.independent_of_sigma_k", "table1.within_theorem1"} <= set(ids)
    assert len([i for i in ids if i.startswith("table1.")]) == 16 + 8 + 6 + 3
    # K1 does not see the linear pattern: k changes nothing of e_q in simulation, exactly
    assert ids["table1.k_effect.e_q"].reproduced == pytest.approx(1.0, rel=1e-12)
    assert ids["table1.k_effect.e_q"].status == "match"


def test_table1_trial_claim_can_fail(paper):
    """Our RMS below the printed (1/N_s)||e||_2: no N_s >= 1 explains it, the claim is a mismatch."""
    import dataclasses

    from ebvs_cert.paper.table1 import ratio_claims, trial_claims
    from ebvs_cert.sim.study import TABLE1_TRIALS, table1_study

    rows = table1_study(paper, duration=TABLE1_TEST_SECONDS, seeds=1, trials=TABLE1_TRIALS)
    tiny = {t.trial: dataclasses.replace(t, runs=tuple(dataclasses.replace(r, e_q=1e-9, e_q_paper=1e-11)
                                                       for r in t.runs)) for t in rows}
    claims = {c.id: c for c in trial_claims(tiny)}
    assert claims["table1.trial1.e_q"].status == "mismatch" and claims["table1.trial1.e_l"].status != "mismatch"
    # errors that fall with v_max contradict the paper: the ratio claim is a mismatch
    fall = {t.trial: dataclasses.replace(t, runs=tuple(dataclasses.replace(r, e_l=1.0 / r.v_max) for r in t.runs))
            for t in rows}
    ratio = {c.id: c for c in ratio_claims(fall)}
    assert ratio["table1.vmax_ratio.e_l.trial2_over_1"].status == "mismatch"


def test_paper_check_simulation_lists_table1(monkeypatch, capsys):
    """``paper-check --simulation --json`` lists every Table 1 claim with both norms (Fig. 5 stubbed)."""
    import functools

    import ebvs_cert.paper.experiments as ex

    monkeypatch.setattr(ex, "fig5a_claims", lambda out_dir=None: [])
    monkeypatch.setattr(ex, "fig5b_claims", lambda out_dir=None: [])
    monkeypatch.setattr(ex, "table1_claims", functools.partial(ex.table1_claims, duration=TABLE1_TEST_SECONDS,
                                                               seeds=2, repeats=1))
    rc, data = run_json(capsys, "paper-check", "--simulation", "--json")
    ids = {c["id"]: c for c in data["claims"]}
    assert rc == (1 if any(c["status"] == "mismatch" for c in data["claims"]) else 0)
    for n in range(1, 9):
        for m in ("e_q", "e_l"):
            c = ids[f"table1.trial{n}.{m}"]
            assert {"printed", "reproduced", "status"} <= set(c)
            assert {"mean", "std"} <= set(c["detail"]["paper_norm"]) and {"mean", "std"} <= set(c["detail"]["rms"])
    assert sum(i.startswith("table1.vmax_ratio.") for i in ids) == 8
    assert {"table1.sigma_effect.e_q", "table1.k_effect.e_l"} <= set(ids)
