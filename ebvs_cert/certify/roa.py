"""Region of attraction of the orbit from law (8)'s own nonlinear terms, proved, beside simulation.

Model
-----
The paper's loop (law (8) with exact feedback, plant and law with the same constants) in the
deviation xi = (x - x*, xdot - x*dot) from the orbit x* = a sin(omega t) is

    xi' = f(t, xi) = f_1(t, xi) + f_2(t, xi) + f_3(t, xi),

f_d homogeneous of degree d in xi, coefficients trigonometric in t (f_1 = A(t) xi), derived by
:func:`deviation_terms` from :func:`~ebvs_cert.model.control_law.closed_loop_acceleration`
(sympy; p2 and p3 cancel, p1 enters f_1 only): ``deviation_terms()[(1, 2)]`` is ``(0, -K)``.

Certificate
-----------
With V = xi^T P(t) xi, P(t) a trigonometric polynomial of period pi / omega, and xi = r u, |u| = 1,

    V'(t, r u) = r^2 (q0(t, u) + r q1(t, u) + r^2 q2(t, u)),
    q0 = u^T (P' + A^T P + P A) u,   q_k = 2 u^T P f_{k+1}(t, u).

V' < 0 on {0 < xi^T P(t) xi <= c} for every t (one period 2 pi / omega of f) if, for every
(t, u), q0 + r q1 + r^2 q2 < 0 for 0 < r <= sqrt(c / u^T P u). Then every solution that starts
in E(t0) = {xi^T P(t0) xi <= c} stays in E(t) and converges to the orbit. The region is the
time-varying ellipsoid E(t); its size is the radius of the largest ball inside every E(t),
sqrt(c / max_t lambda_max P(t)).

P(t) is chosen for the region, not the rate: periodic SDP certificates at a few rates are
scored by the ball radius their best level gives on a grid of (t, phase of u), the best is
improved by Nelder-Mead on P's Fourier coefficients (same score), and a fraction of the grid's
level is *proved*: boxes of (t, phase) are bisected until, on each, outward-rounded interval
arithmetic (on the symbolic coefficients, P and P') bounds q0, q1, q2 and u^T P u and
max_{0 <= r <= R} (q0_hi + r q1_hi + r^2 q2_hi) < 0, with R from the lower bound of u^T P u and
a rounding term. Only a proved level is reported. The loop is odd (checked symbolically):
V'(t + pi / omega, -xi) = V'(t, xi), so half a period of t is proved.

Switching
---------
The forward/backward switch is *handled*, not excluded: with ``switched=True`` the proof holds
at p1 = p1_fwd and at p1 = p1_bwd, and V' is affine in p1, so it holds for any p1(t, xi) between
them: the plant switching with the sign of xdot under law (8) switching on the same velocity
(the ``v_hat`` switch, exact feedback; p2, p3 cancel). The ``reference`` switch is not covered:
where sign(cos omega t) differs from the velocity's, p3 does not cancel (a non-vanishing term).
The simulated region is :func:`~ebvs_cert.certify.roa_sim.simulated_region`'s.

Examples
--------
>>> deviation_terms()[(1, 2)]
(0, -K)
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import asdict, dataclass
from functools import lru_cache
from typing import Any

import numpy as np
import sympy as sp

from ..exceptions import CertificationError
from ..model.control_law import SYM, T, closed_loop_acceleration
from ..setup import Setup
from .ltv import floquet
from .lyapunov import PeriodicLyapunovProblem
from .orbit import orbit_system
from .roa_sim import SimulatedRegion, simulated_region

__all__ = ["deviation_terms", "RegionProof", "prove_region", "RoaCertificate", "certify_region"]

_ARGS = (T, SYM.p1, SYM.K, SYM.a, SYM.omega)
_EPS = np.finfo(float).eps


# ------------------------------------------------------------------ symbolic deviation dynamics
@lru_cache(maxsize=1)
def deviation_terms() -> dict[tuple[int, int], tuple[sp.Expr, sp.Expr]]:
    """The deviation dynamics xi' = f(t, xi) of law (8) about the orbit, as a polynomial in xi.

    Returns
    -------
    dict
        ``{(i, j): (c1, c2)}``: f = sum c(t) e1^i e2^j, rows c1 (of xi_1') and c2 (of xi_2') in
        t, p1, K, a, omega.

    Raises
    ------
    CertificationError
        If the loop depends on other symbols or the orbit is not one of its solutions.
    """
    e1, e2 = sp.symbols("e1 e2", real=True)
    xs = SYM.a * sp.sin(SYM.omega * T)
    vs = sp.diff(xs, T)
    acc = closed_loop_acceleration(SYM).subs({SYM.x: xs + e1, SYM.xdot: vs + e2}, simultaneous=True)
    rows = (e2, sp.expand(acc - sp.diff(xs, T, 2)))
    terms: dict[tuple[int, int], list[sp.Expr]] = {}
    for r, expr in enumerate(rows):
        for mono, c in sp.Poly(expr, e1, e2).as_dict().items():  # law (8) is polynomial in xi
            c = sp.simplify(c)
            if c.free_symbols - set(_ARGS):
                raise CertificationError(f"the term {mono} depends on {c.free_symbols - set(_ARGS)}")
            terms.setdefault(mono, [sp.Integer(0), sp.Integer(0)])[r] = c
    if (0, 0) in terms and any(c != 0 for c in terms[(0, 0)]):
        raise CertificationError("the orbit is not a solution of the loop: f(t, 0) != 0")
    if max(i + j for i, j in terms) > 3:  # pragma: no cover - law (8) is cubic
        raise CertificationError("the proof handles deviation terms up to degree 3")
    return {m: (c[0], c[1]) for m, c in terms.items() if m != (0, 0)}


# ------------------------------------------------------------------ outward-rounded intervals
class _Iv:
    """Arrays of intervals [lo, hi]; every operation rounds outwards (one ulp each way)."""

    __slots__ = ("lo", "hi")

    def __init__(self, lo: Any, hi: Any = None) -> None:
        self.lo = np.asarray(lo, dtype=float)
        self.hi = self.lo if hi is None else np.asarray(hi, dtype=float)

    @staticmethod
    def _out(lo: Any, hi: Any) -> _Iv:
        return _Iv(np.nextafter(lo, -np.inf), np.nextafter(hi, np.inf))

    def __add__(self, o: Any) -> _Iv:
        o = _iv(o)
        return _Iv._out(self.lo + o.lo, self.hi + o.hi)

    __radd__ = __add__

    def __neg__(self) -> _Iv:
        return _Iv(-self.hi, -self.lo)

    def __sub__(self, o: Any) -> _Iv:
        return self + (-_iv(o))

    def __rsub__(self, o: Any) -> _Iv:
        return _iv(o) + (-self)

    def __mul__(self, o: Any) -> _Iv:
        o = _iv(o)
        p = (self.lo * o.lo, self.lo * o.hi, self.hi * o.lo, self.hi * o.hi)
        return _Iv._out(np.minimum(np.minimum(p[0], p[1]), np.minimum(p[2], p[3])),
                        np.maximum(np.maximum(p[0], p[1]), np.maximum(p[2], p[3])))

    __rmul__ = __mul__

    def __pow__(self, n: int) -> _Iv:
        if int(n) != n or n < 0:
            raise CertificationError(f"interval power {n!r}: only non-negative integers")
        if n == 0:
            return _Iv(np.ones_like(self.lo))
        a, b = self.lo ** int(n), self.hi ** int(n)
        even_cross = (int(n) % 2 == 0) & (self.lo <= 0) & (self.hi >= 0)
        once = _Iv._out(np.where(even_cross, 0.0, np.minimum(a, b)), np.maximum(a, b))
        return _Iv._out(once.lo, once.hi)  # ** is within an ulp: two ulps each way


def _iv(x: Any) -> _Iv:
    return x if isinstance(x, _Iv) else _Iv(x)


def _trig_iv(x: _Iv, phase: float) -> _Iv:
    """sin(x + phase) over the intervals x (phase 0: sin, pi/2: cos), padded for rounding."""
    lo, hi = x.lo + phase, x.hi + phase
    slo, shi = np.sin(lo), np.sin(hi)
    two_pi = 2 * math.pi
    tiny = 1e-12 * (1 + np.abs(lo))
    top = (math.pi / 2 + two_pi * np.ceil((lo - math.pi / 2) / two_pi - 1e-12)) <= hi + tiny
    bot = (-math.pi / 2 + two_pi * np.ceil((lo + math.pi / 2) / two_pi - 1e-12)) <= hi + tiny
    wide = hi - lo >= two_pi
    pad = 4 * _EPS * (1 + np.abs(lo))  # sin's error and the rounded phase shift
    mn = np.where(bot | wide, -1.0, np.minimum(slo, shi) - pad)
    mx = np.where(top | wide, 1.0, np.maximum(slo, shi) + pad)
    return _Iv(np.maximum(mn, -1.0), np.minimum(mx, 1.0))


_IV_MODULE = {"sin": lambda x: _trig_iv(_iv(x), 0.0), "cos": lambda x: _trig_iv(_iv(x), math.pi / 2)}


@lru_cache(maxsize=1)
def _coefficient_functions() -> tuple[tuple[int, int, int, Callable[..., Any], Callable[..., Any]], ...]:
    """(i, j, row, numpy function, interval function) of every term of :func:`deviation_terms`."""
    out = []
    for (i, j), rows in sorted(deviation_terms().items()):
        for r, c in enumerate(rows):
            if c != 0:
                out.append((i, j, r, sp.lambdify(_ARGS, c, "numpy"), sp.lambdify(_ARGS, c, [_IV_MODULE])))
    return tuple(out)


def _P_entries(Pc: np.ndarray, t: Any, omega: Any, sin: Callable[[Any], Any], cos: Callable[[Any], Any]
               ) -> tuple[list[Any], list[Any]]:
    """(p11, p12, p22) and their t-derivatives at t (numpy or intervals, by sin and cos)."""
    w2 = 2.0 * omega
    th = w2 * t
    P = [Pc[0, k] + 0.0 * th for k in range(3)]
    dP = [0.0 * th for _ in range(3)]
    for k in range(1, (len(Pc) - 1) // 2 + 1):
        ck, sk = cos(float(k) * th), sin(float(k) * th)
        for m in range(3):
            P[m] = P[m] + Pc[2 * k - 1, m] * ck + Pc[2 * k, m] * sk
            dP[m] = dP[m] + (float(k) * w2) * (Pc[2 * k, m] * ck - Pc[2 * k - 1, m] * sk)
    return P, dP


def _ray_terms(Pc: np.ndarray, t: Any, u1: Any, u2: Any, vals: tuple[float, ...], interval: bool
               ) -> tuple[Any, Any, Any, Any]:
    """q0, q1, q2 and u^T P u at (t, u), numpy or (``interval``) intervals; vals = (p1, K, a, omega)."""
    sin, cos = (_IV_MODULE["sin"], _IV_MODULE["cos"]) if interval else (np.sin, np.cos)
    wrap: Callable[[Any], Any] = _Iv if interval else float
    P, dP = _P_entries(Pc, t, wrap(vals[3]), sin, cos)
    F: dict[tuple[int, int], Any] = {}
    for i, j, r, f_np, f_iv in _coefficient_functions():
        c = (f_iv if interval else f_np)(t, *(wrap(v) for v in vals))
        term = c * (u1**i) * (u2**j)
        F[(i + j, r)] = F[(i + j, r)] + term if (i + j, r) in F else term
    zero = 0.0 * t * u1
    Pu = (P[0] * u1 + P[1] * u2, P[1] * u1 + P[2] * u2)
    uPu = Pu[0] * u1 + Pu[1] * u2
    q = [2.0 * (Pu[0] * F.get((d, 0), zero) + Pu[1] * F.get((d, 1), zero)) for d in (1, 2, 3)]
    q0 = q[0] + dP[0] * (u1**2) + 2.0 * (dP[1] * u1 * u2) + dP[2] * (u2**2)
    return q0, q[1], q[2], uPu


@lru_cache(maxsize=1)
def _odd_loop() -> bool:
    """True when f(t + pi / omega, -xi) = -f(t, xi), checked on the symbolic terms."""
    shift = {T: T + sp.pi / SYM.omega}
    return all(sp.simplify(c.subs(shift) - (-1) ** (i + j + 1) * c) == 0
               for (i, j), rows in deviation_terms().items() for c in rows)


def _vertex_values(setup: Setup, switched: bool) -> list[tuple[float, float, float, float]]:
    p1s = sorted({setup.plant.p1_fwd, setup.plant.p1_bwd}) if switched else [setup.plant.p1_fwd]
    return [(p1, setup.control.K, setup.orbit.a, setup.orbit.omega) for p1 in p1s]


# ------------------------------------------------------------------ grid estimate of the level
def _first_root(q0: np.ndarray, q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Smallest r > 0 with q0 + r q1 + r^2 q2 = 0 (inf if none), for q0 < 0."""
    disc = q1 * q1 - 4.0 * q2 * q0
    den = q1 + np.sqrt(np.maximum(disc, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        r = -2.0 * q0 / den
    hit = (disc >= 0) & (den > 0) & ((q2 >= 0) | (q1 > 0))
    return np.where(hit, r, np.inf)


def _grid_score(Pc: np.ndarray, tt: np.ndarray, u1: np.ndarray, u2: np.ndarray,
                vertices: list[tuple[float, float, float, float]]) -> tuple[float, float]:
    """(level c, ball radius) that the grid (tt x phases) allows for P; (0, 0) if P fails."""
    c, lam = math.inf, 0.0
    for vals in vertices:
        q0, q1, q2, uPu = _ray_terms(Pc, tt[:, None], u1[None, :], u2[None, :], vals, False)
        if not (np.all(q0 < 0) and np.all(uPu > 0)):
            return 0.0, 0.0
        c = min(c, float(np.min(_first_root(q0, q1, q2) ** 2 * uPu)))
        lam = max(lam, float(uPu.max()))
    return c, (math.sqrt(c / lam) if math.isfinite(c) else math.inf)


def _grid(setup: Setup, n_t: int, n_phi: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    ph = np.arange(n_phi) * (2 * math.pi / n_phi)
    return np.arange(n_t) * (2 * math.pi / setup.orbit.omega / n_t), np.cos(ph), np.sin(ph)


# ------------------------------------------------------------------ the proof
@dataclass(frozen=True)
class RegionProof:
    """Result of proving V' < 0 on {0 < xi^T P(t) xi <= level} for every t.

    Attributes
    ----------
    proved : bool
        True when every box passed.
    level : float
        The level c that was tried.
    lam_max : float
        Proved upper bound on lambda_max P(t) over t (inf if not proved).
    ball_radius : float
        sqrt(level / lam_max) rounded down when proved, else 0.
    boxes : int
        (t, phase) boxes evaluated.
    reason : str
        What passed, or where it failed.
    """

    proved: bool
    level: float
    lam_max: float
    ball_radius: float
    boxes: int
    reason: str


def prove_region(setup: Setup, P_coefficients: Any, level: float, switched: bool = False,
                 start: tuple[int, int] = (128, 64), budget: int = 2_000_000) -> RegionProof:
    """Prove by interval arithmetic that E(t) = {xi^T P(t) xi <= level} is a region of attraction.

    Parameters
    ----------
    setup : Setup
        Orbit, plant and gain.
    P_coefficients : array_like
        (2 N + 1, 3): (p11, p12, p22) on 1, cos theta, sin theta, ... with theta = 2 omega t.
    level : float
        The level c.
    switched : bool
        Prove it at p1_fwd and at p1_bwd (covers p1 switching anywhere between them).
    start : tuple of int
        Initial boxes along t (over 2 pi / omega) and along the phase of u.
    budget : int
        Largest number of boxes evaluated before giving up.

    Returns
    -------
    RegionProof
        ``proved`` only when every box of (t, phase) passed and P(t) > 0 throughout.
    """
    Pc = np.asarray(P_coefficients, dtype=float)
    if Pc.ndim != 2 or Pc.shape[1] != 3 or Pc.shape[0] % 2 != 1 or not np.all(np.isfinite(Pc)):
        return RegionProof(False, level, math.inf, 0.0, 0, "P coefficients must be finite, shape (2 N + 1, 3)")
    if not (level > 0 and math.isfinite(level)):
        return RegionProof(False, level, math.inf, 0.0, 0, "the level must be positive and finite")
    vertices = _vertex_values(setup, switched)
    period = 2 * math.pi / setup.orbit.omega
    span = period / 2 if _odd_loop() else period  # V'(t + pi / omega, -xi) = V'(t, xi) for an odd loop
    nt, nph = start
    ti, pi_ = np.meshgrid(np.arange(nt), np.arange(nph), indexing="ij")
    ht, hp = span / nt, 2 * math.pi / nph
    t_lo, p_lo = (ti * ht).ravel(), (pi_ * hp).ravel()
    t_w, p_w = np.full(t_lo.size, ht), np.full(t_lo.size, hp)
    for vals in vertices:  # a counterexample at a grid point refuses at once
        q0, q1, q2, uPu = _ray_terms(Pc, t_lo, np.cos(p_lo), np.sin(p_lo), vals, False)
        bad = (q0 >= 0) | (uPu <= 0) | (_first_root(q0, q1, q2) ** 2 * uPu <= level)
        if np.any(bad):
            i = int(np.argmax(bad))
            return RegionProof(False, level, math.inf, 0.0, 0,
                               f"V' < 0 fails at t = {t_lo[i]:.6g} s, phase {p_lo[i]:.4g} rad (p1 = {vals[0]:.4g}): "
                               "the level is too large for this P(t), or P(t) is not a Lyapunov function")
    used = 0
    while t_lo.size:
        used += t_lo.size
        if used > budget:
            return RegionProof(False, level, math.inf, 0.0, used,
                               f"not proved within {budget} boxes: lower the level")
        t, ph = _Iv._out(t_lo, t_lo + t_w), _Iv._out(p_lo, p_lo + p_w)
        u1, u2 = _IV_MODULE["cos"](ph), _IV_MODULE["sin"](ph)
        ok = np.ones(t_lo.size, dtype=bool)
        for vals in vertices:
            q0, q1, q2, uPu = _ray_terms(Pc, t, u1, u2, vals, True)
            pos = uPu.lo > 0
            with np.errstate(divide="ignore", invalid="ignore"):
                R = np.where(pos, np.sqrt(level / np.where(pos, uPu.lo, 1.0)) * (1 + 8 * _EPS), np.inf)
            A, B, C = q0.hi, q1.hi, q2.hi
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                vert = np.where((C < 0) & (-B / (2 * C) > 0) & (-B / (2 * C) < R), A - B * B / (4 * C), -np.inf)
                H = np.maximum(np.maximum(A, A + B * R + C * R * R), vert)
                err = 16 * _EPS * (np.abs(A) + np.abs(B) * R + np.abs(C) * R * R)
            ok &= pos & (A < 0) & np.isfinite(H) & (H + err < 0)
        bad = ~ok
        t_lo, p_lo, t_w, p_w = t_lo[bad], p_lo[bad], t_w[bad], p_w[bad]
        if np.any(t_w < 1e-9 * period):
            i = int(np.argmax(t_w < 1e-9 * period))
            return RegionProof(False, level, math.inf, 0.0, used, f"not proved near t = {t_lo[i]:.6g} s, "
                               f"phase {p_lo[i]:.4g} rad: the level is too close to the limit")
        along_t = t_w / ht >= p_w / hp  # halve the relatively wider side
        t_w, p_w = np.where(along_t, t_w / 2, t_w), np.where(along_t, p_w, p_w / 2)
        t_lo = np.concatenate([t_lo, np.where(along_t, t_lo + t_w, t_lo)])
        p_lo = np.concatenate([p_lo, np.where(along_t, p_lo, p_lo + p_w)])
        t_w, p_w = np.tile(t_w, 2), np.tile(p_w, 2)
    lam = _lam_max_bound(Pc, vertices[0], period)
    ball = float(math.sqrt(level / lam) * (1 - 8 * _EPS))
    return RegionProof(True, level, lam, ball, used,
                       f"proved on {used} boxes of (t, phase) at {len(vertices)} value(s) of p1")


def _lam_max_bound(Pc: np.ndarray, vals: tuple[float, ...], period: float, n: int = 8192) -> float:
    """Upper bound on lambda_max P(t) over one period, from interval values on n intervals of t."""
    edges = np.arange(n + 1) * (period / n)
    t = _Iv._out(edges[:-1], edges[1:])
    (p11, p12, p22), _ = _P_entries(Pc, t, _Iv(vals[3]), _IV_MODULE["sin"], _IV_MODULE["cos"])
    lam = (p11 + p22).hi * 0.5 + np.sqrt((((p11 - p22) * 0.5) ** 2 + p12**2).hi)
    return float(np.nextafter(lam.max() * (1 + 4 * _EPS), np.inf))


# ------------------------------------------------------------------ the certificate
@dataclass(frozen=True)
class RoaCertificate:
    """Certified region of attraction E(t) = {xi^T P(t) xi <= level} of law (8)'s orbit.

    Attributes
    ----------
    certified : bool
        True only when :func:`prove_region` proved the level.
    ball_radius : float
        Radius of the largest ball in xi inside every E(t) (0 if not certified).
    level : float
        The proved level c (0 if not certified).
    P_coefficients : tuple of tuple of float
        (p11, p12, p22) on 1, cos theta, sin theta, ... with theta = 2 omega t.
    omega : float
        The orbit's omega [rad/s].
    switched : bool
        Also proved for p1 switching between the forward and backward values.
    source : str
        Where P(t) came from.
    grid_level : float
        The level the grid allowed (the proved one is a fraction of it).
    proof : RegionProof or None
        The proof of the level kept.
    simulated : SimulatedRegion or None
        The simulated converging region to compare with.
    seconds : dict of str to float
        Time of each step.
    status : str
        The verdict in words.
    """

    certified: bool
    ball_radius: float
    level: float
    P_coefficients: tuple[tuple[float, ...], ...]
    omega: float
    switched: bool
    source: str
    grid_level: float
    proof: RegionProof | None
    simulated: SimulatedRegion | None
    seconds: dict[str, float]
    status: str

    @property
    def ratio(self) -> float | None:
        """Simulated converging radius over certified ball radius (None without both)."""
        if self.simulated is None or not self.certified or not self.ball_radius > 0:
            return None
        return self.simulated.radius / self.ball_radius

    def P(self, t: Any) -> np.ndarray:
        """P(t) of the region, at times t in seconds.

        Parameters
        ----------
        t : float or array_like
            Times [s].

        Returns
        -------
        numpy.ndarray
            Shape (len(t), 2, 2) (a scalar t gives length 1).

        Raises
        ------
        CertificationError
            If there is no P(t).
        """
        if not self.P_coefficients:
            raise CertificationError(f"no P(t): {self.status}")
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        (p11, p12, p22), _ = _P_entries(np.asarray(self.P_coefficients), tt, self.omega, np.sin, np.cos)
        return np.stack([np.stack([p11, p12], -1), np.stack([p12, p22], -1)], -2)

    def to_dict(self) -> dict[str, Any]:
        """The certificate, JSON-ready.

        Returns
        -------
        dict
            The summary (``ball_radius``, ``simulated_radius``, ``ratio_simulated_over_certified``)
            then every field; :meth:`from_dict` reads it back.
        """
        d = asdict(self)
        d["P_coefficients"] = [list(r) for r in self.P_coefficients]
        return {"certified": self.certified, "ball_radius": self.ball_radius,
                "simulated_radius": None if self.simulated is None else self.simulated.radius,
                "ratio_simulated_over_certified": self.ratio, **d}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RoaCertificate:
        """Read back :meth:`to_dict`.

        Parameters
        ----------
        data : mapping
            As :meth:`to_dict` returns it.

        Returns
        -------
        RoaCertificate
            Equal to the one written.
        """
        d = {k: data[k] for k in cls.__dataclass_fields__}
        d["P_coefficients"] = tuple(tuple(float(x) for x in r) for r in d["P_coefficients"])
        d["proof"] = None if d["proof"] is None else RegionProof(**d["proof"])
        d["simulated"] = None if d["simulated"] is None else SimulatedRegion.from_dict(d["simulated"])
        d["seconds"] = {k: float(v) for k, v in d["seconds"].items()}
        return cls(**d)


def certify_region(setup: Setup, degree: int = 2, switched: bool = False,
                   fractions: Iterable[float] = (0.1, 0.25, 0.5), max_evals: int = 2000,
                   safety: Iterable[float] = (0.9, 0.8, 0.6, 0.4), grid: tuple[int, int] = (384, 256),
                   opt_grid: tuple[int, int] = (96, 64), budget: int = 1_000_000, simulate: bool = True,
                   **sim_options: Any) -> RoaCertificate:
    """Certified region of attraction of the orbit, P(t) chosen for the region, beside simulation.

    Parameters
    ----------
    setup : Setup
        Orbit, plant and gain (the paper model: plant and law with the same constants).
    degree : int
        Degree of P(theta); Nelder-Mead searches degree 2's 15 coefficients better than 4's 27.
    switched : bool
        Prove it for p1 switching between p1_fwd and p1_bwd (and simulate the switched loop).
    fractions : iterable of float
        Fractions of the Floquet rate whose SDP certificates start the search for P.
    max_evals : int
        Nelder-Mead evaluations improving P, in rounds of 400 (0: none).
    safety : iterable of float
        Fractions of the grid's level tried by the proof, largest first.
    grid, opt_grid : tuple of int
        (t, phase) grids of the level estimate and of the search for P.
    budget : int
        Boxes per proof attempt (see :func:`prove_region`).
    simulate : bool
        Also run :func:`~ebvs_cert.certify.roa_sim.simulated_region` and compare.
    **sim_options
        Passed to :func:`~ebvs_cert.certify.roa_sim.simulated_region`.

    Returns
    -------
    RoaCertificate
        ``certified`` only with a proved level; ``ratio`` is the simulated radius over the
        certified one.
    """
    sec: dict[str, float] = {}
    t0 = time.perf_counter()
    vertices = _vertex_values(setup, switched)
    systems = [orbit_system(setup, p1=v[0]) for v in vertices]
    rate = min(floquet(s).rate for s in systems)

    def refuse(why: str, Pc: Any = (), source: str = "", c: float = 0.0, proof: RegionProof | None = None,
               sim: SimulatedRegion | None = None) -> RoaCertificate:
        return RoaCertificate(False, 0.0, 0.0, tuple(tuple(float(x) for x in r) for r in Pc), setup.orbit.omega,
                              switched, source, c, proof, sim, sec, f"not certified: {why}")

    if not rate > 0:
        return refuse(f"the orbit is not locally stable (Floquet rate {rate:.4g})")
    prob = PeriodicLyapunovProblem(systems, degree)
    cands = []
    for f in fractions:
        if prob.solve(f * rate).certified:
            co = prob.P_coefficients()
            cands.append((np.array([[co[j][0, 0], co[j][0, 1], co[j][1, 1]] for j in range(2 * degree + 1)]),
                          f"SDP at {f:.2f} of the Floquet rate"))
    sec["sdp"] = time.perf_counter() - t0
    if not cands:
        return refuse("no periodic P(t) certifies the linearisation at the tried rates; raise the degree")
    t0 = time.perf_counter()
    og, fg = _grid(setup, *opt_grid), _grid(setup, *grid)

    def coarse(P: np.ndarray) -> float:
        return _grid_score(P, *og, vertices)[1]

    Pc, source = max(cands, key=lambda c: coarse(c[0]))
    import scipy.optimize

    Pc, best, rounds = Pc / Pc[0, 0], _grid_score(Pc, *fg, vertices)[1], 0
    for _ in range(-(-max_evals // 400)):  # rounds of Nelder-Mead, each kept only if the fine grid agrees
        x = scipy.optimize.minimize(lambda x: -coarse(x.reshape(-1, 3)), Pc.ravel(), method="Nelder-Mead",
                                    options={"maxfev": 400, "adaptive": True, "xatol": 1e-7, "fatol": 1e-7}).x
        if (score := _grid_score(x.reshape(Pc.shape), *fg, vertices)[1]) > best:
            Pc, best, rounds = np.asarray(x, dtype=float).reshape(Pc.shape), score, rounds + 1
    source += f", improved by {rounds} rounds of Nelder-Mead on the grid's ball radius" if rounds else ""
    c_grid = _grid_score(Pc, *fg, vertices)[0]
    sec["search"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    proof = None
    for s in safety if c_grid > 0 else ():
        proof = prove_region(setup, Pc, s * c_grid, switched=switched, budget=budget)
        if proof.proved:
            break
    sec["proof"] = time.perf_counter() - t0
    sim = simulated_region(setup, switched=switched, **sim_options) if simulate else None
    sec.update({} if sim is None else {"simulation": sim.seconds})
    if proof is None or not proof.proved:
        return refuse(proof.reason if proof is not None else "the grid found no positive level", Pc, source,
                      c_grid, proof, sim)
    which = "p1 switching between p1_fwd and p1_bwd" if switched else "the forward constants"
    status = (f"certified: every deviation with xi^T P(t) xi <= {proof.level:.4g} converges to the orbit "
              f"({which}); contains the ball |xi| <= {proof.ball_radius:.4g}; {proof.reason}")
    if sim is not None:
        status += (f"; simulation converges up to |xi| = {sim.radius:.4g} on the worst of {sim.rays} rays, "
                   f"{sim.radius / proof.ball_radius:.3g} x the certified ball")
    return RoaCertificate(True, float(proof.ball_radius), proof.level,
                          tuple(tuple(float(x) for x in r) for r in Pc), setup.orbit.omega, switched, source,
                          c_grid, proof, sim, sec, status)
