"""The lifted route: validated transition matrices and a periodic Lyapunov sequence.

Every certificate is re-checked with numerics it does not share: scipy's integrator for the
step transition matrices (inside the proved enclosures), a Cholesky factorisation for each
inequality, and the product's spectral radius against the Floquet rate.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from ebvs_cert.certify.lifted import certify_lifted, validated_transitions
from ebvs_cert.certify.ltv import PeriodicSystem, floquet
from ebvs_cert.certify.pipeline import certify_ltv

from .battery import BATTERY_NAMES, HARD, markus_yamabe, random_trig, scalar, system

t = sp.Symbol("t")


def scipy_steps(sys, N):
    """Each step's transition matrix by scipy's DOP853 at tight tolerances (all steps at once:
    y_i' = A(t_i + s) y_i for s in [0, h])."""
    h = sys.period / N
    n = sys.n
    starts = h * np.arange(N)

    def rhs(s, y):
        A = np.stack([sys.A(tt) for tt in starts + s])  # the system's own A(t), not its Fourier form
        return np.einsum("kij,kjl->kil", A, y.reshape(N, n, n)).ravel()

    y0 = np.broadcast_to(np.eye(n), (N, n, n)).ravel()
    sol = solve_ivp(rhs, (0.0, h), y0, method="DOP853", rtol=1e-13, atol=1e-15)
    return sol.y[:, -1].reshape(N, n, n)


def recheck(sys, cert, tol=1e-9):
    """The certificate's inequalities with scipy's transitions, each by a Cholesky factorisation."""
    N = cert.steps
    Phi = scipy_steps(sys, N)
    ours, E, _ = validated_transitions(sys, N)
    err = np.linalg.norm(Phi - ours, 2, axis=(1, 2))
    assert np.all(err <= E + tol), (err.max(), E.max())  # the enclosures hold the truth
    r = math.exp(-cert.alpha * sys.period / N)
    P = cert.P
    for i in range(N):
        R = r * r * P[i] - Phi[i].T @ P[(i + 1) % N] @ Phi[i]
        np.linalg.cholesky(0.5 * (R + R.T))  # raises if not positive definite
        np.linalg.cholesky(P[i])
    M = np.eye(sys.n)
    for X in Phi:
        M = X @ M
    return -math.log(max(abs(np.linalg.eigvals(M)))) / sys.period


@pytest.mark.parametrize("name", [*BATTERY_NAMES, *HARD])
def test_battery_certified_tight_and_rechecked(name):
    """Every stable system of the battery, the two the ODE route misses included, at >= 0.95."""
    sys, known = system(name)
    fl = floquet(sys)
    if known is not None:
        assert fl.rate == pytest.approx(known, rel=1e-6, abs=1e-9)
    c = certify_lifted(sys, floquet_result=fl)
    assert c.certified, c.status
    assert 0.95 * fl.rate <= c.alpha < fl.rate
    assert recheck(sys, c) == pytest.approx(fl.rate, rel=1e-6)


def test_scalar_with_exact_p_beyond_any_trig_polynomial():
    """a(t) = -0.1 + 3 cos t: P(t) = exp(-6 sin t) spans e^12; 0.98 of the rate is proved."""
    sys, known = scalar()
    c = certify_lifted(sys)
    assert c.certified and c.alpha == pytest.approx(0.98 * known, rel=1e-6)
    recheck(sys, c)
    assert c.kappa >= math.exp(6)  # the exact transient: |x(t)| / |x(s)| reaches e^6 e^{-alpha (t - s)}


def test_enclosure_covers_the_truth_with_few_terms():
    """With 6 Taylor terms the bound is large, yet still holds the true transition matrix."""
    sys, _ = random_trig(2, 1)
    Phi, E, _ = validated_transitions(sys, steps=40, terms=6)
    Phi30, E30, _ = validated_transitions(sys, steps=40)
    true = scipy_steps(sys, 40)
    err = np.linalg.norm(Phi - true, 2, axis=(1, 2))
    assert np.all(err <= E) and E.max() > 1e3 * E30.max()
    assert np.all(np.linalg.norm(Phi30 - true, 2, axis=(1, 2)) <= E30 + 1e-10)


def test_unstable_and_above_rate_refused():
    my, _ = markus_yamabe()
    c = certify_lifted(my)
    assert not c.certified and "not exponentially stable" in c.status
    sys, known = scalar(-0.5, 1.0)
    c = certify_lifted(sys, alpha=1.001 * known)
    assert not c.certified and math.isnan(c.alpha)


def test_needs_a_trigonometric_polynomial():
    sys = PeriodicSystem(lambda s: np.array([[-1.0 + abs(math.sin(s))]]), 2 * math.pi)
    c = certify_lifted(sys)
    assert not c.certified and "trigonometric polynomial" in c.status


def test_pipeline_route_lifted_and_the_ode_route_kept_when_tight():
    res = certify_ltv("[[-0.5 + cos(t)]]", "2*pi", route="lifted")
    assert res.certified and res.proved_by == "lifted" and res.lifted is not None
    assert res.to_dict()["lifted"]["certified"] is True
    res = certify_ltv("[[-0.5 + cos(t)]]", "2*pi", route="ode")
    assert res.lifted is not None and res.lifted.certified and res.ode is not None and res.ode.certified
    assert res.proved_by == "ode"  # both at 0.98: the smooth P(t) is reported, its tighter kappa with it
    assert res.kappa == res.ode.kappa < res.lifted.kappa


def test_pipeline_hard_system_proved_by_the_lifted_route():
    sys, _ = system("random 3x3 seed 3")
    res = certify_ltv(sys, route="ode")
    assert res.certified and res.proved_by == "lifted" and res.certified_rate >= 0.95 * res.floquet.rate
    assert res.ode is not None and not res.ode.certified  # one attempt within the side budget
    assert "lifted route: certified" in res.status and "ode route: not certified" in res.status


def test_default_route_on_six_states_skips_the_sdp_and_certifies():
    sys, _ = system("random 6x6 seed 7")
    res = certify_ltv(sys)  # route "both"
    assert res.certified and res.certified_rate >= 0.95 * res.floquet.rate
    assert res.certificate is None and "sdp route: skipped: 6 states" in res.status


def test_route_lifted_on_an_unstable_system_says_why():
    res = certify_ltv("[[0.1, 1], [0, 0.1]]", "pi", route="lifted")
    assert not res.certified and "not exponentially stable" in res.status and res.status.startswith("not certified")
