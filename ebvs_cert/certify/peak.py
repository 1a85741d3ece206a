"""The exact asymptotic peak-to-peak gain of a periodic system, and the disturbance that attains it.

From d (|d| <= 1) to ||xi|| for xi' = A(t) xi + b d: sup_t max_{||c|| = 1}
int_{-inf}^t |c^T Phi(t, s) b| ds, computed from one period plus a geometric tail; the
bang-bang disturbance d(s) = sign(c*^T Phi(t*, s) b) is simulated as a true lower bound.
:mod:`ebvs_cert.certify.iss` sets these beside Corollary 2's bound and the certified radius.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.integrate
import scipy.optimize

from .ltv import ATOL, RTOL, PeriodicSystem, floquet, transition_grid

__all__ = ["PeakToPeak", "best_direction_2d", "peak_to_peak_gain", "refine_peak", "simulate_worst_case"]


@dataclass(frozen=True)
class PeakToPeak:
    """Exact asymptotic peak-to-peak gain from d (|d| <= 1) to ||xi||.

    Attributes
    ----------
    gain : float
        The gain (inf for an unstable system).
    t_star : float
        The time in the period [s] where it is reached.
    c_star : numpy.ndarray
        The output direction that reaches it.
    periods : int
        Periods of the impulse response summed.
    seconds : float
        Time taken.
    """

    gain: float
    t_star: float
    c_star: np.ndarray
    periods: int
    seconds: float

    def to_dict(self) -> dict[str, Any]:
        """The gain as plain numbers, JSON-ready.

        Returns
        -------
        dict
            Every field, ``c_star`` as a list.
        """
        return {"gain": self.gain, "t_star": self.t_star, "c_star": np.asarray(self.c_star).tolist(),
                "periods": self.periods, "seconds": self.seconds}


def _impulse_response(phi: np.ndarray, inv: np.ndarray, b: np.ndarray, n_r: int, ti: np.ndarray,
                      tol: float = 1e-10) -> np.ndarray:
    """Samples of h_i(tau) = Phi(t_i, t_i - tau) b for tau in [0, K T), t_i = ti * T / n_r.

    ``phi`` holds Phi(j T / n_r, 0) for j = 0..2 n_r and ``inv`` its inverses.
    Returns H of shape (len(ti), K, n_r + 1, n): block k is M_i^k g_i(r), with
    blocks added until ||M_i^k|| < tol for every i.
    """
    j = np.arange(n_r + 1)
    g = np.einsum("iab,ijbc,c->ija", phi[ti + n_r], inv[ti[:, None] + n_r - j[None, :]], b)
    M = phi[ti + n_r] @ inv[ti]                                          # monodromy at t_i
    blocks = [g]
    Mk = np.broadcast_to(np.eye(phi.shape[1]), M.shape).copy()
    for _ in range(100000):
        Mk = M @ Mk
        if np.linalg.norm(Mk, 2, axis=(1, 2)).max() < tol:
            break
        blocks.append(np.einsum("ija,iba->ijb", g, Mk))
    return np.stack(blocks, axis=1)


def _directions(n: int, count: int) -> np.ndarray:
    if n == 1:
        return np.ones((1, 1))
    if n == 2:
        ang = np.arange(count) * (math.pi / count)
        return np.stack([np.cos(ang), np.sin(ang)], 1)
    d = np.random.default_rng(0).normal(size=(count * n, n))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def best_direction_2d(H: np.ndarray, w: np.ndarray) -> tuple[float, np.ndarray]:
    """max over unit c in the plane of F(c) = sum_j w_j |h_j . c|, exactly.

    With c = (cos phi, sin phi), F is pi-periodic; between consecutive zeros of the terms
    (phi where h_j . c = 0) every sign is fixed, so F = g . c with g = sum_j s_j w_j h_j, whose
    largest value on that arc is |g| if g points into it, else at an end. Crossing a zero flips
    one sign, so the g of every arc is a cumulative sum: O(R log R) for R rows.

    Parameters
    ----------
    H : numpy.ndarray
        (R, 2) rows h_j.
    w : numpy.ndarray
        (R,) weights, >= 0.

    Returns
    -------
    tuple
        The maximum and a unit c attaining it.

    Examples
    --------
    >>> val, c = best_direction_2d(np.array([[1.0, 0.0], [0.0, 1.0]]), np.array([1.0, 1.0]))
    >>> round(val, 12), bool(np.allclose(np.abs(c), 2 ** -0.5))
    (1.414213562373, True)
    """
    keep = (w > 0) & np.any(H != 0, axis=1)
    H, w = H[keep], w[keep]
    if not H.shape[0]:
        return 0.0, np.array([1.0, 0.0])
    beta = np.mod(np.arctan2(H[:, 1], H[:, 0]) + 0.5 * math.pi, math.pi)  # h_j . c = 0 at phi = beta_j
    order = np.argsort(beta, kind="stable")
    zeros = beta[order]
    start = 0.5 * (zeros[-1] - math.pi + zeros[0])             # inside the arc that wraps past 0
    u0 = np.array([math.cos(start), math.sin(start)])
    sgn = np.where(H @ u0 >= 0, 1.0, -1.0)
    g0 = (sgn * w) @ H
    flips = -2.0 * (sgn * w)[order, None] * H[order]           # the change of g at each zero
    g = g0 + np.concatenate([np.zeros((1, 2)), np.cumsum(flips, axis=0)])  # arc k: after k zeros
    lo = np.concatenate([[start], zeros])                     # arc k spans [lo_k, hi_k]
    hi = np.concatenate([zeros, [start + math.pi]])
    ang = np.arctan2(g[:, 1], g[:, 0])
    inside = np.mod(ang - lo, 2 * math.pi) <= hi - lo
    at = np.where(inside, ang, 0.0)
    val = np.where(inside, np.hypot(g[:, 0], g[:, 1]), -np.inf)
    for end in (lo, hi):                                      # the ends, where g does not point in
        v = g[:, 0] * np.cos(end) + g[:, 1] * np.sin(end)
        better = v > val
        val, at = np.where(better, v, val), np.where(better, end, at)
    k = int(np.argmax(val))
    c = np.array([math.cos(at[k]), math.sin(at[k])])
    return float(np.abs(H @ c) @ w), c


def peak_to_peak_gain(sys: PeriodicSystem, b: np.ndarray | None = None, n_r: int = 480,
                      n_t: int = 24, n_dirs: int = 24) -> PeakToPeak:
    """sup_t max_{||c||=1} int_0^inf |c^T Phi(t, t - tau) b| dtau by trapezoid quadrature.

    Each period of tau is a block M_t^k g_t(r); blocks are added until
    ||M_t^k|| < 1e-10. A coarse pass (``n_t`` times, ``n_dirs`` directions,
    n_r / 4 points per period) locates the worst (t, c); a fine pass with
    ``n_r`` points per period refines t over the neighbouring coarse cell and c
    by a local search (exact in the plane, :func:`best_direction_2d`; Nelder-Mead above).

    Parameters
    ----------
    sys : PeriodicSystem
        The error dynamics.
    b : numpy.ndarray, optional
        Disturbance direction; the system's B by default.
    n_r : int
        Quadrature points per period (fine pass).
    n_t : int
        Times in the period of the coarse pass.
    n_dirs : int
        Output directions of the coarse pass.

    Returns
    -------
    PeakToPeak
        The gain, where it is reached, and the number of periods summed.
    """
    t0 = time.perf_counter()
    if not floquet(sys).stable:
        return PeakToPeak(math.inf, 0.0, np.zeros(sys.n), 0, time.perf_counter() - t0)
    b = sys.B[:, 0] if b is None else np.asarray(b, dtype=float)
    T, n = sys.period, sys.n
    phi = transition_grid(sys, np.arange(2 * n_r + 1) * (T / n_r))
    inv = np.linalg.inv(phi)

    def weights(m: int) -> np.ndarray:
        w = np.full(m + 1, T / m)
        w[0] = w[-1] = T / (2 * m)
        return w

    # coarse pass on every 4th sample
    nc = n_r // 4
    phic, invc = phi[::4], inv[::4]
    stride = max(1, nc // n_t)
    ti = np.arange(0, nc, stride)
    H = _impulse_response(phic, invc, b, nc, ti)
    dirs = _directions(n, n_dirs)
    F = np.abs(H @ dirs.T)                                              # (n_t, K, nc+1, dirs)
    F = np.einsum("ikjd,j->id", F, weights(nc))
    i, d = np.unravel_index(int(np.argmax(F)), F.shape)
    # fine pass around the coarse optimum
    centre = 4 * ti[i]
    fine_ti = np.unique((centre + np.arange(-4 * stride, 4 * stride + 1, max(1, stride))) % n_r)
    Hf = _impulse_response(phi, inv, b, n_r, fine_ti)
    wf = weights(n_r)
    best: tuple[float, float, np.ndarray] = (-1.0, 0.0, dirs[d])
    for k, tk in enumerate(fine_ti):
        Hk = Hf[k].reshape(-1, n)
        wk = np.tile(wf, Hf.shape[1])

        def negF(c: np.ndarray, Hk: np.ndarray = Hk, wk: np.ndarray = wk) -> float:
            return -float((np.abs(Hk @ (c / np.linalg.norm(c))) * wk).sum())

        c0 = best[2] if best[0] > 0 else dirs[d]
        if n == 1:
            val, c = -negF(np.ones(1)), np.ones(1)
        elif n == 2:
            val, c = best_direction_2d(Hk, wk)
        else:
            res = scipy.optimize.minimize(negF, c0, method="Nelder-Mead",
                                          options={"xatol": 1e-9, "fatol": 1e-13, "maxiter": 200})
            val, c = -float(res.fun), res.x / np.linalg.norm(res.x)
        if val > best[0]:
            best = (val, tk * T / n_r, c)
    return PeakToPeak(best[0], float(best[1]), best[2], Hf.shape[1], time.perf_counter() - t0)


#: Gauss-Legendre nodes per smooth piece of the bang-bang integral.
GAUSS_NODES = 16
#: Newton steps of each switching time (from the sampling grid's secant).
NEWTON_STEPS = 5


class _Adjoint:
    """Phi(t_end, s) over the last period before t_end (one adjoint solve, dense output), and
    the bang-bang state of any output direction from it (periodicity gives the earlier periods)."""

    def __init__(self, sys: PeriodicSystem, t_end: float, b: np.ndarray, n_grid: int) -> None:
        n, T = sys.n, sys.period
        self.sys, self.b, self.n, self.T = sys, b, n, T
        self.t0, self.t1 = t_end - T, t_end

        def adj(s: float, y: np.ndarray) -> np.ndarray:
            return (-sys.A(s).T @ y.reshape(n, n)).ravel()

        self.sol = scipy.integrate.solve_ivp(adj, (t_end, t_end - T), np.eye(n).ravel(), method="DOP853",
                                             rtol=RTOL, atol=ATOL, dense_output=True)
        self.M = self.sol.sol(self.t0).reshape(n, n).T  # Phi(t_end, t_end - T)
        self.s_grid = np.linspace(self.t0, self.t1, n_grid + 1)
        self.G_grid = self.G(self.s_grid)

    def G(self, s: np.ndarray) -> np.ndarray:
        """Phi(t_end, s) b, shape (len(s), n)."""
        L = self.sol.sol(s).reshape(self.n, self.n, -1)  # L(s) = Phi(t_end, s)^T
        return np.einsum("abk,a->kb", L, self.b)

    def dG(self, s: np.ndarray) -> np.ndarray:
        """d/ds Phi(t_end, s) b = -Phi(t_end, s) A(s) b, shape (len(s), n)."""
        L = self.sol.sol(s).reshape(self.n, self.n, -1)
        Ab = np.einsum("kab,b->ka", self.sys.A_grid(s), self.b)
        return -np.einsum("abk,ka->kb", L, Ab)

    def state(self, c: np.ndarray, periods: int) -> np.ndarray:
        """xi(t_end) from rest, ``periods`` periods of d(s) = sign(c^T Phi(t_end, s) b).

        All periods at once: period k (counted back from t_end) sees the direction
        c_k = (M^k)^T c; its switching times are the sign changes of c_k^T G on the grid,
        refined by Newton steps (kept inside their grid cell), and each smooth piece is
        integrated by Gauss-Legendre.
        """
        n, T = self.n, self.T
        Ms = [np.eye(n)]
        for _ in range(periods - 1):
            Ms.append(Ms[-1] @ self.M)
        Mk = np.stack(Ms)                                   # (K, n, n)
        C = np.einsum("kab,a->kb", Mk, c)                   # c_k = (M^k)^T c
        sig = self.G_grid @ C.T                             # (grid, K)
        cell, k_of = np.nonzero(np.diff(np.sign(sig), axis=0) != 0)
        lo, hi = self.s_grid[cell], self.s_grid[cell + 1]
        f_lo, f_hi = sig[cell, k_of], sig[cell + 1, k_of]
        r = lo + (hi - lo) * f_lo / (f_lo - f_hi)
        for _ in range(NEWTON_STEPS):
            if not r.size:
                break
            f = np.einsum("ka,ka->k", self.G(r), C[k_of])
            df = np.einsum("ka,ka->k", self.dG(r), C[k_of])
            step = np.where(df != 0, f / np.where(df != 0, df, 1.0), 0.0)
            r = np.clip(r - step, lo, hi)
        xg, wg = np.polynomial.legendre.leggauss(GAUSS_NODES)
        nodes, weights, owner = [], [], []
        for k in range(periods):
            cuts = np.concatenate([[self.t0], np.sort(r[k_of == k]), [self.t1]])
            m = np.maximum(1, np.ceil(np.diff(cuts) / (T / 16)).astype(int))
            edges = np.concatenate([np.linspace(a_, b_, j + 1)[:-1] for a_, b_, j in zip(cuts[:-1], cuts[1:], m)]
                                   + [[self.t1]])
            e0, e1 = edges[:-1], edges[1:]
            keep = e1 > e0
            e0, e1 = e0[keep], e1[keep]
            nodes.append((0.5 * (e0 + e1)[:, None] + 0.5 * (e1 - e0)[:, None] * xg).ravel())
            weights.append((0.5 * (e1 - e0)[:, None] * wg).ravel())
            owner.append(np.full(e0.size, k))
        piece_k = np.concatenate(owner)
        nd = np.concatenate(nodes)
        w = np.concatenate(weights)
        Gn = self.G(nd).reshape(-1, GAUSS_NODES, n)         # (pieces, nodes, n)
        mid = Gn[:, GAUSS_NODES // 2 - 1] + Gn[:, GAUSS_NODES // 2]  # inside each smooth piece
        sgn = np.sign(np.einsum("pa,pa->p", mid, C[piece_k]))
        sgn[sgn == 0] = 1.0
        part = np.einsum("p,pj,pjn->pn", sgn, w.reshape(-1, GAUSS_NODES), Gn)
        per_k = np.zeros((periods, n))
        np.add.at(per_k, piece_k, part)
        return np.einsum("kab,kb->a", Mk, per_k)


def _bang_bang_state(sys: PeriodicSystem, t_star: float, c: np.ndarray, b: np.ndarray, periods: int,
                     n_grid: int) -> np.ndarray:
    """xi(t_end) from rest under d(s) = sign(c^T Phi(t_end, s) b) over ``periods`` periods ending
    at t_end = t_star + periods T: c^T xi(t_end) = int |c^T Phi(t_end, s) b| ds over the horizon.

    One adjoint solve over the last period gives Phi(t_end, s) (dense output, rtol 1e-11); the
    earlier periods follow by periodicity, Phi(t_end, s - k T) = M^k Phi(t_end, s) with
    M = Phi(t_end, t_end - T). On each period the switching times are the roots of
    c^T M^k Phi(t_end, s) b (sampled, bisected) and the integral is Gauss-Legendre on each
    smooth piece (split to at most T / 16).
    """
    return _Adjoint(sys, t_star + periods * sys.period, b, n_grid).state(c, periods)


def simulate_worst_case(sys: PeriodicSystem, pp: PeakToPeak, b: np.ndarray | None = None,
                        periods: int | None = None, n_grid: int = 2000) -> float:
    """||xi(t*)|| under the bang-bang d(s) = sign(c*^T Phi(t*, s) b), from rest.

    An admissible disturbance (|d| <= 1), so the value is a true lower bound on
    the asymptotic peak-to-peak gain, up to integration error (rtol 1e-11).

    Parameters
    ----------
    sys : PeriodicSystem
        The error dynamics.
    pp : PeakToPeak
        Where the gain is reached (t*, c*).
    b : numpy.ndarray, optional
        Disturbance direction; the system's B by default.
    periods : int, optional
        Periods to simulate (those of ``pp`` by default).
    n_grid : int
        Points per period where the switching function is sampled.

    Returns
    -------
    float
        ||xi(t*)|| after the simulated periods.
    """
    b = sys.B[:, 0] if b is None else np.asarray(b, dtype=float)
    periods = periods or max(pp.periods, 1)
    return float(np.linalg.norm(_bang_bang_state(sys, pp.t_star, pp.c_star, b, periods, n_grid)))


def refine_peak(sys: PeriodicSystem, pp: PeakToPeak, b: np.ndarray | None = None, n_grid: int = 500,
                steps: int = 4, tol: float = 1e-9) -> PeakToPeak:
    """The peak-to-peak gain from the quadrature's optimum, evaluated exactly and refined.

    For a fixed t, max_c int |c^T Phi(t, s) b| ds is the largest ||xi(t)|| over admissible
    disturbances; the bang-bang input of a direction c gives xi, and c <- xi / ||xi|| never
    decreases it (the alignment step), so it is iterated to a fixed point, where the value
    equals ||xi(t)||: an attained worst case. t is refined by a golden-section search over the
    quadrature's cell around t*. Each value is integrated between the exact switching times
    (rtol 1e-11), not by quadrature of |.|, so the result is never below the simulated worst case.

    Parameters
    ----------
    sys : PeriodicSystem
        The error dynamics.
    pp : PeakToPeak
        The quadrature's optimum (:func:`peak_to_peak_gain`).
    b : numpy.ndarray, optional
        Disturbance direction; the system's B by default.
    n_grid : int
        Points per period where the switching function is sampled.
    steps : int
        Alignment and golden-section steps.
    tol : float
        The alignment stops when the direction moves less than this.

    Returns
    -------
    PeakToPeak
        ``gain`` = the refined attained value, at the refined (t*, c*).
    """
    if not math.isfinite(pp.gain):
        return pp
    t0 = time.perf_counter()
    b = sys.B[:, 0] if b is None else np.asarray(b, dtype=float)
    periods = max(pp.periods, 1)

    def aligned(t: float, c: np.ndarray) -> tuple[float, np.ndarray]:
        val = -1.0
        adj = _Adjoint(sys, t + periods * sys.period, b, n_grid)
        for _ in range(steps):
            x = adj.state(c, periods)
            val, c_new = float(np.linalg.norm(x)), x / max(float(np.linalg.norm(x)), 1e-300)
            if np.linalg.norm(c_new - c) < tol:
                break
            c = c_new
        return val, c

    best_val, best_c = aligned(pp.t_star, np.asarray(pp.c_star, dtype=float))
    best_t = pp.t_star
    h = sys.period / 96
    g = (math.sqrt(5.0) - 1.0) / 2.0
    lo, hi = best_t - h, best_t + h
    for _ in range(steps):
        m1, m2 = hi - g * (hi - lo), lo + g * (hi - lo)
        v1, c1 = aligned(m1, best_c)
        v2, c2 = aligned(m2, best_c)
        for v, t, c in ((v1, m1, c1), (v2, m2, c2)):
            if v > best_val:
                best_val, best_t, best_c = v, t, c
        if v1 >= v2:
            hi = m2
        else:
            lo = m1
    return PeakToPeak(best_val, float(best_t % sys.period), best_c, periods,
                      pp.seconds + time.perf_counter() - t0)
