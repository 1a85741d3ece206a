"""The sampled loop's exact rate against an independent nonlinear computation.

The oracle integrates the plant by an adaptive integrator with the reversal as an event
(no closed form, no hand Jacobian), feeds law (8) through the numpy twin of the generated
controller with numpy.median, and differentiates the whole period map by central
differences. The paper's switch on v_hat is left out of the 1 % check: there the
generated law's tanh(beta v_hat) is in its high-gain zone on the orbit (the model says
so in its notes), and no finite difference is accurate.
"""

import math

import numpy as np
import pytest
import scipy.integrate

from ebvs_cert.certify.discrete import discrete_rate
from ebvs_cert.certify.hybrid import PlantLoop
from ebvs_cert.certify.sampled import SampledLoop
from ebvs_cert.exceptions import CertificationError
from ebvs_cert.model.control_law import numpy_law

#: Exact rates agree with the nonlinear central-difference oracle to this (the issue's 1 %).
RATE_RTOL = 0.01
#: Central-difference step of the oracle [m, m/s] (small: the median's selection and the
#: window of a reversal must not change within it).
FD_STEP = 1e-8
#: The oracle's period map keeps our orbit to this [m, m/s] (its integration error).
ORBIT_ATOL = 1e-9


def _window(x, v, u, dt, pl):
    """The plant over one window by an adaptive integrator with the reversal as an event."""
    def mode(fwd):
        p = (pl.p1_fwd, pl.p2_fwd, pl.p3_fwd) if fwd else (pl.p1_bwd, pl.p2_bwd, pl.p3_bwd)
        return lambda t, y: [y[1], -p[0] * y[1] + p[1] * u - p[2]]

    def crossing(t, y):
        return y[1]
    crossing.terminal = True

    t, y = 0.0, [x, v]
    while t < dt:
        fwd = y[1] > 0
        sol = scipy.integrate.solve_ivp(mode(fwd), (t, dt), y, method="DOP853", rtol=1e-12, atol=1e-14,
                                        events=crossing)
        if sol.status == 1:  # reversed: continue in the other mode, unless friction holds the car
            t, y = float(sol.t_events[0][0]), [float(sol.y_events[0][0][0]), 0.0]
            other = mode(not fwd)(t, [y[0], 0.0])[1]
            if (other > 0) == fwd:
                return y[0], 0.0
            y[1] = math.copysign(1e-300, other)
        else:
            return float(sol.y[0, -1]), float(sol.y[1, -1])
    return y[0], y[1]


def oracle_period_map(setup, phase, Z, m):
    """The sampled loop over one period for the columns of Z (n, k): RK4, numpy law, np.median."""
    law = numpy_law(setup)
    dt = setup.control.dt
    N = round(setup.orbit.period / dt)
    Z = np.array(Z, float)
    for k in range(N):
        t = phase + k * dt
        xs = np.vstack([Z[0], Z[2:]])
        q = (xs[:-1] ** 2 - xs[1:] ** 2) / (2 * dt)
        ell = (xs[:-1] - xs[1:]) / dt
        u = law(t, np.median(q, axis=0), np.median(ell, axis=0))
        x, v = np.empty(Z.shape[1]), np.empty(Z.shape[1])
        for c in range(Z.shape[1]):
            x[c], v[c] = _window(float(Z[0, c]), float(Z[1, c]), float(u[c]), dt, setup.plant)
        Z = np.vstack([x, v, Z[0], Z[2:-1]])
    return Z


def oracle_rate(setup, phase, z_star, m):
    n = len(z_star)
    cols = [z_star] + [z_star + s * FD_STEP * e for e in np.eye(n) for s in (1, -1)]
    out = oracle_period_map(setup, phase, np.array(cols).T, m)
    J = np.array([(out[:, 1 + 2 * i] - out[:, 2 + 2 * i]) / (2 * FD_STEP) for i in range(n)]).T
    rho = np.max(np.abs(np.linalg.eigvals(J)))
    return -math.log(rho) / setup.orbit.period, out[:, 0]


@pytest.mark.slow
@pytest.mark.parametrize("switch", ["reference"])
@pytest.mark.parametrize("phase", [0.0037])
def test_rate_matches_nonlinear_central_differences(paper, switch, phase):
    s = paper.replace(control={"switch": switch})
    orb = SampledLoop(s).analyse(phase)
    rate, z_end = oracle_rate(s, phase, orb.z[0], 3)
    # the oracle's own period map keeps our orbit (to its integration accuracy)
    assert np.max(np.abs(z_end - orb.z[0])) < ORBIT_ATOL
    assert orb.rate == pytest.approx(rate, rel=RATE_RTOL), (switch, phase, orb.rate, rate)


@pytest.mark.slow
@pytest.mark.parametrize("dt, m", [(0.0075, 5)])
def test_rate_matches_oracle_for_other_windows_and_medians(paper, dt, m):
    s = paper.replace(control={"switch": "reference", "dt": dt})
    orb = SampledLoop(s, median=m).analyse(0.0004)
    rate, z_end = oracle_rate(s, 0.0004, orb.z[0], m)
    assert np.max(np.abs(z_end - orb.z[0])) < ORBIT_ATOL
    assert orb.rate == pytest.approx(rate, rel=RATE_RTOL)


def test_v_hat_switch_reports_the_high_gain_zone(paper):
    orb = SampledLoop(paper.replace(control={"switch": "v_hat"})).analyse(0.001)
    assert any("high-gain zone" in n for n in orb.notes)


def test_lifted_monodromy_is_the_product_of_the_windows(paper):
    orb = SampledLoop(paper.replace(control={"switch": "reference"})).analyse(0.002)
    assert discrete_rate(list(orb.A), paper.control.dt) == pytest.approx(orb.rate, rel=1e-12)
    assert orb.residual < 1e-10


def test_sampled_tends_to_plant_as_the_window_shrinks(paper):
    """Window averages, a median of 1 and the hold vanish as dt -> 0: the continuous loop's rate."""
    s = paper.replace(control={"switch": "v_hat"})
    plant = PlantLoop(s).analyse().rate
    rates = [SampledLoop(s.replace(control={"dt": s.orbit.period / N}), median=1).analyse(1e-5).rate
             for N in (300, 1500)]
    assert abs(rates[1] - plant) < abs(rates[0] - plant)
    assert rates[1] == pytest.approx(plant, rel=0.03)


def test_window_must_divide_the_period(paper):
    with pytest.raises(CertificationError, match="does not divide the orbit's period"):
        SampledLoop(paper.replace(control={"dt": 0.0047})).analyse()


#: The simulator's measured decay agrees with the sampled model's exact rate to this (the issue's 5 %).
SIM_RTOL = 0.05


def test_simulator_decay_matches_the_sampled_rate(paper):
    """The simulator (its own RK4 plant with the tanh switch, the generated C law, exact window
    averages fed back) from a perturbed start: the period-to-period change decays at the rate."""
    from ebvs_cert.sim import SimConfig, simulate

    s = paper.replace(control={"switch": "reference"})
    orb = SampledLoop(s).analyse(0.0)  # the simulator's windows start at t = 0
    N = len(orb.t)
    r = simulate(s, SimConfig(duration=36.0, feedback="window", x0=0.02))
    periods = len(r.t) // N
    X, V = r.x[: periods * N].reshape(periods, N), r.v[: periods * N].reshape(periods, N)
    d = np.array([np.max(np.hypot(X[i + 1] - X[i], (V[i + 1] - V[i]) / s.orbit.omega))
                  for i in range(periods - 1)])
    t = np.arange(periods - 1) * s.orbit.period
    measured = -np.polyfit(t[3:], np.log(d[3:]), 1)[0]
    assert measured == pytest.approx(orb.rate, rel=SIM_RTOL)
