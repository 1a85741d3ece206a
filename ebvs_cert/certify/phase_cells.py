"""The sampled loop's orbit and rate proved for every phase of a cell [phi_a, phi_a + h] of the window grid.

:func:`~ebvs_cert.certify.phase_scan.certify_phase` proves the rate at one grid phase. Between two
phases the loop is another system: its window instants t_k = phi + k dt move, so do its
periodic orbit z*(phi) and its window Jacobians A_k(phi). :func:`prove_cells` proves, for
every phi of each cell at once (delta = phi - phi_a in [0, h]):

1. **the orbit**: a periodic orbit exists with z*_k(phi) in c_k(delta) + [-e_k, e_k], where
   c_k(delta) = z^_k + delta y_k + delta^2 y2_k is the anchor's orbit z^ moved to second
   order (y, y2: the periodic solutions of the orbit's first and second variations in the
   phase). With z = c + e, e solves e = T(N(e) + d): T the periodic solution operator of a
   period of matrices A~_k (a nearby anchor's, see :class:`~ebvs_cert.certify.cell_bounds.Preconditioner`),
   d_k(delta) = F_k(c_k(delta), t_k + delta) - c_{k+1}(delta) the defect, and
   |N_k(e)| <= E_k |e_k| with E_k the spread of the window's Jacobian over the tube about A~_k.
   With Gamma >= |G| (G the periodic Green's function of the A~_k), a box with
   Gamma (E e + |d|) <= e maps into itself: it holds a periodic orbit for every phi (Brouwer).
2. **the rate**: on the tube, A_k(phi) = A_k + delta A1_k + delta^2 A2_k + W_k with |W_k| <= w_k.
   The monodromy is then the polynomial sum_r delta^r C_r of the products, computed to order
   :data:`ORDER` by the recursion C_r <- A_k C_r + A1_k C_{r-1} + A2_k C_{r-2}, plus terms
   bounded by the perturbation series of the products (transitions <= kappa): every M(phi) is
   M0 + delta M1 + E with ||E|| <= R, and :func:`~ebvs_cert.certify.cell_bounds.monodromy_bound`
   bounds the spectral radius of all of them. The rate proved for every phase of the cell is
   -ln(bound) / T.

The defect and the Jacobians are enclosed by second-order Taylor models in delta
(:mod:`~ebvs_cert.certify.taylor`) of :func:`~ebvs_cert.certify.window_enclosure.window_step`:
the median's selection and a reversal's window are decided over the whole cell unless a tie
or a reversal at a window's instant lies near it. Where one stays undecided on the tube, the
tube holds (the map is continuous: its generalised Jacobian is the hull of the branches') and
the rate is proved branch by branch (:func:`_rate_by_branches`): off the finitely many phases
where the branch changes, each phase's Jacobians are one branch's; at those phases the
linearisation is not defined and nothing is claimed. A window that may start at zero velocity
(a window's instant at the velocity reversal), or a bound that fails, leaves the cell
unproved: :mod:`~ebvs_cert.certify.phase_cover` halves such cells and reports what stays.

Examples
--------
>>> from ebvs_cert.setup import paper_setup
>>> from ebvs_cert.certify.sampled import SampledLoop
>>> loop = SampledLoop(paper_setup())
>>> orb = loop.analyse(0.0033)
>>> c = prove_cells(loop, [orb], [1e-6])[0]
>>> bool(c.proved and 0.995 * orb.rate < c.rate <= orb.rate)
True
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .cell_bounds import EPS, Preconditioner, monodromy_bound
from .intervals import Interval, as_interval
from .jets import variables
from .sampled import SampledLoop, SampledOrbit
from .taylor import TM
from .window_enclosure import StepConstants, window_step

__all__ = ["CellProof", "prove_cells", "ORDER"]

#: Tries of the tube's self-map, each from twice the last image.
TUBE_TRIES = 4
#: The most combinations of undecided branches a cell's rate enumerates.
MAX_BRANCHES = 16
#: Order of the monodromy's polynomial in the phase kept exactly (the rest is bounded).
ORDER = 8
#: The fewest factors delta A1 + delta^2 A2 of a term of the product past ORDER in delta.
TAIL = ORDER // 2 + 1


@dataclass(frozen=True)
class CellProof:
    """What is proved for every phase of one cell [lo, hi] of the window grid."""

    lo: float
    """The cell's first phase [s] (its anchor's)."""
    hi: float
    """Its last phase [s]."""
    proved: bool
    """True only when the tube and the rate bound were both verified."""
    rate: float
    """The rate [1/s] proved for every phase of the cell (nan if not proved)."""
    kappa: float
    """||dz_k|| <= kappa e^{-rate (t_k - t_j)} ||dz_j|| for every phase of the cell (nan if not)."""
    tube: float
    """The largest |z*_k(phi) - c_k(phi)| of the tube (nan if no tube was proved)."""
    status: str
    """What was proved, or why not."""

    def to_dict(self) -> dict[str, Any]:
        """Plain data.

        Returns
        -------
        dict
        """
        return dict(self.__dict__)


def _fail(lo: float, hi: float, why: str, tube: float = math.nan) -> CellProof:
    return CellProof(float(lo), float(hi), False, math.nan, math.nan, float(tube), why)


def _chains(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per cell: V_j = Phi(N, j + 1) (P, N, n, n) and X ~ (I - M)^{-1} (P, n, n) (floats: they only
    aim the prediction, the defect holds what they miss)."""
    P, N, n, _ = A.shape
    V = np.empty((P, N, n, n))
    V[:, N - 1] = np.eye(n)
    for j in range(N - 2, -1, -1):
        V[:, j] = V[:, j + 1] @ A[:, j + 1]
    M = V[:, 0] @ A[:, 0]
    with np.errstate(all="ignore"):
        try:
            X = np.linalg.inv(np.eye(n) - M)
        except np.linalg.LinAlgError:
            X = np.full((P, n, n), np.nan)
    return V, X


def _periodic(A: np.ndarray, f: np.ndarray, V: np.ndarray, X: np.ndarray) -> np.ndarray:
    """y with y_{k+1} = A_k y_k + f_k, periodic: y_0 = (I - M)^{-1} sum_j Phi(N, j + 1) f_j."""
    P, N, n = f.shape
    y = np.empty_like(f)
    y[:, 0] = np.einsum("pab,pb->pa", X, np.einsum("pjab,pjb->pa", V, f))
    for k in range(N - 1):
        y[:, k + 1] = np.einsum("pab,pb->pa", A[:, k], y[:, k]) + f[:, k]
    return y


def _models(cs: StepConstants, z: np.ndarray, phases: np.ndarray, h: np.ndarray, y: np.ndarray,
            y2: np.ndarray | None, e: np.ndarray | None) -> tuple[TM, list[TM]]:
    """Taylor models in delta in [0, h] of each window's instant phi_a + k dt + delta and state
    c_k(delta) + [-e_k, e_k], flattened over (cell, window)."""
    P, N, n = z.shape
    lo = np.zeros(P * N)
    hi = np.repeat(np.asarray(h, float), N)
    d = TM.variable(lo, hi)
    tk = (as_interval(np.repeat(phases, N)) + as_interval(np.tile(np.arange(N, dtype=float), P)) * cs.dt)
    T = d + d.constant(tk)
    dd = d * d
    Z = []
    for i in range(n):
        zi = d * y[..., i].reshape(-1) + z[..., i].reshape(-1)
        if y2 is not None:
            zi = zi + dd * y2[..., i].reshape(-1)
        if e is not None:
            ei = e[..., i].reshape(-1)
            zi = zi + d.constant(Interval._raw(-ei, ei))
        Z.append(zi)
    return T, Z


def _by_cell(bad: np.ndarray, P: int) -> np.ndarray:
    return np.asarray(bad.reshape(P, -1).any(axis=1), dtype=bool)


def _jacobians(cs: StepConstants, z, phases, h, y, y2, e, n, force=None, info=None):
    """The models of the Jacobian d z_{k+1} / d z_k of every window over the tube: (c0, c1, c2, r)
    each (P, N, n, n) (r an Interval of that shape), the cells with an uncovered window and
    those with a kink (a branch of the map undecided on the tube)."""
    P, N = z.shape[:2]
    T, Z = _models(cs, z, phases, h, y, y2, e)
    out, bad, kinks = window_step(T, variables(Z), cs, force, info)  # the instant enters, not as a variable
    shape = (P, N, n, n)

    def grab(attr: str) -> np.ndarray:
        return np.stack([np.stack([getattr(out[i].d, attr)[j] for j in range(n)], axis=-1)
                         for i in range(n)], axis=-2).reshape(shape)

    r_lo = np.stack([np.stack([out[i].d.r.lo[j] for j in range(n)], axis=-1) for i in range(n)], axis=-2)
    r_hi = np.stack([np.stack([out[i].d.r.hi[j] for j in range(n)], axis=-1) for i in range(n)], axis=-2)
    return (grab("c0"), grab("c1"), grab("c2"), Interval._raw(r_lo.reshape(shape), r_hi.reshape(shape)),
            _by_cell(bad, P), _by_cell(kinks, P))


def prove_cells(loop: SampledLoop, orbs: Sequence[SampledOrbit], widths: Sequence[float],
                pre: Preconditioner | None = None) -> list[CellProof]:
    """Prove the orbit and the rate for every phase of each cell [orb.phase, orb.phase + h].

    Parameters
    ----------
    loop : SampledLoop
        The loop.
    orbs : sequence of SampledOrbit
        Each cell's orbit at its first phase (the anchor; :meth:`SampledLoop.analyse`).
    widths : sequence of float
        Each cell's width h [s] (> 0).
    pre : Preconditioner, optional
        The Green's function the tubes are proved with (default: that of the middle anchor's
        matrices); any period of matrices serves, the tube's spread is measured about it.

    Returns
    -------
    list of CellProof
        One per cell, in order.
    """
    P = len(orbs)
    h = np.asarray(widths, dtype=float)
    phases = np.array([float(o.phase) for o in orbs])
    out: list[CellProof | None] = [None] * P
    for i in range(P):
        if not (h[i] > 0 and math.isfinite(h[i])):
            out[i] = _fail(phases[i], phases[i], f"the cell's width must be positive, got {widths[i]!r}")
    live = np.array([o is None for o in out])
    if not live.any():
        return [o for o in out if o is not None]
    cs = StepConstants.of(loop)
    A = np.stack([np.ascontiguousarray(o.A, dtype=float) for o in orbs])
    z = np.stack([o.z for o in orbs])
    t = np.stack([o.t for o in orbs])
    _, N, n, _ = A.shape

    def fail(mask: np.ndarray, why: str, tube: np.ndarray | None = None) -> None:
        for i in np.flatnonzero(mask & live):
            out[i] = _fail(phases[i], phases[i] + h[i], why, math.nan if tube is None else float(tube[i]))
            live[i] = False

    # the anchors' derivatives in t (the map's jets at the points) and the orbit's variations
    Jp = variables([z[..., i].reshape(-1) for i in range(n)] + [t.reshape(-1)])
    outp, badp, _ = window_step(Jp[-1], Jp[:-1], cs)
    fail(_by_cell(badp, P), "the anchor's orbit leaves the model (a zero velocity, stiction or a sharp switch)")
    b = np.stack([outp[i].d[n].reshape(P, N) for i in range(n)], axis=-1)
    V, X = _chains(A)
    fail(~np.isfinite(X).all(axis=(1, 2)), "the anchor's monodromy has a multiplier at 1")
    y = _periodic(A, b, V, X)
    T, Z = _models(cs, z, phases, h, y, None, None)
    F, bad, _ = window_step(T, Z, cs)
    fail(_by_cell(bad, P), "a window of the cell may start at zero velocity or stick")
    y2 = _periodic(A, np.stack([F[i].c2.reshape(P, N) for i in range(n)], axis=-1), V, X)
    # 1. the defect of the second-order prediction
    T, Z = _models(cs, z, phases, h, y, y2, None)
    F, bad, _ = window_step(T, Z, cs)
    fail(_by_cell(bad, P), "a window of the cell may start at zero velocity or stick")
    dv = TM.variable(T.lo, T.hi)
    y_n, y2_n, z_n = (np.roll(a, -1, axis=1) for a in (y, y2, z))
    D = np.stack([(F[i] - (dv * y_n[..., i].reshape(-1) + (dv * dv) * y2_n[..., i].reshape(-1)
                           + z_n[..., i].reshape(-1))).range().mag.reshape(P, N) for i in range(n)], axis=-1)
    D = D + 1e-30
    fail(~np.isfinite(D).all(axis=(1, 2)), "the defect is not bounded (a branch undecided over the cell)")
    if not live.any():
        return [o for o in out if o is not None]
    if pre is None:
        mid = int(np.flatnonzero(live)[live.sum() // 2])
        try:
            pre = Preconditioner.of(A[mid])
        except (ArithmeticError, np.linalg.LinAlgError) as exc:
            fail(live.copy(), f"no Green's function at the anchor ({exc})")
            return [o for o in out if o is not None]
    # 2. the tube: Gamma (E e + D) <= e on the tube's box; where a kink's hull keeps it from
    # mapping into itself, once more about the middle of the Jacobians' ranges (E halved there)
    jac: dict[int, tuple] = {}
    mids: dict[int, np.ndarray] = {}
    e = 2.0 * pre.apply(D)
    todo = _tube(cs, z, phases, h, y, y2, D, e, pre, live.copy(), jac, mids, fail, n)
    for i in np.flatnonzero(todo).tolist():
        if i not in mids:
            continue
        try:
            pre_i = Preconditioner.of(mids[i])
        except (ArithmeticError, np.linalg.LinAlgError):
            continue
        e[i] = 2.0 * pre_i.apply(D[i][None])[0]
        one = np.zeros(P, dtype=bool)
        one[i] = True
        todo[i] = _tube(cs, z, phases, h, y, y2, D, e, pre_i, one, jac, {}, fail, n)[i]
    fail(todo, "the tube's box does not map into itself (the orbit moves too far within the cell)",
         e.max(axis=(1, 2)))
    # 3. the rate: the monodromy's polynomials of all proved tubes at once, then each bound
    T_period = loop.setup.orbit.period
    kap_cells = pre.kappa_of(A)
    idx = np.array([i for i in np.flatnonzero(live) if not jac[int(i)][4]], dtype=int)
    if idx.size:
        C, err = _polynomials(A[idx], np.stack([jac[int(i)][1] for i in idx]), np.stack([jac[int(i)][2] for i in idx]))
        for q, i in enumerate(idx.tolist()):
            out[i] = _rate(A[i], jac[i], [c[q] for c in C], err[q], float(h[i]), float(kap_cells[i]), T_period,
                           float(phases[i]), float(e[i].max()))
    for i in np.flatnonzero(live).tolist():  # a branch undecided on the tube: each one in turn
        if out[i] is None:
            out[i] = _rate_by_branches(cs, A[i], z[i], float(phases[i]), float(h[i]), y[i], y2[i], e[i],
                                       float(kap_cells[i]), T_period)
    return [o for o in out if o is not None]


def _tube(cs: StepConstants, z, phases, h, y, y2, D, e, pre: Preconditioner, todo: np.ndarray, jac: dict,
          mids: dict, fail, n: int) -> np.ndarray:
    """The tube's self-map for the cells in ``todo`` (e updated in place): the proved ones' Jacobian
    models go into ``jac``; of those with a kink that still fail, the middle of their Jacobians'
    ranges goes into ``mids``. Returns the cells still to prove."""
    P = len(todo)
    for _ in range(TUBE_TRIES):
        idx = np.flatnonzero(todo)
        if not idx.size:
            break
        c0, c1, c2, r, badj, kinkj = _jacobians(cs, z[idx], phases[idx], h[idx], y[idx], y2[idx], e[idx], n)
        rng = TM(c0, c1, c2, r, 0.0, h[idx][:, None, None, None]).range()  # over delta in [0, h]
        E = (rng - pre.A[None]).mag
        fin = np.isfinite(E).all(axis=(1, 2, 3)) & ~badj
        img = pre.apply(np.einsum("pkij,pkj->pki", np.where(np.isfinite(E), E, 0.0), e[idx]) * (1 + 2 * n * EPS)
                        + D[idx])
        ok = fin & (img <= e[idx]).all(axis=(1, 2))
        for q, i in enumerate(idx.tolist()):
            if ok[q]:
                jac[i] = (c0[q], c1[q], c2[q], r[q], bool(kinkj[q]))
                todo[i] = False
            elif not fin[q]:
                todo[i] = False
                fail(np.arange(P) == i, "a window of the tube may start at zero velocity or stick" if badj[q] else
                     "the Jacobian is not bounded on the tube", e.max(axis=(1, 2)))
            else:
                e[i] = 2.0 * img[q]
                if kinkj[q]:
                    mids[i] = np.asarray(rng.mid[q], dtype=float)
    return todo


def _rate_by_branches(cs: StepConstants, A: np.ndarray, z: np.ndarray, phase: float, h: float, y: np.ndarray,
                      y2: np.ndarray, e: np.ndarray, kappa: float, T_period: float) -> CellProof:
    """The rate of a cell whose tube leaves a median's selection or a reversal's window undecided.

    At every phase of the cell off the (finitely many) phases where such a branch changes, each
    window's map is smooth near the orbit and its Jacobian is one branch's: the branches'
    combinations are enumerated (at most :data:`MAX_BRANCHES`), each enclosed on the tube with
    its branch forced, and the rate is the least over them. At the phases where a branch
    changes, the linearisation is not defined, and nothing is claimed there."""
    N, n = z.shape
    one = lambda a: a[None]  # noqa: E731
    info: dict[str, np.ndarray] = {}
    _jacobians(cs, one(z), np.array([phase]), np.array([h]), one(y), one(y2), one(e), n, info=info)
    qc, lc, rv = info["q_cand"].reshape(-1, N), info["l_cand"].reshape(-1, N), info["rev_undecided"].reshape(N)
    options: list[list[tuple[int, int, int, int]]] = []
    for k in range(N):
        qs = np.flatnonzero(qc[:, k]).tolist() if qc[:, k].sum() > 1 else [-1]
        ls = np.flatnonzero(lc[:, k]).tolist() if lc[:, k].sum() > 1 else [-1]
        rs = [0, 1] if rv[k] else [-1]
        if len(qs) * len(ls) * len(rs) > 1:
            options.append([(k, a, b, c) for a in qs for b in ls for c in rs])
    combos = list(itertools.product(*options))
    if not combos or len(combos) > MAX_BRANCHES:
        return _fail(phase, phase + h, f"{len(combos)} combinations of undecided branches over the cell (at most "
                     f"{MAX_BRANCHES} are enumerated)", float(e.max()))
    B = len(combos)
    force = {key: np.full((B, N), -1, dtype=int) for key in ("q", "l", "rev")}
    for b, combo in enumerate(combos):
        for k, a, l_sel, r in combo:
            force["q"][b, k], force["l"][b, k], force["rev"][b, k] = a, l_sel, r
    rep = lambda a: np.broadcast_to(a, (B,) + a.shape).copy()  # noqa: E731
    c0, c1, c2, r, badj, kinkj = _jacobians(cs, rep(z), np.full(B, phase), np.full(B, h), rep(y), rep(y2), rep(e), n,
                                            force={k: v.reshape(-1) for k, v in force.items()})
    if badj.any():
        return _fail(phase, phase + h, "a branch of the tube leaves the model", float(e.max()))
    # each branch's monodromy about its own Jacobians at delta = 0 (c0: floats), its transitions
    # bounded from the cell's by the perturbation series
    shift = np.linalg.norm(c0 - A[None], axis=(2, 3)).sum(axis=1) * (1 + 4 * N * EPS)
    C, err = _polynomials(c0, c1, c2)
    proofs = []
    for b in range(B):
        s_b = kappa * float(shift[b])
        if s_b < 0.5:
            k_b = kappa / (1 - s_b)
        else:  # the branch's own transitions, all of them
            try:
                k_b = Preconditioner.of(c0[b]).kappa
            except (ArithmeticError, np.linalg.LinAlgError) as exc:
                return _fail(phase, phase + h, f"no transition bound for a branch ({exc})", float(e.max()))
        proofs.append(_rate(c0[b], (c0[b], c1[b], c2[b], r[b], bool(kinkj[b])), [c[b] for c in C], err[b], h,
                            k_b, T_period, phase, float(e.max())))
    bad = [p for p in proofs if not p.proved]
    if bad:
        return bad[0]
    rate = min(p.rate for p in proofs)
    return CellProof(phase, phase + h, True, rate, max(p.kappa for p in proofs), float(e.max()),
                     f"proved: rate {rate:.6g}/s for every phase in [{phase * 1e3:.6f}, {(phase + h) * 1e3:.6f}] ms "
                     f"off the phases where one of {len(options)} undecided branch(es) changes ({B} combinations "
                     "enumerated)")


def _polynomials(A: np.ndarray, A1: np.ndarray, A2: np.ndarray) -> tuple[list[np.ndarray], np.ndarray]:
    """prod_k (A_k + delta A1_k + delta^2 A2_k) = sum_q delta^q C_q to order ORDER, for P cells at
    once (C_q (P, n, n)), and err (P, ORDER + 1): bounds on ||fl(C_q) - C_q||_2 (the forward error
    of the recursion, (1 + gamma)^N - 1 <= 1.01 N gamma times the recursion of |A|, |A1|, |A2|)."""
    P, N, n, _ = A.shape
    C = [np.broadcast_to(np.eye(n), (P, n, n)).copy()] + [np.zeros((P, n, n)) for _ in range(ORDER)]
    Ca = [c.copy() for c in C]
    absA, absA1, absA2 = np.abs(A), np.abs(A1), np.abs(A2)

    def step(X, Y1, Y2, C):
        return ([X @ C[0], X @ C[1] + Y1 @ C[0]]
                + [X @ C[q] + Y1 @ C[q - 1] + Y2 @ C[q - 2] for q in range(2, ORDER + 1)])

    for k in range(N):
        C = step(A[:, k], A1[:, k], A2[:, k], C)
        Ca = step(absA[:, k], absA1[:, k], absA2[:, k], Ca)
    g = (n + 3) * EPS / (1 - (n + 3) * EPS)
    err = np.stack([1.01 * N * g * n * np.linalg.norm(c, axis=(1, 2)) for c in Ca], axis=1)
    return C, err


def _rate(A: np.ndarray, jac: tuple, C: list[np.ndarray], err: np.ndarray, h: float, kappa: float,
          T_period: float, lo: float, tube: float) -> CellProof:
    """The monodromy's bound over one cell from its Jacobians' models on the proved tube and the
    polynomial C_r of its monodromy."""
    hi = lo + h
    N, n, _ = A.shape
    if not math.isfinite(kappa):
        return _fail(lo, hi, "the cell's matrices are too far from the Green's function's", tube)
    c0, A1, A2, r, kinked = jac
    w = (r + (as_interval(c0) - A)).mag        # A_k(delta) - A_k - delta A1_k - delta^2 A2_k, bounded
    if not (np.all(np.isfinite(w)) and np.all(np.isfinite(A1)) and np.all(np.isfinite(A2))):
        return _fail(lo, hi, "the Jacobians' models are not finite", tube)
    up = 1 + 16 * n * EPS
    nW = np.linalg.norm(w, axis=(1, 2)) * up   # ||W_k||_2 <= ||w_k||_F
    nA1, nA2 = np.linalg.norm(A1, axis=(1, 2)) * up, np.linalg.norm(A2, axis=(1, 2)) * up
    s1 = kappa * h * float((nA1 + h * nA2).sum()) * (1 + 4 * N * EPS)
    if not s1 < 0.5:
        return _fail(lo, hi, f"the Jacobians move too much over the cell (kappa h sum ||A1|| = {s1:.3g})", tube)
    k1 = kappa / (1 - s1)                      # transitions of A_k + delta A1_k + delta^2 A2_k
    sW = k1 * float(nW.sum()) * (1 + 4 * N * EPS)
    if not sW < 0.5:
        return _fail(lo, hi, f"the Jacobians' remainders are too wide over the cell (kappa sum ||W|| = {sW:.3g})",
                     tube)
    # the kept orders past the first; the terms of the product past ORDER in delta (each has at
    # least TAIL of the factors delta A1 + delta^2 A2, and those with r factors sum to at most
    # kappa s1^r in norm); the terms with a W; the rounding of C_0 and C_1
    # (the computed norms rounded up by up)
    higher = sum(h ** q * (float(np.linalg.norm(C[q], 2)) * up + float(err[q])) for q in range(2, ORDER + 1))
    R = higher + kappa * s1 ** TAIL / (1 - s1) + k1 * sW / (1 - sW) + float(err[0]) + h * float(err[1])
    # where a branch is undecided on the tube the period's map is one of several at each period:
    # only the norm bound (p = 1) holds for their products
    got = monodromy_bound(C[0], C[1], h, R, float(np.linalg.norm(C[1], 2)) * up + float(err[1]),
                          powers=1 if kinked else None)
    if isinstance(got, str):
        return _fail(lo, hi, got, tube)
    bound, transient = got
    if not bound < 1.0:
        return _fail(lo, hi, f"the monodromy's bound {bound:.6g} is not below 1 over the cell (remainder {R:.3g})",
                     tube)
    rate = -math.log(bound) / T_period
    kphi = k1 / (1 - sW)                       # transitions of the true Jacobians
    kap = kphi * kphi * transient / (bound * bound)
    return CellProof(lo, hi, True, rate, kap, tube,
                     f"proved: rate {rate:.6g}/s for every phase in [{lo * 1e3:.6f}, {hi * 1e3:.6f}] ms")
