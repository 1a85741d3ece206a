"""Sensitivity of a design's certificate, and the robust objective over a box of plant errors."""

import json
import math

import pytest

from ebvs_cert.certify import sampled as S
from ebvs_cert.certify.loop_models import certify_sampled_loop
from ebvs_cert.cli.main import build_parser, main
from ebvs_cert.design import DesignSpace, PlantBox, design, evaluate, robust_check, sensitivity
from ebvs_cert.design.report import write_design
from ebvs_cert.design.sensitivity import perturbed_plant, screen_box
from ebvs_cert.exceptions import ConfigError
from ebvs_cert.setup import paper_setup

#: One candidate (the paper's orbit a little smaller, as in test_search.py), its box certified at one phase.
NARROW = DesignSpace(a=(0.178, 0.178), period=(1.5, 1.5), K=(1.5, 1.5), grid=1, rounds=0, discrete=False,
                     verify=1, box_phases=1)
#: A box the narrow design holds over: +-2 % on the drag p3 (forward and backward alike).
SMALL_BOX = PlantBox(0.0, 0.0, 0.02)


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    """Finished candidates shared by the design runs of this module (the CLI run reads them back)."""
    return tmp_path_factory.mktemp("design_store")


@pytest.fixture(scope="module")
def nominal1():
    return evaluate(paper_setup(), phases=1)


@pytest.fixture(scope="module")
def robust_design(store):
    return design(paper_setup(), objective="robust", space=NARROW, box=SMALL_BOX, store=store)


@pytest.fixture(scope="module")
def small_sensitivity(nominal1):
    return sensitivity(paper_setup(), plant_error=0.01, phases=1, variables=("K",), constants=("p3_fwd",),
                       nominal=nominal1)


def test_zero_plant_error_is_the_nominal_certificate_and_a_tiny_one_is_close(paper, nominal1):
    nominal = nominal1
    same = evaluate(paper.replace(plant=perturbed_plant(paper.plant, {"p1_fwd": 1.0})), phases=1,
                    law_plant=paper.plant)
    assert same == nominal  # a 0 % error: exactly the nominal numbers
    assert PlantBox(0.0, 0.0, 0.0).plants(paper.plant) == [("centre", paper.plant)]
    assert sensitivity(paper, plant_error=0.0, phases=1, variables=(), nominal=nominal).plant == ()
    # a 1e-9 error runs the law apart from the plant: continuous in the error
    tiny = evaluate(paper.replace(plant=perturbed_plant(paper.plant, {"p2_bwd": 1 + 1e-9})), phases=1,
                    law_plant=paper.plant)
    assert tiny != nominal
    assert tiny.certified_rate == pytest.approx(nominal.certified_rate, rel=1e-6)
    assert tiny.radius == pytest.approx(nominal.radius, rel=1e-6)


@pytest.mark.parametrize("constant, scale, sign", [("p3_fwd", 1.02, -1), ("p3_fwd", 0.98, 1), ("p2_fwd", 1.02, 1),
                                                    ("p2_bwd", 1.02, -1), ("p1_fwd", 1.02, -1)])
def test_orbit_centre_moves_the_way_the_plant_error_pushes(paper, constant, scale, sign):
    """More forward drag or damping (or less forward gain) than the law assumes pulls the orbit back,
    more backward gain pushes it back too: the sign of the centre's shift, from the physics alone."""
    law = paper.plant
    centre = S.SampledLoop(paper).analyse(0.0).center
    moved = S.SampledLoop(paper.replace(plant=perturbed_plant(law, {constant: scale})), law_plant=law).analyse(0.0)
    assert sign * (moved.center - centre) > 1e-3


def test_sensitivity_differences_are_those_of_direct_certificates(paper, small_sensitivity):
    sens = small_sensitivity
    (k,) = sens.variables
    assert k["variable"] == "K" and k["step_size"] == pytest.approx(0.015)
    hi = evaluate(paper.replace(control={"K": 1.5 * 1.01}), phases=1)  # one side recomputed directly
    lo_r, lo_a = k["points"][0]["radius_rel"], k["points"][0]["certified_rate"]
    assert k["points"][0]["value"] == pytest.approx(1.485) and k["points"][1]["radius_rel"] == hi.radius_rel
    assert k["d_radius_rel"] == pytest.approx((hi.radius_rel - lo_r) / 0.03, rel=1e-12)
    assert k["d_rate"] == pytest.approx((hi.certified_rate - lo_a) / 0.03, rel=1e-12)
    rows = {r["scale"]: r for r in sens.plant}
    assert set(rows) == {0.99, 1.01} and all(r["constant"] == "p3_fwd" for r in sens.plant)
    up = evaluate(paper.replace(plant=perturbed_plant(paper.plant, {"p3_fwd": 1.01})), phases=1,
                  law_plant=paper.plant)
    assert rows[1.01]["certified_rate"] == up.certified_rate and rows[1.01]["radius_rel"] == up.radius_rel
    assert rows[1.01]["delta_rate"] == pytest.approx(up.certified_rate - sens.nominal.certified_rate)
    with pytest.raises(ConfigError):
        sensitivity(paper, variables=("gain",))


def test_robust_design_holds_at_every_corner_recertified(robust_design):
    r = robust_design
    assert r.feasible and r.objective == "robust" and r.robust is not None and r.robust.holds
    assert r.robust.labels == ("centre", "p3 -2%", "p3 +2%")
    nominal = r.setup.plant
    a, alpha_min = r.setup.orbit.a, r.setup.limits.alpha_min
    for lab, plant in SMALL_BOX.plants(nominal)[1:]:
        c = certify_sampled_loop(r.setup.replace(plant=plant), phases=1, refine=False, iss=True,
                                 error_bound="theorem1", law_plant=nominal)
        assert c.certified and c.certified_rate >= alpha_min, lab
        assert c.iss["state_upper"] / a <= r.robust.worst_radius_rel * (1 + 1e-12), lab
    assert r.robust.worst_radius_rel >= r.best.radius_rel  # the centre is one of the plants checked
    assert r.robust.worst_rate <= r.best.certified_rate
    assert "not proved between them" in r.reason


def test_robust_infeasible_names_the_corner(paper, store, robust_design):
    # 10 % more drag than the law's feed-forward holds the car at the reversals past a window instant
    r = design(paper, objective="robust", space=NARROW, box=PlantBox(0.0, 0.0, 0.1), store=store)
    assert not r.feasible and r.binding == "robust:certificate"
    assert "p3 +10%" in r.reason
    assert screen_box([paper], PlantBox(0.0, 0.0, 0.1))[0][0] == "robust:certificate"


def test_box_check_at_zero_width_is_the_centre_alone(paper, nominal1):
    ev = nominal1
    rc = robust_check(paper, PlantBox(0.0, 0.0, 0.0), phases=1, centre=ev)
    assert rc.evaluations == (ev,) and rc.holds and rc.worst_radius_rel == ev.radius_rel
    assert "not a proof for the whole box" in rc.to_dict()["what"]
    with pytest.raises(ConfigError):
        PlantBox(1.5, 0.0, 0.0)


def test_cli_flags_parse_and_are_refused_where_they_do_not_apply(capsys):
    a = build_parser().parse_args(["design", "--objective", "robust", "--plant-box", "0.05", "--sensitivity",
                                   "--plant-error", "0.03"])
    assert a.objective == "robust" and a.plant_box == [0.05] and a.sensitivity and a.plant_error == 0.03
    assert build_parser().parse_args(["design", "--plant-box", "0.1", "0.2", "0.3"]).plant_box == [0.1, 0.2, 0.3]
    assert main(["design", "--plant-box", "0.1"]) == 2  # a box without the robust objective
    assert "--plant-box needs --objective robust" in capsys.readouterr().err
    assert main(["design", "--objective", "robust", "--plant-box", "0.1", "0.2"]) == 2
    assert main(["design", "--objective", "robust", "--plant-box", "0.1", "0.2", "0.3", "0.4"]) == 2


def test_cli_robust_objective_reports_the_box(tmp_path, monkeypatch, capsys, store, robust_design):
    monkeypatch.setattr("ebvs_cert.cli.design.DesignSpace", lambda **_: NARROW)
    code = main(["design", "--objective", "robust", "--plant-box", "0", "0", "0.02", "--no-validate",
                 "--out", str(tmp_path / "d"), "--store", str(store), "--json"])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    report = json.loads((tmp_path / "d" / "report.json").read_text())
    assert out["robust"]["holds"] and report["robust"]["box"] == {"p1": 0.0, "p2": 0.0, "p3": 0.02}
    assert report["robust"]["worst_radius_rel"] == robust_design.robust.worst_radius_rel
    assert len(report["robust"]["plants"]) == 3
    rows = {r["quantity"]: r for r in report["comparison"]}
    assert rows["plant box: holds (corners, centre)"]["design"] is True
    assert math.isfinite(rows["plant box: largest radius / a"]["design"])
    # infeasible limits exit 1 naming the limit, as for the other objectives
    assert main(["design", "--objective", "robust", "--u-max", "0.03", "--out", str(tmp_path / "e"), "--json"]) == 1
    assert "u_max" in capsys.readouterr().err


def test_report_carries_the_sensitivity_and_its_figure(robust_design, small_sensitivity, tmp_path):
    files = write_design(robust_design, tmp_path, sensitivity=small_sensitivity)
    report = json.loads((tmp_path / "report.json").read_text())
    s = report["sensitivity"]
    assert s["plant_error"] == 0.01 and s["variables"][0]["variable"] == "K"
    assert s["variables"][0]["d_rate_unit"] == "1/s" and len(s["plant"]) == 2
    assert files["sensitivity_figure"].endswith("sensitivity.png")
    assert (tmp_path / "sensitivity.png").stat().st_size > 10_000
