"""The Lyapunov-ODE route: tight certificates on a battery of periodic systems, each re-verified
by code that shares none of the certificate's numerics (central differences of P(t) on a dense
grid, A(t) from the lambdified sympy matrix), against exact rates known in closed form."""

import math

import numpy as np
import pytest
from numpy.polynomial import chebyshev as cheb

from ebvs_cert.certify.ltv import PeriodicSystem, floquet
from ebvs_cert.certify.lyapunov_ode import _fit, _prove_piece, certify_lyapunov_ode
from ebvs_cert.certify.pipeline import certify_ltv
from ebvs_cert.exceptions import CertificationError

from .battery import BATTERY_NAMES, independent_check, markus_yamabe, system

#: Every battery system is certified at least at this fraction of its exact rate.
TIGHTNESS = 0.95
#: kappa of the certificate within this factor of the exact kappa* at the same rate.
KAPPA_FACTOR = 1.5
#: Agreement of Floquet's rate with the closed-form rate.
EXACT_RTOL = 1e-6

@pytest.mark.parametrize("name", BATTERY_NAMES)
def test_battery_certified_tight_and_independently_verified(name):
    sys, known = system(name)
    fl = floquet(sys)
    if known is not None:
        assert fl.rate == pytest.approx(known, rel=EXACT_RTOL, abs=1e-9)
    c = certify_lyapunov_ode(sys, floquet_result=fl)
    assert c.certified, c.status
    assert TIGHTNESS * fl.rate <= c.alpha < fl.rate
    worst, p_min = independent_check(sys, c)
    assert worst < 0 and p_min > 0, (worst, p_min)


@pytest.mark.parametrize("name", ["scalar -0.1 + 3 cos t", "damped Mathieu q=2.0 r=1 c=0.1"])
def test_kappa_close_to_the_exact_transient_constant(name):
    from ebvs_cert.certify.ltv import kappa_star

    sys, _ = system(name)
    c = certify_lyapunov_ode(sys)
    ks = kappa_star(sys, c.alpha)
    assert ks <= c.kappa * (1 + 1e-6) and c.kappa <= KAPPA_FACTOR * ks


def test_scalar_certificate_is_the_closed_form_solution():
    """a(t) = -0.1 + 3 cos t: the periodic solution is P(t) = exp(-6 sin t) int_t^inf ... ; its
    logarithmic derivative is known: P'/P = -2 (a + alpha_s) - 1/P."""
    sys, _ = system("scalar -0.1 + 3 cos t")
    c = certify_lyapunov_ode(sys)
    t = np.linspace(0, 2 * math.pi, 101)
    P = c.P(t)[:, 0, 0]
    h = 1e-5
    dP = (c.P(t + h)[:, 0, 0] - c.P(t - h)[:, 0, 0]) / (2 * h)
    a = -0.1 + 3 * np.cos(t)
    assert np.allclose(dP, -2 * (a + c.solve_rate) * P - 1.0, rtol=1e-6, atol=1e-6 * P.max())


def test_no_certificate_above_the_exact_rate():
    """Coefficients fitted below the exact rate cannot be proved above it: the proof refuses."""
    sys, _ = system("damped Mathieu q=2.0 r=0 c=0.2")
    fl = floquet(sys)
    breaks, coeffs = _fit(sys, 0.99 * fl.rate, fl.monodromy, 20, 4, None)
    w = 2 * math.pi / sys.period
    results = [_prove_piece(c, breaks[i], breaks[i + 1], 1.02 * fl.rate, sys.trig, w, 20_000)
               for i, c in enumerate(coeffs)]
    assert not all(r[0] for r in results)


def test_unstable_and_above_rate_and_non_trig_refused():
    sys, _ = markus_yamabe()
    c = certify_lyapunov_ode(sys)
    assert not c.certified and "not exponentially stable" in c.status
    sys, _ = system("scalar -0.5 + 1 cos t")
    c = certify_lyapunov_ode(sys, alpha=0.6)
    assert not c.certified and "not below the exact rate" in c.status
    with pytest.raises(CertificationError, match="no certificate"):
        c.P(0.0)
    odd = PeriodicSystem.from_sympy([["-1 + 0.5*exp(sin(t))"]], "2*pi")
    c = certify_lyapunov_ode(odd)
    assert not c.certified and "trigonometric polynomial" in c.status
    with pytest.raises(CertificationError, match="fraction"):
        certify_lyapunov_ode(sys, fraction=1.5)


def test_certificate_P_is_continuous_periodic_and_plain_data():
    sys, _ = system("rotated Jordan 3x3")
    c = certify_lyapunov_ode(sys)
    assert c.certified
    T = sys.period
    assert np.allclose(c.P(0.0), c.P(T), rtol=1e-9)
    for b in c.breaks[1:-1]:
        assert np.allclose(c.P(b - 1e-12), c.P(b + 1e-12), rtol=1e-7)
    d = c.to_dict()
    assert d["certified"] and d["pieces"] == len(d["coeffs"]) and d["alpha"] == c.alpha
    x = (2 * 0.3 - c.breaks[0] - c.breaks[1]) / (c.breaks[1] - c.breaks[0])
    assert np.allclose(cheb.chebval(x, np.array(d["coeffs"][0])), c.P(0.3).T)


def test_certify_ltv_reports_both_routes():
    res = certify_ltv("[[-0.1 + 3*cos(t)]]", "2*pi", route="both")
    d = res.to_dict()
    assert d["proved_by"] == "ode" and d["certified"] and d["ode"]["certified"]
    assert "ode route: certified" in d["status"] and "sdp route" in d["status"]
    assert res.certified_rate == res.ode.alpha
    sdp = certify_ltv("[[-0.5 + cos(t)]]", "2*pi", route="sdp")
    assert sdp.ode is None and sdp.proved_by == "sdp"
    with pytest.raises(CertificationError, match="route"):
        certify_ltv("[[-0.5 + cos(t)]]", "2*pi", route="magic")
