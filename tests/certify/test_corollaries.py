"""Corollary 1 and 2 against the paper's printed numbers and an independent quadrature."""

import math

import numpy as np
import pytest

from ebvs_cert.certify.corollaries import (
    corollary1,
    corollary1_for_setup,
    corollary2,
    delta_dagger,
    eta_dagger,
)
from ebvs_cert.exceptions import CertificationError
from ebvs_cert.setup import IssEnvelope

#: printed in the paper (Sec. IV, Corollary 1 example)
PRINTED = {"delta": 0.0486, "eta_dagger": 0.401224, "mu": 0.104936, "alpha": 0.116941, "kappa": 2.638806}
SIG5 = 5e-6  # five significant digits


def test_corollary1_paper_numbers(paper):
    c = corollary1_for_setup(paper)
    assert c.certified
    for key, val in PRINTED.items():
        assert getattr(c, key) == pytest.approx(val, rel=SIG5), key


def test_mu_against_trapezoid_of_explicit_eigenvalues(paper):
    """Independent route: numpy eigvalsh of Q(t) typed from the paper, trapezoid on a fine grid."""
    c = corollary1_for_setup(paper)
    p1, d, w, eta = c.p1, c.delta, c.omega, c.eta
    t = np.linspace(0, math.pi / w, 200001)
    co, s2 = np.cos(w * t), np.sin(2 * w * t)
    q11 = d * w**2 * co**2 / p1
    q12 = (d * w * s2 / p1 + eta * d * w**2 * co**2) / 2
    q22 = eta * p1 - 1 / p1 + eta * d * w * s2
    Q = np.stack([np.stack([q11, q12], -1), np.stack([q12, q22], -1)], -2)
    lam = np.linalg.eigvalsh(Q)[:, 0]
    assert np.trapezoid(lam, t) == pytest.approx(c.mu, rel=1e-8)


def test_daggers_closed_forms():
    assert eta_dagger(2.53, 2 * math.pi / 1.5) == pytest.approx(0.401224, rel=SIG5)
    w, p1 = 3.0, 2.0
    dd = delta_dagger(p1, w)
    assert dd * w * (dd + 1) == pytest.approx(p1**2 / w, rel=1e-12)  # root of w d^2 + w d - p1^2/w


def test_corollary1_not_applicable_when_delta_large():
    c = corollary1(p1=2.53, a=0.18, omega=4.19, K=20.0)
    assert not c.certified and "exceeds delta_dagger" in c.status


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf")])
def test_corollary1_bad_input(bad):
    with pytest.raises(CertificationError):
        corollary1(p1=bad, a=0.18, omega=4.19, K=1.5)


def test_corollary2_from_printed_inputs(paper):
    c = corollary1_for_setup(paper)
    env = IssEnvelope(0.0813, 0.4567, 0.0454, 0.14)
    b = corollary2(c.kappa, c.alpha, 1.5, env)
    # honest value of the printed inputs; the paper prints 1.3029 (see paper_checks)
    manual = c.kappa * 1.5 / c.alpha * (0.0813 * 0.14 + 0.4567 * 0.0454 + 0.0454 * 0.14)
    assert b.value == pytest.approx(manual, rel=1e-14)
    assert b.value == pytest.approx(1.3029, rel=1e-3)
    assert abs(b.value - 1.3029) > 1e-4  # differs in the 4th digit: reported, not forced


def test_corollary2_needs_positive_rate():
    with pytest.raises(CertificationError, match="alpha > 0"):
        corollary2(2.0, 0.0, 1.5, IssEnvelope())


def test_results_round_trip(paper):
    from ebvs_cert.certify.corollaries import ConstantPCertificate, Corollary2Bound

    c = corollary1_for_setup(paper)
    assert ConstantPCertificate.from_dict(c.to_dict()) == c
    b = corollary2(c.kappa, c.alpha, 1.5, IssEnvelope())
    assert Corollary2Bound.from_dict(b.to_dict()) == b
