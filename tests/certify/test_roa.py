"""Region of attraction from law (8)'s nonlinear terms: proved, and checked against simulation."""

import dataclasses
import json
import math

import numpy as np
import pytest
import scipy.integrate
import sympy as sp

from ebvs_cert.certify import roa
from ebvs_cert.certify.roa import RoaCertificate, certify_region, deviation_terms, prove_region
from ebvs_cert.certify.roa_sim import SimulatedRegion, simulated_region
from ebvs_cert.model.control_law import SYM, T

#: The issue's target: certified ball within this factor of the simulated converging radius.
TARGET_RATIO = 5.0
#: Deviation at the end of a scipy run that counts as converged.
CONVERGED = 1e-2
#: Lighter search, proof and simulation for the tests (the CLI uses the defaults).
FAST = {"safety": (0.8, 0.6), "n_directions": 8, "n_phases": 3, "n_bisect": 4, "periods": 30}


@pytest.fixture(scope="module")
def cert(paper):
    return certify_region(paper, **FAST)


def _loop_rhs(setup):
    """The closed loop in (x, xdot) from law (8) as written in the paper, forward constants."""
    a, w, K = setup.orbit.a, setup.orbit.omega, setup.control.K
    p1, p2, p3 = setup.plant.p1_fwd, setup.plant.p2_fwd, setup.plant.p3_fwd

    def rhs(t, y):
        x, v = y
        s, c = math.sin(w * t), math.cos(w * t)
        u = (p1 * a * w * c - a * w * w * s + p3 - K * (x * v * v - a**3 * w * w * s * c * c)) / p2
        return [v, -p1 * v + p2 * u - p3]

    return rhs


def _deviation_after(setup, t0, xi, horizon):
    a, w = setup.orbit.a, setup.orbit.omega
    y0 = [a * math.sin(w * t0) + xi[0], a * w * math.cos(w * t0) + xi[1]]
    sol = scipy.integrate.solve_ivp(_loop_rhs(setup), (t0, t0 + horizon), y0, rtol=1e-7, atol=1e-9)
    tf = sol.t[-1]
    return math.hypot(sol.y[0, -1] - a * math.sin(w * tf), sol.y[1, -1] - a * w * math.cos(w * tf))


def test_certified_within_target_of_simulation_and_inside_it(cert):
    assert cert.certified, cert.status
    assert cert.proof.proved and cert.level <= cert.grid_level
    sim = cert.simulated
    assert sim is not None and sim.rays > 0
    assert cert.ratio == pytest.approx(sim.radius / cert.ball_radius)
    print(f"certified ball {cert.ball_radius:.4g}, simulated {sim.radius:.4g}, ratio {cert.ratio:.3g}")
    assert 1.0 <= cert.ratio <= TARGET_RATIO
    assert f"{cert.ratio:.3g} x" in cert.status


def test_boundary_of_certified_set_converges_in_simulation(paper, cert):
    """Points on the boundary of E(t0) (the largest certified set), at several phases, converge."""
    period = 2 * math.pi / paper.orbit.omega
    for t0 in np.arange(3) * period / 3 + 0.1:
        P = cert.P(t0)[0]
        for ang in np.arange(3) * (2 * math.pi / 3) + 0.3 * t0:
            u = np.array([math.cos(ang), math.sin(ang)])
            xi = math.sqrt(cert.level / (u @ P @ u)) * u
            assert xi @ P @ xi == pytest.approx(cert.level)
            assert _deviation_after(paper, t0, xi, 30 * period) < CONVERGED


def test_ball_inside_every_ellipsoid(cert):
    ts = np.linspace(0.0, 2 * math.pi / cert.omega, 97)
    lam = np.linalg.eigvalsh(cert.P(ts))
    assert lam[:, 0].min() > 0 and lam[:, -1].max() <= cert.proof.lam_max
    assert cert.ball_radius <= math.sqrt(cert.level / lam[:, -1].max())


def test_round_trip(cert):
    back = RoaCertificate.from_dict(json.loads(json.dumps(cert.to_dict())))
    assert back == cert
    assert back.to_dict()["ratio_simulated_over_certified"] == cert.ratio
    assert SimulatedRegion.from_dict(cert.simulated.to_dict()) == cert.simulated


def test_too_large_level_or_wrong_P_is_refused(paper, cert):
    Pc = np.asarray(cert.P_coefficients)
    over = prove_region(paper, Pc, 1.2 * cert.grid_level)
    assert not over.proved and over.ball_radius == 0 and "fails at t" in over.reason
    wrong = np.zeros_like(Pc)
    wrong[0] = (1.0, 0.0, 1e-3)  # not a Lyapunov function of the linearisation
    bad = prove_region(paper, wrong, 1e-6)
    assert not bad.proved and "not a Lyapunov function" in bad.reason
    assert not prove_region(paper, Pc[:2], 0.1).proved  # an even number of coefficients
    assert not prove_region(paper, Pc, -1.0).proved


def test_budget_exhausted_is_not_a_certificate(paper, cert):
    res = prove_region(paper, np.asarray(cert.P_coefficients), 0.999 * cert.grid_level, budget=20_000)
    assert not res.proved and "within 20000 boxes" in res.reason


def test_unstable_orbit_gives_a_clear_status(paper):
    bad = dataclasses.replace(paper, control=dataclasses.replace(paper.control, K=400.0))
    c = certify_region(bad, simulate=False)
    assert not c.certified and c.ball_radius == 0 and c.ratio is None
    assert "not locally stable" in c.status


def test_switched_proof_at_both_p1(paper, cert):
    """A small level of the forward P(t) also holds with p1 switching (both vertices proved)."""
    res = prove_region(paper, np.asarray(cert.P_coefficients), 0.2 * cert.level, switched=True)
    assert res.proved and "2 value(s) of p1" in res.reason


def test_deviation_terms_match_the_loop(paper):
    """The symbolic f(t, xi) equals the loop's acceleration minus the orbit's, at random points."""
    vals = {SYM.p1: paper.plant.p1_fwd, SYM.K: paper.control.K, SYM.a: paper.orbit.a, SYM.omega: paper.orbit.omega}
    terms = {m: [sp.lambdify(T, c.subs(vals)) for c in rows] for m, rows in deviation_terms().items()}
    rhs = _loop_rhs(paper)
    a, w = paper.orbit.a, paper.orbit.omega
    rng = np.random.default_rng(3)
    for t, e1, e2 in rng.uniform(-2, 2, size=(20, 3)):
        f = [sum(fn[r](t) * e1**i * e2**j for (i, j), fn in terms.items()) for r in (0, 1)]
        x, v = a * math.sin(w * t) + e1, a * w * math.cos(w * t) + e2
        acc = rhs(t, [x, v])[1] + a * w * w * math.sin(w * t)
        assert f[0] == pytest.approx(e2) and f[1] == pytest.approx(acc, rel=1e-10, abs=1e-12)
    assert roa._odd_loop()


def test_interval_arithmetic_encloses_samples():
    rng = np.random.default_rng(0)
    lo = rng.uniform(-20, 20, 400)
    hi = lo + rng.uniform(0, 3, 400) ** 3
    X = roa._Iv(lo, hi)
    Y = roa._Iv(lo[::-1] * 0.3, hi[::-1] * 0.3 + 0.1)
    for _ in range(9):
        s = rng.uniform(size=400)
        x, y = lo + s * (hi - lo), Y.lo + s[::-1] * (Y.hi - Y.lo)
        for iv, val in ((X * Y, x * y), (X - Y, x - y), (2.5 * X + Y, 2.5 * x + y), (X**3, x**3),
                        (X**2, x**2), (X**0, np.ones_like(x)), (roa._IV_MODULE["sin"](X), np.sin(x)),
                        (roa._IV_MODULE["cos"](Y), np.cos(y))):
            assert np.all(iv.lo <= val) and np.all(val <= iv.hi)
    # extrema inside an interval are caught
    S = roa._IV_MODULE["sin"](roa._Iv(np.array([1.0, 4.0]), np.array([2.0, 5.0])))
    assert S.hi[0] == 1.0 and S.lo[1] == -1.0


def test_simulated_region_reacts_to_the_gain(paper):
    """The oracle is not blind: a gain that destabilises the orbit shrinks the simulated radius."""
    weak = simulated_region(paper, n_directions=4, n_phases=1, n_bisect=3, periods=20)
    bad = dataclasses.replace(paper, control=dataclasses.replace(paper.control, K=400.0))
    unstable = simulated_region(bad, n_directions=4, n_phases=1, n_bisect=3, periods=20)
    assert unstable.radius < 0.1 < weak.radius
