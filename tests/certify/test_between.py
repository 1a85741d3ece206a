"""The sampled loop between its window instants: the sensitivity ranges against the window flow
sampled densely in tau, the transient gain against the exact intra-window Jacobians, the
worst-case |x| against simulated error sequences."""

import math

import numpy as np
import pytest

from ebvs_cert.certify.between import between_instants, orbit_position_peak, window_sensitivity_ranges
from ebvs_cert.certify.discrete import max_discrete_rate
from ebvs_cert.certify.loop_models import certify_sampled_loop, discrete_peak_gain
from ebvs_cert.certify.sampled import SampledLoop
from ebvs_cert.exceptions import ConfigError
from ebvs_cert.model.loop import WindowFlow

#: Samples of tau per window for the dense checks.
TAU_SAMPLES = 401


def _sampled_sensitivities(plant, x0, v0, u, h):
    """(samples, 4): dx/dv0, dx/du, dv/dv0, dv/du of WindowFlow over [0, tau], tau on a grid."""
    flow = WindowFlow(plant)
    out = []
    for tau in np.linspace(1e-12, h, TAU_SAMPLES):
        _, _, J, _ = flow(x0, v0, u, tau)
        out.append([J[0, 1], J[0, 2], J[1, 1], J[1, 2]])
    return np.array(out)


def _windows(plant, rng, count):
    """Random windows: forward and backward starts, commands that reverse or hold the car."""
    for _ in range(count):
        v0 = rng.choice([-1, 1]) * 10 ** rng.uniform(-4, math.log10(0.8))  # slow starts reverse within dt
        u = rng.uniform(-0.4, 0.4)
        yield rng.uniform(-0.2, 0.2), v0, u


def test_ranges_hold_every_sampled_instant_and_are_attained(paper):
    """Every sensitivity of WindowFlow at 401 instants of the window lies in its range; the
    range's ends are attained (to 1e-9) on windows without a reversal (one monotone term each)."""
    plant, h = paper.plant, 0.005
    rng = np.random.default_rng(11)
    kinds = {"one mode": 0, "reversal": 0, "stuck": 0}
    flow = WindowFlow(plant)
    for x0, v0, u in _windows(plant, rng, 300):
        r = window_sensitivity_ranges(plant, x0, v0, u, h)
        S = _sampled_sensitivities(plant, x0, v0, u, h)
        scale = np.maximum(1.0, np.abs(r).max(axis=1))
        assert np.all(S >= r[:, 0] - 1e-12 * scale) and np.all(S <= r[:, 1] + 1e-12 * scale), (v0, u)
        info = flow(x0, v0, u, h)[3]
        kind = "stuck" if info == "stuck" else ("reversal" if "->" in info else "one mode")
        kinds[kind] += 1
        if kind == "one mode":
            assert np.allclose(r[:, 0], S.min(axis=0), atol=1e-9) and np.allclose(r[:, 1], S.max(axis=0), atol=1e-9)
    assert min(kinds.values()) >= 10, kinds  # every kind of window was checked


def test_ranges_vectorised_equal_one_by_one(paper):
    rng = np.random.default_rng(5)
    w = np.array(list(_windows(paper.plant, rng, 50)))
    all_at_once = window_sensitivity_ranges(paper.plant, w[:, 0], w[:, 1], w[:, 2], 0.005)
    for k, (x0, v0, u) in enumerate(w):
        assert np.array_equal(all_at_once[k], window_sensitivity_ranges(paper.plant, x0, v0, u, 0.005))
    with pytest.raises(ConfigError, match="zero velocity"):
        window_sensitivity_ranges(paper.plant, 0.0, 0.0, 0.1, 0.005)


@pytest.fixture(scope="module")
def worst_orbit(paper):
    """The default loop's orbit at a phase in the worst-rate stretch, with its certificate."""
    loop = SampledLoop(paper, median=paper.control.median)
    orb = loop.analyse(0.0041)
    cert = max_discrete_rate(list(orb.A), paper.control.dt, orb.rate)
    assert cert.certified
    return loop, orb, cert


def test_gain_bounds_the_exact_intra_window_jacobians(worst_orbit):
    """||E_k(tau)||_2 from WindowFlow's Jacobian over tau and the command's gradient, on a grid
    of tau in every window: never above the bound, and the bound within 2 % of its largest."""
    loop, orb, cert = worst_orbit
    b = between_instants(loop, orb, cert.kappa, cert.alpha)
    flow, n, dt = WindowFlow(loop.setup.plant), loop.n, loop.setup.control.dt
    worst = 0.0
    for k in range(0, len(orb.t)):
        _, du, _, _ = loop.command(float(orb.t[k]), orb.z[k])
        for tau in np.linspace(1e-12, dt, 41):
            _, _, J, _ = flow(float(orb.z[k, 0]), float(orb.z[k, 1]), float(orb.u[k]), tau)
            E = np.zeros((2, n))
            E[:, :2] = J[:, :2]
            E += np.outer(J[:, 2], du)
            worst = max(worst, float(np.linalg.norm(E, 2)))
    assert worst <= b.gain
    assert b.gain <= 1.02 * worst
    assert b.kappa == pytest.approx(cert.kappa * b.gain * math.exp(cert.alpha * dt))


def test_transient_bound_holds_inside_the_windows_of_the_nonlinear_loop(worst_orbit):
    """From a perturbed start the nonlinear loop (the Python step) is sampled inside its windows:
    ||(x, v)(t) - orbit|| <= kappa_between e^{-alpha (t - t0)} ||dz_0|| at every sample."""
    loop, orb, cert = worst_orbit
    b = between_instants(loop, orb, cert.kappa, cert.alpha)
    flow, dt, N = WindowFlow(loop.setup.plant), loop.setup.control.dt, len(orb.t)
    rng = np.random.default_rng(2)
    for _ in range(3):
        dz0 = rng.normal(size=loop.n)
        dz0 *= 1e-6 / np.linalg.norm(dz0)
        z = orb.z[0] + dz0
        for k in range(2 * N):
            zs = orb.z[k % N]
            t = orb.t[0] + k * dt
            u = loop.command(t, z)[0]
            for tau in np.linspace(0.0, dt, 6)[1:]:
                x, v, _, _ = flow(float(z[0]), float(z[1]), u, tau)
                xs, vs, _, _ = flow(float(zs[0]), float(zs[1]), float(orb.u[k % N]), tau)
                dev = math.hypot(x - xs, v - vs)
                assert dev <= b.kappa * math.exp(-cert.alpha * (k * dt + tau)) * 1e-6 * (1 + 1e-3)
            z = loop.step(t, z)[0]


def test_position_bound_holds_for_random_error_sequences(worst_orbit, paper):
    """The linearised loop driven by random bang-bang errors of the setup's bounds for 40 periods:
    |dx| inside the windows stays below the bound at every instant; the bound is at most 2 %
    above the worst case at the window instants."""
    loop, orb, cert = worst_orbit
    d = np.array([paper.iss.eps_q, paper.iss.eps_l])
    g = discrete_peak_gain(orb.A, orb.B, d, cert.kappa, math.exp(-cert.alpha * cert.dt))
    b = between_instants(loop, orb, cert.kappa, cert.alpha, g.position_upper, g.velocity_upper, d)
    assert g.position_upper <= b.position_upper <= 1.02 * g.position_upper
    flow, dt, N = WindowFlow(loop.setup.plant), loop.setup.control.dt, len(orb.t)
    taus = np.linspace(0.0, dt, 5)
    Js = [[flow(float(orb.z[k, 0]), float(orb.z[k, 1]), float(orb.u[k]), max(tau, 1e-12))[2] for tau in taus]
          for k in range(N)]
    rng = np.random.default_rng(8)
    z, worst = np.zeros(loop.n), 0.0
    for k in range(40 * N):
        e = d * rng.choice([-1.0, 1.0], size=2)
        j = k % N
        du = orb.du[j] @ z + orb.dud[j] @ e
        for J in Js[j]:
            worst = max(worst, abs(J[0, 0] * z[0] + J[0, 1] * z[1] + J[0, 2] * du))
        z = orb.A[j] @ z + orb.B[j] @ e
    assert 0 < worst <= b.position_upper


def test_certificate_reports_the_motion_inside_the_windows(paper):
    c = certify_sampled_loop(paper, phases=2, refine=False)
    b = c.to_dict()["between_instants"]
    assert c.certified and b["kappa"] >= c.kappa and b["gain"] >= 1.0
    assert c.iss["position_upper"] <= b["position_upper"] <= 1.02 * c.iss["position_upper"]


def test_orbit_peak_inside_the_windows(worst_orbit):
    """The orbit's largest |x| at every instant: the window flow sampled on 200 instants of every
    window never exceeds it and reaches it to 1e-9 m; it is above the window instants' peak."""
    loop, orb, _ = worst_orbit
    flow, dt = WindowFlow(loop.setup.plant), loop.setup.control.dt
    sampled = max(abs(flow(float(orb.z[k, 0]), float(orb.z[k, 1]), float(orb.u[k]), tau)[0])
                  for k in range(len(orb.t)) for tau in np.linspace(1e-12, dt, 200))
    peak = orbit_position_peak(loop, orb)
    assert sampled <= peak + 1e-12 and peak - sampled < 1e-9
    assert peak > np.abs(orb.z[:, 0]).max()
