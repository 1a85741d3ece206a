"""Periodic Lyapunov certificates: soundness against Floquet, the paper's setup, bad solver output."""

import dataclasses
import math

import numpy as np
import pytest
import sympy as sp

from ebvs_cert.certify.corollaries import corollary1_for_setup
from ebvs_cert.certify.ltv import PeriodicSystem, floquet, kappa_star
from ebvs_cert.certify.lyapunov import (
    PeriodicLyapunovProblem,
    certify_rate,
    max_certified_rate,
    verify_lyapunov,
)
from ebvs_cert.certify.orbit import orbit_system
from ebvs_cert.certify.trigsdp import TrigPoly
from ebvs_cert.exceptions import CertificationError

t = sp.Symbol("t", real=True)


@pytest.fixture(scope="module")
def paper_sys(paper):
    return orbit_system(paper)


def test_paper_rate_is_099_of_floquet(paper_sys):
    rs = max_certified_rate(paper_sys, degree=4)
    assert rs.floquet.rate == pytest.approx(0.1799, abs=1e-4)
    assert rs.certified and rs.rate >= 0.99 * rs.floquet.rate
    assert rs.rate < rs.floquet.rate
    assert rs.best.margin_grid > 0 and rs.best.margin_gram > 0


def test_constant_P_cannot_certify_positive_rate(paper_sys):
    """Degree 0 (constant P) fails at any positive rate: A(t) e1 = 0 where cos(wt) = 0."""
    cert = certify_rate(paper_sys, 0.01, degree=0)
    assert not cert.certified


@pytest.mark.parametrize("alpha", [0.05, 0.116941, 0.15])
def test_kappa_between_exact_and_paper(paper, paper_sys, alpha):
    cert = certify_rate(paper_sys, alpha, degree=4)
    assert cert.certified
    ks = kappa_star(paper_sys, alpha)
    assert cert.kappa >= ks * (1 - 1e-6)
    if alpha == 0.116941:
        assert cert.kappa < 0.6 * corollary1_for_setup(paper).kappa  # clearly below 2.64


def test_certificate_decays_along_solutions(paper_sys):
    """Independent route: V(t) = x^T P(t) x along simulated solutions decays at 2 alpha."""
    import scipy.integrate

    cert = certify_rate(paper_sys, 0.15, degree=4)
    rng = np.random.default_rng(0)
    for _ in range(5):
        x0 = rng.normal(size=2)
        ts = np.linspace(0, 6, 601)
        sol = scipy.integrate.solve_ivp(lambda tt, x: paper_sys.A(tt) @ x, (0, 6), x0, t_eval=ts,
                                        rtol=1e-11, atol=1e-13)
        P = cert.P_of_t(ts)
        V = np.einsum("ti,tij,tj->t", sol.y.T, P, sol.y.T)
        assert np.all(V * np.exp(2 * 0.15 * ts) <= V[0] * (1 + 1e-7))


def test_markus_yamabe_never_certified():
    c, s = sp.cos(t), sp.sin(t)
    A = sp.Matrix([[-1 + 1.5 * c**2, 1 - 1.5 * s * c], [-1 - 1.5 * s * c, -1 + 1.5 * s**2]])
    sys = PeriodicSystem.from_sympy(A, sp.pi)
    assert not max_certified_rate(sys).certified
    for deg in (0, 2, 4):
        assert not certify_rate(sys, 0.0, degree=deg).certified


def test_callable_system_refused_for_sdp():
    sys = PeriodicSystem(lambda tt: np.array([[-1.0, np.sign(np.cos(tt))], [0, -1]]), 2 * math.pi,
                         breakpoints=[math.pi / 2, 3 * math.pi / 2])
    with pytest.raises(CertificationError, match="trigonometric polynomial"):
        certify_rate(sys, 0.1)


def test_inaccurate_solver_is_not_a_certificate(paper_sys, monkeypatch):
    """The point clarabel returns at a certifiable rate, relabelled 'optimal_inaccurate': refused."""
    prob = PeriodicLyapunovProblem(paper_sys, 2)
    assert prob.solve(0.1).certified
    real_solve = prob.sdp.solve

    def inaccurate(*args, **kwargs):
        return dataclasses.replace(real_solve(*args, **kwargs), status="optimal_inaccurate")

    monkeypatch.setattr(prob.sdp, "solve", inaccurate)
    cert = prob.solve(0.1)
    assert not cert.certified and "inaccurate" in cert.status


def test_verification_rejects_perturbed_P(paper_sys):
    cert = certify_rate(paper_sys, 0.17, degree=4)
    assert cert.certified
    P = TrigPoly.from_trig_matrix(cert.P_theta)
    # perturb only the first harmonic: no longer a Lyapunov matrix at this rate
    bad = TrigPoly({k: (v * (1.5 if k in (1, 2) else 1.0)) for k, v in P.coeffs.items()}, P.shape)
    res = verify_lyapunov(paper_sys, bad, 0.17, degree=4)
    assert not res.certified and "margin" in res.status
    # and the unperturbed P, given without Gram matrices, passes on the Lipschitz route
    assert verify_lyapunov(paper_sys, P, 0.169, degree=4, n_grid=1 << 16).margin_grid > 0


#: A(t) on the grid, one call on the array against one time at a time
GRID_ATOL = 1e-12


def test_grid_check_falls_back_to_pointwise_A():
    """The grid check evaluates sys.A itself; a callable that answers arrays wrongly (but single
    times rightly) is caught by the spot checks and evaluated point by point."""
    good = PeriodicSystem.from_fourier([[-1.0, 0.5], [0.0, -2.0]], [[[0.3, 0.0], [0.2, 0.1]]],
                                       [[[0.0, 0.4], [0.0, 0.0]]], period=2.0)
    tricky = PeriodicSystem(lambda tt: good.A(tt) * (1.0 if np.ndim(tt) == 0 else 2.0), 2.0, trig=good.trig)
    P = TrigPoly({0: np.eye(2)}, (2, 2))
    ref = verify_lyapunov(good, P, 0.1, n_grid=256).margin_grid
    assert verify_lyapunov(tricky, P, 0.1, n_grid=256).margin_grid == pytest.approx(ref, abs=GRID_ATOL)
    doubled = PeriodicSystem(lambda tt: 2.0 * good.A(tt), 2.0, trig=good.trig)
    assert verify_lyapunov(doubled, P, 0.1, n_grid=256).margin_grid != pytest.approx(ref, abs=1e-3)


#: The soundness sweep: 500 random systems in chunks that pytest-xdist spreads over workers.
SOUNDNESS_SYSTEMS = 500
SOUNDNESS_CHUNKS = 10
SOUNDNESS_SEED = 2026
CHUNK = SOUNDNESS_SYSTEMS // SOUNDNESS_CHUNKS
#: A chunk must certify at least this share of its stable systems at half their alpha_star
#: (degree 2): the engine is not vacuous. Measured: 0.78 to 0.97 per chunk, 239 of the 273
#: stable systems (0.875) over the 500.
MIN_CERTIFIED_SHARE = 0.75
#: Each chunk holds at least this many stable and this many unstable systems (so the 500 hold
#: at least 100 of each).
MIN_EACH_KIND = 10
#: Tolerances of the sweep's Floquet oracle: its rates differ from the default tolerances'
#: (1e-11, 1e-13) by at most 8e-9 relative on the sweep's systems, far inside the 0.1 % to 20 %
#: by which a probe rate is drawn above alpha_star, and they take 40 % less time.
SWEEP_RTOL, SWEEP_ATOL = 1e-9, 1e-12


def _sweep_system(random_trig_system, k):
    """System k of the sweep, its Floquet analysis and the rate drawn above alpha_star (stable
    ones): from its own generator, seeded (SOUNDNESS_SEED, k), so that every chunk draws its
    systems alone (no chunk waits for another's Floquet analyses)."""
    rng = np.random.default_rng([SOUNDNESS_SEED, k])
    sys = random_trig_system(rng, 2 + k % 3)
    fl = floquet(sys, rtol=SWEEP_RTOL, atol=SWEEP_ATOL)
    above = fl.rate * (1.0 + rng.uniform(0.001, 0.2)) + 1e-6 if fl.stable else None
    return sys, fl, above


@pytest.mark.slow
@pytest.mark.parametrize("chunk", range(SOUNDNESS_CHUNKS))
def test_soundness_500_random_systems(random_trig_system, chunk):
    """No system with rho(M) >= 1 is certified (not even to grow at half its rate); no
    certified rate reaches alpha_star.

    Chunk ``chunk`` checks systems chunk*50 .. chunk*50 + 49 of the seeded sweep; it holds at
    least MIN_EACH_KIND stable and unstable ones.
    """
    counts = {"stable": 0, "unstable": 0, "certified_below": 0}
    for k in range(chunk * CHUNK, (chunk + 1) * CHUNK):
        sys, fl, above = _sweep_system(random_trig_system, k)
        prob = PeriodicLyapunovProblem(sys, degree=2)
        if fl.stable:
            counts["stable"] += 1
            c = prob.solve(above)
            assert not c.certified, (k, fl.rate, above, c.status)
            below = prob.solve(0.5 * fl.rate)
            if below.certified:
                counts["certified_below"] += 1
                assert below.rate < fl.rate
                assert math.exp(-below.rate * sys.period) > fl.spectral_radius
        else:
            # the weakest claim that is still false: growth at half the true rate (alpha =
            # rate / 2 < 0). Its feasible set holds that of every alpha >= rate / 2 (2 alpha P
            # grows with alpha), so a refusal here is the strictest probe of a false certificate
            counts["unstable"] += 1
            c = prob.solve(0.5 * fl.rate)
            assert not c.certified, (k, fl.spectral_radius, 0.5 * fl.rate, c.status)
    print(chunk, counts)
    assert counts["stable"] >= MIN_EACH_KIND and counts["unstable"] >= MIN_EACH_KIND, counts
    assert counts["certified_below"] >= MIN_CERTIFIED_SHARE * counts["stable"]  # the engine is not vacuous


#: 2 pi t / T against 2 omega t: equal up to the rounding of T = pi / omega
THETA_RTOL = 1e-12


def test_P_in_seconds_and_round_trip(paper, paper_sys):
    """cert.P(t) takes seconds: theta = 2 pi t / T = 2 omega t; results round-trip through JSON."""
    import json

    from ebvs_cert.certify.lyapunov import LyapunovCertificate, RateSearch

    rs = max_certified_rate(paper_sys, degree=2, refine=0)
    cert = rs.best
    ts = np.linspace(0.0, 3.0, 11)
    assert np.allclose(cert.P(ts), cert.P_theta(2 * paper.orbit.omega * ts), rtol=THETA_RTOL, atol=0)
    assert np.array_equal(cert.P_of_t(ts), cert.P(ts))
    assert np.array_equal(rs.P(ts), cert.P(ts))
    assert LyapunovCertificate.from_dict(json.loads(json.dumps(cert.to_dict()))) == cert
    back = RateSearch.from_dict(json.loads(json.dumps(rs.to_dict())))
    assert back == rs and back.status == rs.status
