"""The compiled sampled loop, the worst-case sums and the quantisation input, each against a
second route: the readable Python step, the symbolic law, scipy, brute-force sums and direct
simulation."""

import dataclasses
import math

import numpy as np
import pytest
import scipy.linalg
import sympy as sp

from ebvs_cert.certify.discrete import solve_stein
from ebvs_cert.certify.loop_models import (
    TAIL_TOL,
    _with_quantisation,
    certify_sampled_loop,
    discrete_peak_gain,
)
from ebvs_cert.certify.sampled import SampledLoop
from ebvs_cert.certify.sampled_kernel import law_and_gradient
from ebvs_cert.exceptions import ConfigError
from ebvs_cert.model.control_law import SYM, T, law_expression
from ebvs_cert.model.loop import law_and_gradient as law_formula

#: The compiled period map agrees with the Python step to this (relative to the entry sizes).
KERNEL_RTOL = 1e-9


@pytest.mark.parametrize("switch", ["reference", "v_hat"])
@pytest.mark.parametrize("m", [1, 3, 5])
@pytest.mark.parametrize("law_error", [0.0, 0.1])
def test_compiled_period_map_is_the_python_step(paper, switch, m, law_error):
    """The compiled map against the Python step; with law_error the law is built on constants 10 %
    off the plant's (a plant-parameter error: the car follows the plant, law (8) its model)."""
    law_plant = None
    if law_error:
        pl = paper.plant
        law_plant = dataclasses.replace(pl, p1_fwd=pl.p1_fwd * (1 + law_error), p2_bwd=pl.p2_bwd * (1 - law_error),
                                        p3_fwd=pl.p3_fwd * (1 + law_error), beta=pl.beta * 2)
    loop = SampledLoop(paper.replace(control={"switch": switch}), median=m, law_plant=law_plant)
    phase = 0.0013
    z0 = loop.initial_state(phase)
    zN, zs, As, Bs, us, notes, sel, dus, duds = loop._period_map(phase, z0)
    z, dt = z0.copy(), paper.control.dt
    ref_notes = []
    for k in range(loop.steps):
        assert np.allclose(zs[k], z, rtol=KERNEL_RTOL, atol=1e-15)
        _, du, dud, _ = loop.command(phase + k * dt, z)
        assert np.allclose(dus[k], du, rtol=KERNEL_RTOL, atol=KERNEL_RTOL * max(1.0, float(np.max(np.abs(du)))))
        assert np.allclose(duds[k], dud, rtol=KERNEL_RTOL, atol=1e-15)
        z, A, B, u, nt = loop.step(phase + k * dt, z)
        scale = max(1.0, float(np.max(np.abs(A))))
        assert np.max(np.abs(As[k] - A)) <= KERNEL_RTOL * scale, k
        assert np.allclose(Bs[k], B, rtol=KERNEL_RTOL, atol=KERNEL_RTOL * scale)
        assert us[k] == pytest.approx(u, rel=1e-12)
        ref_notes += nt
    assert np.allclose(zN, z, rtol=KERNEL_RTOL, atol=1e-15)
    assert notes == ref_notes


@pytest.mark.parametrize("law", [law_and_gradient, law_formula], ids=["compiled", "python"])
def test_compiled_law_is_the_symbolic_law(law):
    """The compiled kernel's law and the Python step's (the same function) against sympy."""
    s = SYM
    args = (T, s.xv_hat, s.v_hat, s.p1, s.p2, s.p3, s.a, s.omega, s.K)
    u = law_expression(s)
    f = sp.lambdify(args, [u] + [sp.diff(u, v) for v in (s.xv_hat, s.v_hat, s.p1, s.p2, s.p3)], "math")
    rng = np.random.default_rng(4)
    for _ in range(50):
        vals = rng.uniform([0, -0.1, -1, 1, 2, 0.5, 0.1, 1, 0.5], [2, 0.1, 1, 5, 8, 3, 0.3, 6, 3])
        assert np.allclose(law(*vals), f(*vals), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("n", [2, 5, 8])
def test_stein_solver_matches_scipy(n):
    rng = np.random.default_rng(n)
    a = rng.normal(size=(n, n))
    a /= 1.1 * np.max(np.abs(np.linalg.eigvals(a)))
    q = rng.normal(size=(n, n))
    q = q @ q.T
    x = solve_stein(a, q)
    assert np.allclose(x, scipy.linalg.solve_discrete_lyapunov(a, q), rtol=1e-9, atol=1e-12)
    assert np.allclose(a @ x @ a.T - x + q, 0.0, atol=1e-9 * np.abs(x).max())


def _random_periodic(rng, N, n, p):
    A = rng.normal(size=(N, n, n)) * 0.5
    M = np.eye(n)
    for k in range(N):
        M = A[k] @ M
    rho = np.max(np.abs(np.linalg.eigvals(M)))
    A *= (0.9 / rho) ** (1.0 / N)  # a slowly decaying periodic system
    return A, rng.normal(size=(N, n, p))


def _brute_sums(A, B, d, C, steps):
    """sum_s |c^T Phi(k, k - s) B_{k-s-1}| d over a long past, step by step (no lifting): every
    step k of the period and every row c at once, one step of the past at a time."""
    N = A.shape[0]
    ks = np.arange(N)
    W = np.repeat(C[None, :, :], N, axis=0).astype(float)  # (N, rows, n): c^T Phi(k, k - s)
    out = np.zeros((N, C.shape[0]))
    for s in range(steps):
        j = (ks - 1 - s) % N
        out += np.abs(W @ B[j]) @ d
        W = W @ A[j]
    return out


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_peak_gain_brackets_the_brute_force_sum(seed):
    rng = np.random.default_rng(seed)
    A, B = _random_periodic(rng, 7, 3, 2)
    d = np.array([0.3, 1.2])
    g = discrete_peak_gain(A, B, d, kappa=math.inf, r=0.99)
    brute = _brute_sums(A, B, d, np.array([[1.0, 0.0, 0.0]]), 7 * 800)
    exact = float(brute.max())
    assert g.position_lower <= exact * (1 + 1e-12)
    assert exact <= g.position_upper * (1 + 1e-12)
    assert g.position_lower >= exact * (1 - 2 * TAIL_TOL)
    angles = np.pi * np.arange(8) / 8
    C = np.column_stack([np.cos(angles), np.sin(angles), np.zeros(8)])
    st = float(_brute_sums(A, B, d, C, 7 * 800).max())
    assert g.state_lower <= st * (1 + 1e-12) and st <= g.state_upper


def test_peak_gain_is_attained_by_bang_bang_inputs():
    """The lower bound is a real trajectory: the sign pattern of the worst sum, simulated."""
    rng = np.random.default_rng(7)
    A, B = _random_periodic(rng, 5, 2, 2)
    d = np.array([1.0, 0.5])
    g = discrete_peak_gain(A, B, d, kappa=math.inf, r=0.99)
    N, horizon = 5, 5 * 600
    best = 0.0
    for k in range(N):  # drive with the signs that maximise x at step k + horizon
        z = np.zeros(2)
        w = np.array([1.0, 0.0])
        signs = []
        for s in range(horizon):
            j = (k - 1 - s) % N
            signs.append(np.sign(w @ B[j]) * d)
            w = w @ A[j]
        for s in range(horizon - 1, -1, -1):
            j = (k - 1 - s) % N
            z = A[j] @ z + B[j] @ signs[s]
        best = max(best, abs(z[0]))
    assert best == pytest.approx(g.position_lower, rel=2 * TAIL_TOL)


def test_quantisation_input_is_the_differenced_residual(paper):
    """Simulating the augmented system equals feeding theta + c (R_{k-i-1} - R_{k-i}) directly."""
    orb = SampledLoop(paper).analyse(0.0021)
    cq, cl = 4e-5, 7e-4
    A2, B2 = _with_quantisation(orb.A, orb.B, orb.selected, cq, cl)
    N, n = orb.A.shape[0], orb.A.shape[1]
    rng = np.random.default_rng(3)
    K = 2 * N
    th = rng.uniform(-1, 1, (K, 2)) * [0.004, 0.01]
    R = rng.uniform(-1600, 1600, (K, 2))
    Rpad = np.vstack([np.zeros((n, 2)), R])  # R_{k} = 0 before the start
    z, s = np.zeros(n), np.zeros(A2.shape[1])
    for k in range(K):
        j = k % N
        iq, il = orb.selected[j]
        kk = k + n  # index of R_k in Rpad
        e = th[k] + np.array([cq * (Rpad[kk - iq - 1, 0] - Rpad[kk - iq, 0]),
                              cl * (Rpad[kk - il - 1, 1] - Rpad[kk - il, 1])])
        z = orb.A[j] @ z + orb.B[j] @ e
        s = A2[j] @ s + B2[j] @ np.array([th[k, 0], th[k, 1], R[k, 0], R[k, 1]])
        assert np.allclose(s[:n], z, rtol=1e-10, atol=1e-14)


def test_theorem1_radius_of_the_default_loop(paper):
    c = certify_sampled_loop(paper, phases=2, refine=False, error_bound="theorem1")
    iss = c.iss
    assert c.certified and iss["error_bound"]["source"] == "theorem1+quantisation"
    eb = iss["error_bound"]
    assert eb["counts_q"] == paper.kernel_q.nu * paper.kernel_q.nv
    assert 0 < eb["eps_q"] and 0 < eb["eps_l"]
    assert 0 < iss["position_lower"] <= iss["position_upper"] <= 1.01 * iss["position_lower"]
    assert iss["position_upper"] < paper.orbit.a  # a radius that says something


def test_unknown_error_bound_refused(paper):
    with pytest.raises(ConfigError, match="error_bound"):
        certify_sampled_loop(paper, error_bound="measured")


def test_window_not_dividing_the_period_is_not_certified(paper):
    """dt = 4.7 ms does not divide T = 1.5 s: a clear status, exit 1 from the CLI, no certificate."""
    c = certify_sampled_loop(paper.replace(control={"dt": 0.0047}))
    assert not c.certified and c.certified_rate is None
    assert "does not divide the orbit's period" in c.status and "choose dt" in c.status


def test_worst_phase_found_against_a_dense_sweep(paper):
    """The reported exact rate (8 phases + golden section) is the minimum over 200 phases."""
    loop = SampledLoop(paper)
    dt = paper.control.dt
    dense = min(loop.analyse(p).rate for p in np.linspace(0.0, dt, 200, endpoint=False))
    c = certify_sampled_loop(paper, iss=False)
    assert c.floquet_rate <= dense * (1 + 1e-6)
    assert c.floquet_rate == pytest.approx(dense, rel=1e-4)


@pytest.mark.parametrize("dt, on_switch", [(0.005, True), (0.004, False)])
def test_running_phase_is_the_grid_phase_zero(paper, dt, on_switch):
    """The phase the simulator and the runtime run (their law's clock is the window grid) is
    reported with its own rate, and whether its window instants fall on cos(omega t) = 0."""
    c = certify_sampled_loop(paper.replace(control={"dt": dt}), phases=2, refine=False, iss=False)
    run = c.running_phase
    at_zero = next(case for case in c.cases if case["phase"] == 0.0)
    assert run["phase"] == 0.0 and run["rate"] == at_zero["rate"] >= c.floquet_rate
    assert run["window_on_switch"] is on_switch
    assert run["certified_rate"] is not None and run["certified_rate"] <= run["rate"]
    assert c.to_dict()["running_phase"] == run


def test_a_phase_without_an_orbit_is_not_certified_not_an_error(paper):
    """A slow orbit sticks at its reversals for longer than a 2 ms window: at some phase of the
    grid a window starts at zero velocity, which the model does not cover. The certificate says
    so (certified False, the reason in the status), it does not raise."""
    s = paper.replace(orbit={"a": 0.21, "omega": 2.9637666543299934}, control={"K": 1.4142, "dt": 0.002})
    c = certify_sampled_loop(s, phases=8, iss=False)
    assert not c.certified and c.certified_rate is None
    assert c.status.startswith("not certified") and "zero velocity" in c.status
    assert c.covers.startswith("nothing")
