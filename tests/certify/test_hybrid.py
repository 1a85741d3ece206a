"""The continuous loop on the switched plant: saltation monodromy against central differences.

The oracle integrates the nonlinear closed loop (plant switched by the sign of v, law (8)
through the numpy twin of the generated controller) with an adaptive integrator, the
reversals as events, and differentiates the period map by central differences: no
variational equation, no saltation matrix.
"""

import math

import numpy as np
import pytest
import scipy.integrate

from ebvs_cert.certify.hybrid import PlantLoop
from ebvs_cert.certify.loop_models import certify_plant_loop
from ebvs_cert.certify.ltv import floquet
from ebvs_cert.certify.orbit import orbit_system
from ebvs_cert.model.control_law import numpy_law

#: Exact rates agree with the nonlinear oracle to this (the issue's 1 %).
RATE_RTOL = 0.01
#: Central-difference step [m, m/s].
FD_STEP = 1e-7
#: With equal forward and backward constants the loop is the paper's: rates agree to this.
PAPER_RTOL = 1e-4


def oracle_period_map(setup, y0):
    law = numpy_law(setup)
    pl = setup.plant

    def rhs(fwd):
        p = (pl.p1_fwd, pl.p2_fwd, pl.p3_fwd) if fwd else (pl.p1_bwd, pl.p2_bwd, pl.p3_bwd)
        return lambda t, y: [y[1], -p[0] * y[1] + p[1] * float(law(t, y[0] * y[1], y[1])) - p[2]]

    def crossing(t, y):
        return y[1]
    crossing.terminal = True

    T = setup.orbit.period
    t, y = 0.0, list(y0)
    while t < T:
        fwd = y[1] > 0
        sol = scipy.integrate.solve_ivp(rhs(fwd), (t, T), y, method="DOP853", rtol=1e-12, atol=1e-14,
                                        events=crossing)
        if sol.status == 1:
            t = float(sol.t_events[0][0])
            y = [float(sol.y_events[0][0][0]), math.copysign(1e-300, -1.0 if fwd else 1.0)]
        else:
            return np.array(sol.y[:, -1])
    return np.array(y)


@pytest.mark.slow
@pytest.mark.parametrize("switch", ["reference", "v_hat"])
def test_rate_matches_nonlinear_central_differences(paper, switch):
    s = paper.replace(control={"switch": switch})
    orb = PlantLoop(s).analyse()
    assert np.max(np.abs(oracle_period_map(s, orb.y0) - orb.y0)) < 1e-9
    J = np.column_stack([(oracle_period_map(s, orb.y0 + FD_STEP * e) - oracle_period_map(s, orb.y0 - FD_STEP * e))
                         / (2 * FD_STEP) for e in np.eye(2)])
    rate = -math.log(np.max(np.abs(np.linalg.eigvals(J)))) / s.orbit.period
    assert orb.rate == pytest.approx(rate, rel=RATE_RTOL), (switch, orb.rate, rate)


def test_equal_constants_reproduce_the_paper(paper):
    pl = paper.plant
    s = paper.replace(plant={"p1_bwd": pl.p1_fwd, "p2_bwd": pl.p2_fwd, "p3_bwd": pl.p3_fwd})
    paper_rate = floquet(orbit_system(s)).rate
    assert PlantLoop(s).analyse().rate == pytest.approx(paper_rate, rel=PAPER_RTOL)


def test_plant_certificate_is_tight_and_never_above(paper):
    c = certify_plant_loop(paper.replace(control={"switch": "reference"}))
    assert c.certified and c.certified_rate <= c.floquet_rate
    assert c.certified_rate >= 0.97 * c.floquet_rate


def oracle_with_error(setup, y0, e, ta, tb):
    """y(T) of the nonlinear loop whose law is fed (x xdot + e_q, xdot + e_l) over [ta, tb]."""
    law = numpy_law(setup)
    pl = setup.plant

    def rhs(fwd, ee):
        p = (pl.p1_fwd, pl.p2_fwd, pl.p3_fwd) if fwd else (pl.p1_bwd, pl.p2_bwd, pl.p3_bwd)
        return lambda t, y: [y[1], -p[0] * y[1] + p[1] * float(law(t, y[0] * y[1] + ee[0], y[1] + ee[1])) - p[2]]

    def crossing(t, y):
        return y[1]
    crossing.terminal = True

    t, y = 0.0, list(y0)
    for t_end, ee in ((ta, (0.0, 0.0)), (tb, e), (setup.orbit.period, (0.0, 0.0))):
        while t < t_end:
            fwd = y[1] > 0
            sol = scipy.integrate.solve_ivp(rhs(fwd, ee), (t, t_end), y, method="DOP853", rtol=1e-12,
                                            atol=1e-14, events=crossing)
            if sol.status == 1:
                t = float(sol.t_events[0][0])
                y = [float(sol.y_events[0][0][0]), math.copysign(1e-300, -1.0 if fwd else 1.0)]
            else:
                t, y = t_end, list(sol.y[:, -1])
    return np.array(y)


#: The errors' effect through the variational equation agrees with central differences to this.
INPUT_RTOL = 1e-4
#: Central-difference step of the errors [m^2/s, m/s].
E_STEP = 1e-6


def test_input_integral_matches_nonlinear_central_differences(paper):
    """Errors held over a stretch of the period that holds a reversal: Phi(T, 0) (G(tb) - G(ta))
    against the nonlinear loop's y(T) differentiated in the errors."""
    grid = 240
    orb = PlantLoop(paper).analyse(grid=grid)
    ka, kb = grid // 4 - 6, grid // 4 + 6  # around the first reversal (v = 0 near T / 4)
    T = paper.orbit.period
    ta, tb = ka * T / grid, kb * T / grid
    assert any(ta < c < tb for c in orb.crossings)
    G = [np.zeros((2, 2))] + list(orb.input_integrals)
    predicted = orb.monodromy @ (G[kb] - G[ka])
    fd = np.column_stack([(oracle_with_error(paper, orb.y0, E_STEP * e, ta, tb)
                           - oracle_with_error(paper, orb.y0, -E_STEP * e, ta, tb)) / (2 * E_STEP)
                          for e in np.eye(2)])
    assert np.allclose(predicted, fd, rtol=INPUT_RTOL, atol=INPUT_RTOL * np.abs(fd).max())


def test_plant_radius_brackets(paper):
    c = certify_plant_loop(paper)
    iss = c.iss
    assert iss is not None and 0 < iss["position_lower"] <= iss["position_upper"] <= 1.01 * iss["position_lower"]
