"""ISS radius of the orbit under bounded estimation error, three ways side by side.

The estimation error enters the error dynamics as an acceleration disturbance
xi' = A(t) xi + b d, b = [0, 1]^T, |d| <= d_max = K (h_max eps_l + v_max eps_q
+ eps_q eps_l) (Corollary 2). Per unit of d_max:

* ``paper``: kappa / alpha (Corollary 2's constant-P route);
* ``certified``: an invariant ellipsoid with periodic P(t),
  [[A^T P + P A + Pdot + beta P, P b], [b^T P, -beta]] <= 0 for every t, gives
  limsup ||xi|| <= 1 / sqrt(min_t lambda_min(P(t))) (proved by Gram matrices and
  verified on a grid, like :mod:`ebvs_cert.lyapunov`);
* ``gamma_pp``: the exact asymptotic peak-to-peak gain
  sup_t max_{||c|| = 1} int_{-inf}^t |c^T Phi(t, s) b| ds from one period plus a
  geometric tail, with the bang-bang disturbance that attains it simulated as a
  true lower bound (``worst_case_lower``).

A certified radius below the simulated worst case would be a bug; it raises
:class:`~ebvs_cert.exceptions.CertificationError`.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from typing import Any

import cvxpy as cp
import numpy as np
import scipy.integrate
import scipy.optimize

from ..exceptions import CertificationError
from .ltv import ATOL, RTOL, PeriodicSystem, floquet, transition_grid
from .lyapunov import _require_trig, solve_status
from .trigsdp import TrigPoly, gram_constraint, gram_lower_bound

__all__ = [
    "EllipsoidCertificate",
    "PeakToPeak",
    "IssResult",
    "invariant_ellipsoid",
    "peak_to_peak_gain",
    "simulate_worst_case",
    "iss_radius",
]

ELLIPSOID_MARGIN = 1e-6


@dataclass(frozen=True)
class EllipsoidCertificate:
    """Periodic invariant ellipsoid {xi : xi^T P(t) xi <= 1} per unit disturbance."""

    certified: bool
    radius_per_unit: float | None
    beta: float | None
    degree: int
    p_min: float | None
    margin_grid: float | None
    margin_gram: float | None
    solver_status: str
    seconds: float
    status: str

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


class _EllipsoidProblem:
    def __init__(self, sys: PeriodicSystem, degree: int, b: np.ndarray) -> None:
        n = sys.n
        self.sys, self.degree, self.n = sys, degree, n
        self.A = TrigPoly.from_trig_matrix(_require_trig(sys))
        self.w = 2 * math.pi / sys.period
        self.b = b.reshape(n, 1)
        self.beta = cp.Parameter(nonneg=True, name="beta")
        self.Pvars = {i: cp.Variable((n, n), symmetric=True) for i in range(2 * degree + 1)}
        self.p = cp.Variable(name="p")
        P = TrigPoly(dict(self.Pvars), (n, n))
        blocks = self._blocks(P, self.beta)
        self.X1, c1, self.m1 = gram_constraint(blocks, n + 1)
        self.X2, c2, self.m2 = gram_constraint(P.add_constant(-self.p * np.eye(n)), n)
        self.problem = cp.Problem(cp.Maximize(self.p), c1 + c2 + [self.p >= 0])

    def _blocks(self, P: TrigPoly, beta, margin: float = ELLIPSOID_MARGIN) -> TrigPoly:
        """-[[A^T P + P A + w P' + beta P, P b], [b^T P, -beta]] - margin I."""
        n = self.n
        TL = -(self.A.T() @ P + P @ self.A + P.derivative().scale(self.w) + P.scale(beta))
        TR = -(P @ TrigPoly({0: self.b}, (n, 1)))
        keys = set(TL.coeffs) | set(TR.coeffs) | {0}
        numeric = all(isinstance(v, np.ndarray) for v in list(TL.coeffs.values()) + list(TR.coeffs.values()))
        coeffs = {}
        for q in keys:
            tl = TL.coeffs.get(q, np.zeros((n, n)))
            tr = TR.coeffs.get(q, np.zeros((n, 1)))
            br = np.zeros((1, 1))
            if q == 0:
                br = beta * np.ones((1, 1)) if numeric else cp.reshape(beta, (1, 1), order="C")
                tl = tl - margin * np.eye(n)
                br = br - margin * np.ones((1, 1))
            if numeric:
                coeffs[q] = np.block([[tl, tr], [tr.T, br]])
            else:
                coeffs[q] = cp.bmat([[tl, tr], [tr.T, br]])
        return TrigPoly(coeffs, (n + 1, n + 1))

    def solve(self, beta: float) -> EllipsoidCertificate:
        t0 = time.perf_counter()
        self.beta.value = float(beta)
        status = solve_status(self.problem)
        if status != cp.OPTIMAL or self.p.value is None or self.p.value <= 0:
            return EllipsoidCertificate(False, None, float(beta), self.degree, None, None, None, status,
                                        time.perf_counter() - t0,
                                        f"no invariant ellipsoid at beta = {beta:.4g} ({status})")
        P = TrigPoly({i: v.value for i, v in self.Pvars.items()}, (self.n, self.n)).value()
        p = float(self.p.value)
        M = self._blocks(P, float(beta), margin=0.0)
        lb_dec = gram_lower_bound(M.add_constant(-ELLIPSOID_MARGIN * np.eye(self.n + 1)),
                                  self.X1.value, self.m1, self.n + 1) + ELLIPSOID_MARGIN
        lb_low = gram_lower_bound(P.add_constant(-p * np.eye(self.n)), self.X2.value, self.m2, self.n)
        p_min = p + min(lb_low, 0.0)
        # grid check with A(t) from the system itself
        th = np.arange(2048) * (2 * math.pi / 2048)
        Pg = P.to_trig_matrix()(th)
        dPg = P.derivative().to_trig_matrix()(th) * self.w
        Ag = np.stack([self.sys.A(x / self.w) for x in th])
        TL = -(np.transpose(Ag, (0, 2, 1)) @ Pg + Pg @ Ag + dPg + beta * Pg)
        TR = -(Pg @ self.b)
        BR = np.full((len(th), 1, 1), float(beta))
        G = np.concatenate([np.concatenate([TL, TR], 2),
                            np.concatenate([np.transpose(TR, (0, 2, 1)), BR], 2)], 1)
        margin_grid = float(np.linalg.eigvalsh(0.5 * (G + np.transpose(G, (0, 2, 1))))[:, 0].min())
        grid_pmin = float(np.linalg.eigvalsh(Pg)[:, 0].min())
        p_min = min(p_min, grid_pmin)
        ok = margin_grid >= 0 and lb_dec > 0 and p_min > 0
        sec = time.perf_counter() - t0
        if not ok:
            return EllipsoidCertificate(False, None, float(beta), self.degree, p_min, margin_grid, lb_dec,
                                        status, sec, "invariant ellipsoid failed verification")
        r = 1.0 / math.sqrt(p_min)
        return EllipsoidCertificate(True, r, float(beta), self.degree, p_min, margin_grid, lb_dec, status,
                                    sec, f"certified: invariant ellipsoid, radius {r:.6g} per unit "
                                         f"disturbance (beta = {beta:.4g}, degree {self.degree})")


def invariant_ellipsoid(sys: PeriodicSystem, degree: int = 4, b: np.ndarray | None = None,
                        beta_range: tuple[float, float] | None = None, iters: int = 10
                        ) -> EllipsoidCertificate:
    """Smallest certified invariant-ellipsoid radius, golden-section search over beta.

    beta ranges over (0, 2 alpha_star) by default: a larger beta cannot be met.
    """
    b = sys.B[:, 0] if b is None else np.asarray(b, dtype=float)
    fl = floquet(sys)
    if not fl.stable:
        return EllipsoidCertificate(False, None, None, degree, None, None, None, "skipped", 0.0,
                                    f"not certified: {fl.status}")
    prob = _EllipsoidProblem(sys, degree, b)
    lo, hi = beta_range or (0.02 * fl.rate, 1.98 * fl.rate)
    cache: dict[float, EllipsoidCertificate] = {}

    def radius(beta: float) -> float:
        if beta not in cache:
            cache[beta] = prob.solve(beta)
        c = cache[beta]
        return c.radius_per_unit if c.certified else math.inf

    g = (math.sqrt(5) - 1) / 2
    a, d = lo, hi
    x1, x2 = d - g * (d - a), a + g * (d - a)
    for _ in range(iters):
        if radius(x1) <= radius(x2):
            d = x2
            x2 = x1
            x1 = d - g * (d - a)
        else:
            a = x1
            x1 = x2
            x2 = a + g * (d - a)
    certs = [c for c in cache.values() if c.certified]
    if not certs:
        first = next(iter(cache.values()))
        return dataclasses.replace(first, status=(
            f"no certified invariant ellipsoid for beta in [{lo:.4g}, {hi:.4g}] at degree {degree} "
            f"({len(cache)} solves, last status {first.solver_status}); raise the degree"))
    return min(certs, key=lambda c: c.radius_per_unit)


@dataclass(frozen=True)
class PeakToPeak:
    """Exact asymptotic peak-to-peak gain from d (|d| <= 1) to ||xi||."""

    gain: float
    t_star: float
    c_star: np.ndarray
    periods: int
    seconds: float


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
    best = (-1.0, 0.0, dirs[d])
    for k, tk in enumerate(fine_ti):
        Hk = Hf[k].reshape(-1, n)
        wk = np.tile(wf, Hf.shape[1])

        def negF(c, Hk=Hk, wk=wk):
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
    """
    b = sys.B[:, 0] if b is None else np.asarray(b, dtype=float)
    T = sys.period
    periods = periods or max(pp.periods, 1)
    t_end = pp.t_star + periods * T
    t_start = pp.t_star
    # switching function sigma(s) = c^T Phi(t_end, s) b via the adjoint: lambda' = -A^T lambda
    n = sys.n
    s_grid = np.linspace(t_start, t_end, periods * n_grid + 1)

    def adj(s, lam):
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


@dataclass(frozen=True)
class IssResult:
    """The three ISS radii in the units of Corollary 2 (per unit: divide by d_max)."""

    disturbance_bound: float
    paper_bound: float | None
    certified_radius: float | None
    gamma_pp: float
    worst_case_lower: float
    ellipsoid: EllipsoidCertificate
    seconds: float
    status: str

    def to_dict(self) -> dict[str, Any]:
        return {
            "disturbance_bound": self.disturbance_bound,
            "paper_bound": self.paper_bound,
            "certified_radius": self.certified_radius,
            "exact_gain_radius": self.gamma_pp * self.disturbance_bound,
            "worst_case_lower": self.worst_case_lower,
            "ratio_paper_to_certified": (self.paper_bound / self.certified_radius
                                         if self.paper_bound and self.certified_radius else None),
            "ellipsoid": self.ellipsoid.to_dict(),
            "seconds": self.seconds,
            "status": self.status,
        }


def iss_radius(sys: PeriodicSystem, d_max: float, paper_gain: float | None = None,
               degree: int = 4, b: np.ndarray | None = None) -> IssResult:
    """All three ISS radii for a disturbance bound ``d_max``.

    ``paper_gain`` is kappa / alpha of Corollary 2 (None to omit it).

    Raises
    ------
    CertificationError
        If the certified radius is below the simulated worst case (a soundness bug).
    """
    t0 = time.perf_counter()
    if not (math.isfinite(d_max) and d_max >= 0):
        raise CertificationError(f"disturbance bound must be >= 0, got {d_max}")
    ell = invariant_ellipsoid(sys, degree=degree, b=b)
    pp = peak_to_peak_gain(sys, b=b)
    wc = simulate_worst_case(sys, pp, b=b) if math.isfinite(pp.gain) else math.inf
    cert = ell.radius_per_unit * d_max if ell.certified else None
    if ell.certified and ell.radius_per_unit < wc * (1 - 1e-9):
        raise CertificationError(
            f"soundness bug: certified radius {ell.radius_per_unit:.6g} per unit is below the "
            f"simulated worst case {wc:.6g}; please report this system"
        )
    status = ell.status if ell.certified else f"ISS radius not certified: {ell.status}"
    return IssResult(
        disturbance_bound=d_max,
        paper_bound=None if paper_gain is None else paper_gain * d_max,
        certified_radius=cert,
        gamma_pp=pp.gain,
        worst_case_lower=wc * d_max,
        ellipsoid=ell,
        seconds=time.perf_counter() - t0,
        status=status,
    )
