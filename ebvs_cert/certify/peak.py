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

__all__ = ["PeakToPeak", "peak_to_peak_gain", "simulate_worst_case"]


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


def peak_to_peak_gain(sys: PeriodicSystem, b: np.ndarray | None = None, n_r: int = 480,
                      n_t: int = 24, n_dirs: int = 24) -> PeakToPeak:
    """sup_t max_{||c||=1} int_0^inf |c^T Phi(t, t - tau) b| dtau by trapezoid quadrature.

    Each period of tau is a block M_t^k g_t(r); blocks are added until
    ||M_t^k|| < 1e-10. A coarse pass (``n_t`` times, ``n_dirs`` directions,
    n_r / 4 points per period) locates the worst (t, c); a fine pass with
    ``n_r`` points per period refines t over the neighbouring coarse cell and c
    by a local search.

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
        else:
            res = scipy.optimize.minimize(negF, c0, method="Nelder-Mead",
                                          options={"xatol": 1e-9, "fatol": 1e-13, "maxiter": 200})
            val, c = -float(res.fun), res.x / np.linalg.norm(res.x)
        if val > best[0]:
            best = (val, tk * T / n_r, c)
    return PeakToPeak(best[0], float(best[1]), best[2], Hf.shape[1], time.perf_counter() - t0)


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
    T = sys.period
    periods = periods or max(pp.periods, 1)
    t_end = pp.t_star + periods * T
    t_start = pp.t_star
    # switching function sigma(s) = c^T Phi(t_end, s) b via the adjoint: lambda' = -A^T lambda
    n = sys.n
    s_grid = np.linspace(t_start, t_end, periods * n_grid + 1)

    def adj(s: float, lam: np.ndarray) -> np.ndarray:
        return -sys.A(s).T @ lam

    sol = scipy.integrate.solve_ivp(adj, (t_end, t_start), pp.c_star, method="DOP853",
                                    rtol=RTOL, atol=ATOL, dense_output=True)
    lam = sol.sol(s_grid)  # lambda(s) = Phi(t_end, s)^T c
    sigma = b @ lam
    sign = np.sign(sigma)
    # switching times by root refinement between sign changes
    idx = np.nonzero(np.diff(sign) != 0)[0]
    switches = []
    for k in idx:
        a_, b_ = s_grid[k], s_grid[k + 1]
        try:
            switches.append(scipy.optimize.brentq(lambda s: b @ sol.sol(s), a_, b_, xtol=1e-13))
        except ValueError:
            switches.append(0.5 * (a_ + b_))
    cuts = [t_start, *switches, t_end]
    x = np.zeros(n)
    for a_, b_ in zip(cuts[:-1], cuts[1:]):
        mid = 0.5 * (a_ + b_)
        d = float(np.sign(b @ sol.sol(mid))) or 1.0
        r = scipy.integrate.solve_ivp(lambda s, y, d=d: sys.A(s) @ y + b * d, (a_, b_), x,
                                      method="DOP853", rtol=RTOL, atol=ATOL)
        x = r.y[:, -1]
    return float(np.linalg.norm(x))
