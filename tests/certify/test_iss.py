"""ISS radii: certified >= simulated worst case, always; exact gains on LTI references."""

import math

import numpy as np
import pytest

from ebvs_cert.certify.corollaries import corollary1_for_setup
from ebvs_cert.certify.iss import invariant_ellipsoid, iss_radius, peak_to_peak_gain, simulate_worst_case
from ebvs_cert.certify.ltv import PeriodicSystem, floquet
from ebvs_cert.certify.orbit import orbit_system


@pytest.fixture(scope="module")
def paper_iss(paper):
    c1 = corollary1_for_setup(paper)
    sys = orbit_system(paper)
    return iss_radius(sys, paper.iss.disturbance_bound(paper.control.K), paper_gain=c1.kappa / c1.alpha)


def test_paper_iss_eight_times_tighter(paper_iss):
    r = paper_iss
    assert r.paper_bound == pytest.approx(1.30221, rel=1e-5)
    assert r.certified_radius is not None
    assert r.paper_bound / r.certified_radius >= 8.0
    assert r.certified_radius >= r.worst_case_lower
    # the exact gain and the simulated bang-bang response agree (the bound is attained)
    assert r.worst_case_lower == pytest.approx(r.gamma_pp * r.disturbance_bound, rel=1e-4)


def test_first_order_lti_exact():
    """x' = -a x + d: gamma_pp = 1/a, and the best invariant ellipsoid gives exactly 1/a."""
    a = 0.7
    sys = PeriodicSystem.from_fourier([[-a]], period=1.0, B=[[1.0]])
    pp = peak_to_peak_gain(sys)
    assert pp.gain == pytest.approx(1 / a, rel=1e-4)
    ell = invariant_ellipsoid(sys, degree=0, iters=30)
    assert ell.certified and ell.radius_per_unit == pytest.approx(1 / a, rel=1e-3)
    assert ell.radius_per_unit >= simulate_worst_case(sys, pp)


def test_second_order_lti_gain_is_l1_norm():
    """gamma_pp of xi' = A xi + b d equals max_c int |c^T e^{A t} b| dt (checked by quadrature)."""
    import scipy.linalg

    A = np.array([[0.0, 1.0], [-4.0, -0.8]])
    sys = PeriodicSystem.from_fourier(A, period=1.0)
    pp = peak_to_peak_gain(sys)
    tau = np.linspace(0, 40, 80001)
    E = np.stack([scipy.linalg.expm(A * x) @ np.array([0, 1.0]) for x in tau[::20]])
    ang = np.linspace(0, np.pi, 721)
    vals = [np.trapezoid(np.abs(E @ np.array([math.cos(p), math.sin(p)])), tau[::20]) for p in ang]
    assert pp.gain == pytest.approx(max(vals), rel=2e-3)


@pytest.mark.parametrize("seed", range(8))
def test_certified_radius_never_below_worst_case_random(seed, random_trig_system):
    rng = np.random.default_rng(500 + seed)
    while True:
        sys = random_trig_system(rng, 2 + seed % 2)
        if floquet(sys).rate > 0.05:
            break
    ell = invariant_ellipsoid(sys, degree=2)
    pp = peak_to_peak_gain(sys)
    wc = simulate_worst_case(sys, pp)
    assert wc <= pp.gain * (1 + 1e-3)
    if ell.certified:
        assert ell.radius_per_unit >= wc
        assert ell.radius_per_unit >= pp.gain * (1 - 1e-3)


def test_unstable_system_has_no_radius():
    sys = PeriodicSystem.from_fourier([[0.1, 1.0], [-1.0, 0.1]], period=1.0)
    ell = invariant_ellipsoid(sys)
    assert not ell.certified and "unstable" in ell.status
    assert math.isinf(peak_to_peak_gain(sys).gain)


#: The ellipsoid's proved p_min may sit below the grid minimum of lambda_min(P(t)) by rounding only
P_MIN_SLACK = 1e-9


def test_ellipsoid_P_reachable_in_seconds(paper, paper_iss):
    """result.ellipsoid.P(t), t in seconds: periodic, and >= p_min I (the radius's premise)."""
    from ebvs_cert.certify.iss import EllipsoidCertificate, IssResult

    ell = paper_iss.ellipsoid
    period = math.pi / paper.orbit.omega
    ts = np.linspace(0.0, period, 257)
    P = ell.P(ts)
    assert P.shape == (257, 2, 2)
    assert np.allclose(P[0], P[-1], rtol=1e-12, atol=1e-12)
    assert np.linalg.eigvalsh(P)[:, 0].min() >= ell.p_min * (1 - P_MIN_SLACK)
    back = IssResult.from_dict(paper_iss.to_dict())
    assert back == paper_iss
    assert EllipsoidCertificate.from_dict(ell.to_dict()) == ell
    assert np.array_equal(back.ellipsoid.P(ts), P)


#: The peak gain of the README's Mathieu example by an independent adjoint optimisation (the
#: issue that asked for lower <= exact <= upper measured it: 19.9418).
MATHIEU_ADJOINT_GAIN = 19.9418


def test_lower_exact_upper_ordered_on_mathieu():
    """The quadrature's gain was 0.1 % low (19.9226 < the simulated 19.9395); the refined gain
    is evaluated between exact switching times, so lower <= exact <= upper holds."""
    sys = PeriodicSystem.from_sympy("[[0, 1], [-(2 - 2*cos(2*t)), -0.2]]", "pi")
    r = iss_radius(sys, 1.0)
    assert r.worst_case_lower <= r.gamma_pp <= r.certified_radius
    assert r.gamma_pp == pytest.approx(MATHIEU_ADJOINT_GAIN, abs=2e-4)


def test_bang_bang_state_matches_a_forward_simulation():
    """The periodicity-based bang-bang state against a plain forward integration of the same
    input (its switching function from a fresh adjoint integration over the whole horizon)."""
    import scipy.integrate
    import scipy.optimize

    from ebvs_cert.certify.peak import _bang_bang_state

    sys = PeriodicSystem.from_sympy("[[0, 1], [-(3 + 1.5*cos(t)), -0.6 + 0.3*sin(2*t)]]", "2*pi")
    b = np.array([0.0, 1.0])
    c = np.array([0.6, 0.8])
    periods, t_star = 6, 0.7
    x = _bang_bang_state(sys, t_star, c, b, periods, 2000)
    t_end = t_star + periods * sys.period
    adj = scipy.integrate.solve_ivp(lambda s, lam: -sys.A(s).T @ lam, (t_end, t_star), c, method="DOP853",
                                    rtol=1e-12, atol=1e-14, dense_output=True)
    # the input's switching times: the sign changes of b . lambda(s) on a fine grid, each refined
    # by a root search; between them the input is constant and the integration smooth
    grid = np.linspace(t_star, t_end, 20_001)
    sw = b @ adj.sol(grid)
    cuts = [scipy.optimize.brentq(lambda s: b @ adj.sol(s), grid[i], grid[i + 1], xtol=1e-13)
            for i in np.flatnonzero(np.sign(sw[:-1]) * np.sign(sw[1:]) < 0)]
    y = np.zeros(2)
    for lo, hi in zip([t_star, *cuts], [*cuts, t_end]):
        u = np.sign(b @ adj.sol(0.5 * (lo + hi)))
        y = scipy.integrate.solve_ivp(lambda s, yy, u=u: sys.A(s) @ yy + b * u, (lo, hi), y, method="DOP853",
                                      rtol=1e-12, atol=1e-14).y[:, -1]
    assert len(cuts) >= 2 * periods  # the worst input switches at least twice a period
    assert np.allclose(x, y, rtol=1e-8, atol=1e-10)  # measured: 1e-12 apart
    assert c @ x > 0


#: Random planar row sets for the exact direction search, and the brute-force grid it must match.
DIRECTION_CASES = 50
DIRECTION_GRID = 5_001


def test_best_direction_2d_matches_a_dense_grid():
    """max_c sum w_j |h_j . c| over unit c: never below a dense grid of directions, and above it
    by no more than the grid's Lipschitz slack (half a step of sum w_j |h_j|)."""
    from ebvs_cert.certify.peak import best_direction_2d

    rng = np.random.default_rng(11)
    phi = np.linspace(0.0, np.pi, DIRECTION_GRID)
    U = np.stack([np.cos(phi), np.sin(phi)])
    for _ in range(DIRECTION_CASES):
        R = int(rng.integers(1, 300))
        H = rng.normal(size=(R, 2)) * (rng.random((R, 1)) < 0.9)  # some zero rows
        w = rng.random(R) * (rng.random(R) < 0.95)                 # some zero weights
        val, c = best_direction_2d(H, w)
        grid = float(((np.abs(H @ U)) * w[:, None]).sum(axis=0).max())
        slack = float((w * np.linalg.norm(H, axis=1)).sum()) * (phi[1] - phi[0]) / 2
        assert np.linalg.norm(c) == pytest.approx(1.0, abs=1e-12)
        assert float(np.abs(H @ c) @ w) == pytest.approx(val, rel=1e-12, abs=1e-15)
        assert grid - 1e-12 * max(1.0, grid) <= val <= grid + slack + 1e-12
