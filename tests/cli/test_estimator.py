"""``ebvs-cert estimator``."""

import json

import pytest

from ebvs_cert.cli.main import main


def run_json(capsys, *argv):
    rc = main(list(argv))
    out = capsys.readouterr().out
    return rc, json.loads(out)


def one_line_error(capsys):
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1, err
    assert err.startswith("ebvs-cert: error: ") and "Traceback" not in err
    return err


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
    assert data["params"] == {"k": pytest.approx(2.205e-3)}


def test_estimator_bad_profile(capsys):
    assert main(["estimator", "--profile", "x*u"]) == 2
    assert "function of u alone" in capsys.readouterr().err


def test_estimator_unparsable_profile(capsys):
    assert main(["estimator", "--profile", "u**"]) == 2
    assert "cannot parse" in one_line_error(capsys)


@pytest.mark.parametrize("values", [["40"], ["40", "40", "1", "2", "3"]])
def test_estimator_kernel_needs_two_to_four_values(capsys, values):
    """NU and NV are both needed; a fifth value is refused, not dropped."""
    assert main(["estimator", "--profile", "k*u", "--kernel", *values]) == 2
    err = one_line_error(capsys)
    assert "--kernel" in err and "NU NV" in err and f"got {len(values)}" in err


def test_estimator_kernel_two_values(capsys):
    rc, data = run_json(capsys, "estimator", "--profile", "k*u", "--kernel", "40", "20", "--json")
    assert rc == 0 and data["kernel"]["nu"] == 40 and data["kernel"]["nv"] == 20


def test_estimator_kernel_not_whole_pixels(capsys):
    assert main(["estimator", "--profile", "k*u", "--kernel", "40.5", "20"]) == 2
    assert "whole number" in one_line_error(capsys)


def test_estimator_reversed_u_range(capsys):
    assert main(["estimator", "--profile", "k*u", "--u-range", "5", "1"]) == 2
    assert "LO must be below HI" in one_line_error(capsys)


def test_estimator_bad_param(capsys):
    assert main(["estimator", "--profile", "k*u", "--param", "k=abc"]) == 2
    assert "not a number" in one_line_error(capsys)


def test_estimator_unused_param_warns(capsys):
    rc = main(["estimator", "--profile", "k*u", "--param", "zeta=1", "--json"])
    cap = capsys.readouterr()
    assert rc == 0 and "warning: --param zeta" in cap.err
