"""The design search: limits honoured, infeasible limits named, outputs that every command reads."""

import json
import math

import pytest

from ebvs_cert.cli.main import main
from ebvs_cert.design import DesignSpace, design
from ebvs_cert.design.report import comparison_rows, write_design
from ebvs_cert.setup import load_setup, paper_setup

#: A narrow space at a slightly smaller orbit than the paper's: few candidates, a few seconds. (Orbits
#: much smaller or slower stick at their reversals, where the command falls in the stiction band
#: |p2 u| < |p3|, and a window of some grid phase starts at zero velocity: not certified.)
NARROW = DesignSpace(a=(0.178, 0.178), period=(1.5, 1.5), K=(1.5, 1.5), grid=1, rounds=0, discrete=False,
                      verify=1)
#: Just below the paper orbit's peak duty cycle with the feedback's worst case (0.1486).
U_MAX = 0.148


@pytest.fixture(scope="module")
def low_duty():
    """u_max below the paper orbit's peak duty cycle."""
    return design(paper_setup().replace(limits={"u_max": U_MAX}), space=NARROW)


def test_u_max_below_the_papers_orbit_is_met_along_the_design(low_duty):
    r = low_duty
    assert not r.baseline.feasible and "u_max" in {v[0] for v in r.baseline.violations}
    assert r.feasible and r.best is not None
    assert r.best.peak_duty <= U_MAX and r.best.peak_duty_orbit <= r.best.peak_duty
    assert r.best.certified_rate >= paper_setup().limits.alpha_min
    assert r.best.radius is not None and r.best.radius > 0
    assert r.setup is not None and r.setup.orbit.a == r.best.candidate.a


def test_infeasible_u_max_is_named_with_its_numbers():
    r = design(paper_setup().replace(limits={"u_max": 0.03}), space=NARROW)
    assert not r.feasible and r.binding == "u_max"
    assert "0.03" in r.reason and "0.0397" in r.reason  # p3_fwd / p2_fwd = 1.349 / 33.977


def test_infeasible_rate_names_alpha_min():
    r = design(paper_setup().replace(limits={"alpha_min": 50.0}), space=NARROW)
    assert not r.feasible and r.binding == "alpha_min"
    assert "alpha_min" in r.reason


def test_outputs_are_a_setup_every_command_reads(low_duty, tmp_path):
    files = write_design(low_duty, tmp_path)
    s = load_setup(files["setup"])
    assert s.orbit.a == pytest.approx(low_duty.best.candidate.a) and s.limits.u_max == U_MAX
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["feasible"] and report["best"]["feasible"]
    assert (tmp_path / "design.png").stat().st_size > 10_000
    rows = {r["quantity"]: r for r in comparison_rows(low_duty)}
    assert rows["peak duty (with feedback)"]["design"] <= U_MAX < rows["peak duty (with feedback)"]["baseline"]
    # read back by certify: the same model and error bound certify it, at the rate the design saw
    assert main(["certify", "--config", files["setup"], "--error-bound", "theorem1", "--phases", "1",
                 "--json"]) == 0


def test_cli_infeasible_exits_1_naming_the_limit(tmp_path, capsys):
    code = main(["design", "--u-max", "0.03", "--out", str(tmp_path / "d"), "--json"])
    assert code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "u_max" in err[0]
    assert json.loads((tmp_path / "d" / "report.json").read_text())["binding"] == "u_max"


def test_bad_space_and_objective_are_refused():
    from ebvs_cert.exceptions import ConfigError

    with pytest.raises(ConfigError):
        DesignSpace(K=(2.0, 1.0))
    with pytest.raises(ConfigError):
        design(paper_setup(), objective="fastest")
    assert math.isfinite(NARROW.K[0])
