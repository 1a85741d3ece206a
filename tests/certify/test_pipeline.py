"""certify_ltv (the certify-ltv pipeline as a library call) and the SDP size guard."""

import dataclasses
import json
import math

import pytest

from ebvs_cert.certify.ltv import PeriodicSystem
from ebvs_cert.certify.pipeline import LtvCertificate, certify_ltv, check_sdp_degree
from ebvs_cert.exceptions import CertificationError, ConfigError, PeriodicSystemError

MATHIEU = "[[0, 1], [-(2.5 - 2*1.0*cos(2*t)), -0.2]]"
UNSTABLE = "[[-1 + 1.5*cos(t)**2, 1 - 1.5*sin(t)*cos(t)], [-1 - 1.5*sin(t)*cos(t), -1 + 1.5*sin(t)**2]]"
#: Floquet rate of the damped Mathieu system: a complex multiplier pair, so exactly c / 2.
MATHIEU_RATE = 0.1
RATE_RTOL = 1e-9


@pytest.fixture(scope="module")
def mathieu():
    return certify_ltv(MATHIEU, "pi")


def test_mathieu_certified(mathieu):
    assert isinstance(mathieu, LtvCertificate)
    assert mathieu.floquet.rate == pytest.approx(MATHIEU_RATE, rel=RATE_RTOL)
    assert mathieu.certified and 0 < mathieu.certified_rate < mathieu.floquet.rate
    assert mathieu.kappa_alpha == mathieu.certified_rate
    assert mathieu.kappa_star is not None and mathieu.kappa_star <= mathieu.kappa
    assert mathieu.status.startswith("certified")


def test_to_dict_keys_and_json(mathieu):
    d = mathieu.to_dict()
    for key in ("floquet_multipliers", "floquet_rate", "certified", "certified_rate", "kappa", "kappa_alpha",
                "status", "certificate", "tried", "solve_seconds", "kappa_star"):
        assert key in d
    assert d["certified"] is True and d["certificate"]["certified"] is True
    assert all(len(m) == 2 for m in d["floquet_multipliers"])
    json.dumps(d)  # plain data


def test_frozen(mathieu):
    with pytest.raises(dataclasses.FrozenInstanceError):
        mathieu.status = "x"


def test_unstable_not_certified():
    r = certify_ltv(UNSTABLE, "pi")
    assert not r.certified and r.certified_rate is None and r.kappa is None
    assert "unstable" in r.status and r.rate_search is not None and r.rate_search.tried == ()
    assert "kappa_star" not in r.to_dict()


def test_given_rate_above_floquet_fails():
    r = certify_ltv(MATHIEU, "pi", alpha=0.5)
    assert not r.certified and r.alpha == 0.5 and r.to_dict()["kappa_alpha"] == 0.5
    assert r.certificate is not None and not r.certificate.certified


def test_given_rate_with_iss():
    sys_ = PeriodicSystem.from_sympy(MATHIEU, "pi", B="[[0], [1]]")
    r = certify_ltv(sys_, alpha=0.05, degree=4, iss=True)
    assert r.certified and r.certified_rate == 0.05 and r.iss is not None
    assert set(r.to_dict()["iss_per_unit"]) == {"certified_radius", "exact_gain", "worst_case_lower", "status"}


def test_not_trigonometric_floquet_only():
    r = certify_ltv("[[-1, 0], [0, -1 + 0.5*sign(sin(2*t))]]", "pi")
    assert not r.certified and "only Floquet" in r.status and r.floquet.stable
    d = r.to_dict()
    assert "certificate" not in d and "kappa_alpha" not in d


def test_bad_inputs():
    with pytest.raises(CertificationError, match="needs its period"):
        certify_ltv(MATHIEU)
    with pytest.raises(CertificationError, match="alpha must be finite"):
        certify_ltv(MATHIEU, "pi", alpha=math.inf)
    with pytest.raises(PeriodicSystemError, match="substitute numbers"):
        certify_ltv("[[0, 1], [-q, 0]]", "pi")
    with pytest.raises(CertificationError, match="give only the system"):
        certify_ltv(PeriodicSystem.from_sympy(MATHIEU, "pi"), "pi")


def test_check_sdp_degree_refuses_before_building():
    sys_ = PeriodicSystem.from_sympy(MATHIEU, "pi")
    check_sdp_degree(sys_, 4)
    check_sdp_degree(sys_, 24)  # the largest measured to fit (53 s for one solve)
    with pytest.raises(ConfigError, match="degree 100"):
        check_sdp_degree(sys_, 100)
    with pytest.raises(ConfigError, match="non-negative integer"):
        check_sdp_degree(sys_, -1)
    with pytest.raises(ConfigError, match="degree 100"):
        certify_ltv(sys_, degree=100)
