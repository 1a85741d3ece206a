"""The orbit's certificate: its periodic system, certify_setup, P(t) in seconds, round trip."""

import json
import math

import numpy as np
import pytest

from ebvs_cert.certify.orbit import SetupCertificate, certify_setup, orbit_system
from ebvs_cert.exceptions import ConfigError

FAST_ATOL = 1e-12       # the cached-coefficient system against the symbolic one
PERIOD_ATOL = 1e-12     # P(t + T) = P(t)


@pytest.fixture(scope="module")
def cert(paper):
    return certify_setup(paper, iss=False, model="paper")


def test_fast_system_matches_symbolic(paper):
    a, b = orbit_system(paper), orbit_system(paper, fast=True)
    ts = np.linspace(0.0, a.period, 33)
    assert a.period == pytest.approx(math.pi / paper.orbit.omega)
    assert np.allclose(np.stack([a.A(t) for t in ts]), b.A_grid(ts), atol=FAST_ATOL)


def test_P_of_setup_in_seconds(paper, cert):
    assert cert.certified
    period = math.pi / paper.orbit.omega
    ts = np.linspace(0.0, 2 * period, 21)
    P = cert.P(ts)
    assert np.array_equal(P, cert.rate_search.best.P_of_t(ts))
    assert np.allclose(cert.P(ts + period), P, atol=PERIOD_ATOL)
    assert np.allclose(P, np.transpose(P, (0, 2, 1)))
    assert np.linalg.eigvalsh(P)[:, 0].min() >= cert.rate_search.best.p_min


def test_setup_certificate_round_trip(cert):
    data = json.loads(json.dumps(cert.to_dict()))
    back = SetupCertificate.from_dict(data)
    assert back == cert
    assert back.to_dict() == cert.to_dict()


@pytest.mark.parametrize("kw", [{"degree": 100}, {"iss_degree": 100}])
def test_oversized_degree_refused_before_work(paper, kw):
    with pytest.raises(ConfigError, match="too large"):
        certify_setup(paper, model="paper", **kw)
