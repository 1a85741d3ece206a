"""One window of the sampled loop written once for floats, jets and intervals: its map enclosed over boxes.

:func:`window_step` is the map z_k -> z_{k+1} of :class:`~ebvs_cert.certify.sampled.SampledLoop`
(window averages, medians, law (8) with its constants blended or switched, the held command,
the switched plant in closed form) as one function of the window instant t_k and the state,
over any of the types of :mod:`~ebvs_cert.certify.jets`: at a point over floats (the same
map as the compiled period map, to rounding), with its Jacobian in (z, t) over float jets, and
enclosed over a box of states and instants over intervals and interval jets. The last gives
what a proof over an interval of grid phases needs: every Jacobian d z_{k+1} / d z_k and
every derivative d z_{k+1} / d t_k the map takes in the box (the generalised one where a
median's selection or a reversal's window changes inside the box).

Where the box does not decide a branch that makes the map discontinuous or leaves the model
(a window starting at zero velocity, a velocity that may reach zero and stay there, the sharp
law's switch), the window is marked in ``uncovered``: no enclosure is claimed there.

Examples
--------
>>> from ebvs_cert.setup import paper_setup
>>> from ebvs_cert.certify.sampled import SampledLoop
>>> loop = SampledLoop(paper_setup())
>>> orb = loop.analyse(0.0)
>>> c = StepConstants.of(loop)
>>> z1, bad, kinks = window_step(orb.t[:3], [orb.z[:3, i] for i in range(loop.n)], c)
>>> bool(np.allclose(z1[0], orb.z[1:4, 0], rtol=0, atol=1e-12)) and not bad.any()
True
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .jets import bounds, cos, exp, log, median, select, sin, sqr, tanh
from .sampled import SampledLoop

__all__ = ["StepConstants", "window_step"]


@dataclass(frozen=True)
class StepConstants:
    """The constants of one window's map (the loop's, as the compiled period map takes them)."""

    dt: float
    m: int
    pf: tuple[float, float, float]
    """Plant's forward (p1, p2, p3)."""
    pb: tuple[float, float, float]
    lf: tuple[float, float, float]
    """Law's forward (p1, p2, p3)."""
    lb: tuple[float, float, float]
    a: float
    w: float
    K: float
    beta: float
    on_reference: bool
    sharp: bool
    u_max: float | None

    @classmethod
    def of(cls, loop: SampledLoop) -> StepConstants:
        """The constants of a sampled loop.

        Parameters
        ----------
        loop : SampledLoop

        Returns
        -------
        StepConstants
        """
        st, c, pl = loop.setup, loop.setup.control, loop.setup.plant
        lp = loop.law_plant if loop.law_plant is not None else pl
        return cls(c.dt, loop.median, (pl.p1_fwd, pl.p2_fwd, pl.p3_fwd), (pl.p1_bwd, pl.p2_bwd, pl.p3_bwd),
                   (lp.p1_fwd, lp.p2_fwd, lp.p3_fwd), (lp.p1_bwd, lp.p2_bwd, lp.p3_bwd), st.orbit.a,
                   st.orbit.omega, c.K, lp.beta, c.switch == "reference", loop.sharp_law, c.u_max)


def _mode(x0: Any, v0: Any, u: Any, h: Any, p: Sequence[np.ndarray]) -> tuple[Any, Any]:
    """One plant mode over h: v = c (1 - e) + v0 e, x = x0 + c (h - (1 - e) / p1) + v0 (1 - e) / p1,
    e = e^{-p1 h}, c = (p2 u - p3) / p1 (each of c and v0 once: tight over boxes)."""
    p1, p2, p3 = p
    c = (p2 * u - p3) / p1
    one_e = 1.0 - exp(-(p1 * h))
    return x0 + c * (h - one_e / p1) + v0 * (one_e / p1), c * one_e + v0 * (1.0 - one_e)


def _flow(x0: Any, v0: Any, u: Any, h: float, cs: StepConstants, force: np.ndarray | None = None
          ) -> tuple[Any, Any, np.ndarray, np.ndarray]:
    """The plant over one window with a reversal inside it switching the constants; where the box
    does not decide the window's start mode or may stick; and where it does not decide whether
    the reversal falls inside the window (the map's kink)."""
    v_lo, v_hi = bounds(v0)
    fwd = v_lo > 0
    bwd = v_hi < 0
    bad = ~(fwd | bwd)  # may start at zero velocity
    pick = lambda f, b, on: tuple(np.where(on, fi, bi) for fi, bi in zip(f, b))  # noqa: E731
    p = pick(cs.pf, cs.pb, fwd)
    q = pick(cs.pb, cs.pf, fwd)
    c = (p[1] * u - p[2]) / p[0]
    c_lo, c_hi = bounds(c)
    # approaches c without crossing zero iff c has the start velocity's sign (or c = 0)
    same = np.where(fwd, c_lo >= 0, c_hi <= 0)
    opposite = np.where(fwd, c_hi < 0, c_lo > 0)
    # where |c| (e^{p1 h} - 1) < |v0| a crossing (c of the other sign) would be at
    # tau = ln(1 - v0 / c) / p1 >= h: the velocity keeps its sign through the window, whatever c's
    # sign (c near 0: the command balances the friction), and the crossing's model is not needed
    v_min = np.minimum(np.abs(v_lo), np.abs(v_hi))
    c_max = np.maximum(np.abs(c_lo), np.abs(c_hi))
    slow = c_max * np.expm1(p[0] * h) * (1 + 1e-12) < v_min
    bad |= ~(same | opposite | slow)  # c may be 0 and the crossing may fall inside the window
    same = same | slow
    opposite = opposite & ~slow
    x_a, v_a = _mode(x0, v0, u, h, p)
    if not np.any(~same):
        return x_a, v_a, bad, np.zeros_like(bad)
    # the crossing: e^{-p1 tau} = -c / (v0 - c), so tau = ln(1 - v0 / c) / p1 (v0 / c < 0); where
    # no crossing is possible the branch is computed on a stand-in (its values unused)
    ratio = select(opposite, ~opposite, 1.0 - v0 / c, 2.0)
    tau = log(ratio) / p[0]
    t_lo, t_hi = bounds(tau)
    inside = opposite & (t_hi < h)
    outside = same | (opposite & (t_lo >= h))
    undecided = ~(outside | inside)
    if force is not None:  # the caller's branch where the box leaves it undecided: 0 outside, 1 inside
        f = np.broadcast_to(np.asarray(force), inside.shape)
        inside = np.where(undecided & (f == 1), True, inside)
        outside = np.where(undecided & (f == 0), True, outside)
    cq = (q[1] * u - q[2]) / q[0]
    cq_lo, cq_hi = bounds(cq)
    pushes = np.where(fwd, cq_hi < 0, cq_lo > 0)  # the other mode drives the car on: no stiction
    bad |= (opposite & (t_lo < h)) & ~pushes
    xc = x0 + c * tau + v0 / p[0]
    x_b, v_b = _mode(xc, 0.0 * v0, u, h - tau, q)
    # where the box does not decide whether the reversal is inside, the hull of both (the map
    # is continuous there: at tau = h the second piece has zero length)
    return select(outside, inside, x_a, x_b), select(outside, inside, v_a, v_b), bad, undecided


def window_step(t: Any, z: Sequence[Any], cs: StepConstants, force: dict[str, np.ndarray] | None = None,
                info: dict[str, np.ndarray] | None = None) -> tuple[list[Any], np.ndarray, np.ndarray]:
    """The map of one window from its instant t_k and state z_k = (x, v, x_{k-1}, ..., x_{k-m}).

    Parameters
    ----------
    t : float array, Interval or Jet
        The window instant(s) t_k [s].
    z : sequence of float arrays, Intervals or Jets
        The n = m + 2 components of the state, each of the shape of ``t``.
    cs : StepConstants
        The loop's constants.
    force : dict, optional
        Branches taken where the box leaves them undecided (each an int array of the windows'
        shape, -1 free): ``"q"`` and ``"l"`` the median's selection of x xdot and xdot, ``"rev"``
        0 (no reversal inside the window) or 1 (a reversal inside). For a map whose branch at
        each point is one of those enumerated: the enclosure is then that branch's.
    info : dict, optional
        Filled with ``"q_cand"`` and ``"l_cand"`` ((m,) + shape: the medians' candidates) and
        ``"rev_undecided"`` (whether a reversal may or may not fall inside the window).

    Returns
    -------
    z_next : list
        The n components of z_{k+1}.
    uncovered : numpy.ndarray of bool
        Windows where the box does not decide a branch the enclosure needs decided (a start
        at zero velocity, stiction, the sharp law's switch): nothing is claimed there.
    kinks : numpy.ndarray of bool
        Windows where the box does not decide a branch of a continuous map (the median's
        selection, whether the reversal falls inside the window, the command's limit) and
        ``force`` does not either: the enclosures there are hulls of both branches (of the
        Jacobian: the generalised one).
    """
    m, dt, a, w, K = cs.m, cs.dt, cs.a, cs.w, cs.K
    xs = [z[0]] + list(z[2:])  # x_k, x_{k-1}, ..., x_{k-m}
    q = [(sqr(xs[j]) - sqr(xs[j + 1])) / (2 * dt) for j in range(m)]
    ell = [(xs[j] - xs[j + 1]) / dt for j in range(m)]
    f = force or {}
    xv, cq = median(q, f.get("q"))
    vh, cl = median(ell, f.get("l"))
    def hulled(cand: np.ndarray, key: str) -> np.ndarray:  # undecided and not forced
        out = cand.sum(axis=0) > 1
        return out & ~(np.asarray(f[key]) >= 0) if key in f else out

    kinks = hulled(cq, "q") | hulled(cl, "l")
    wt = t * w
    sn, cn = sin(wt), cos(wt)
    sw = cn if cs.on_reference else vh
    uncovered = np.zeros(np.shape(bounds(sw)[0]), dtype=bool)
    if cs.sharp:
        lo, hi = bounds(sw)
        s: Any = select(lo > 0, hi <= 0, 1.0, 0.0)
        uncovered |= ~((lo > 0) | (hi <= 0))  # the switch may flip inside the box: a jump
    else:
        s = 0.5 * (1.0 + tanh(sw * cs.beta))
    # the constants b + s (f - b), and the numerator with s once: tight over boxes
    b1, b2, b3 = cs.lb
    d1, d2, d3 = (f - b for f, b in zip(cs.lf, cs.lb))
    a3 = a * (a * a)
    num = (b3 + (a * w * b1) * cn - (a * w * w) * sn - K * (xv * vh - (a3 * w * w) * sn * sqr(cn))
           + s * (d3 + (a * w * d1) * cn))
    u = num / (b2 + s * d2)
    if cs.u_max is not None:
        lo, hi = bounds(u)
        um = cs.u_max
        kinks = kinks | ~((hi <= um) | (lo > um)) | ~((lo >= -um) | (hi < -um))
        u = select(hi <= um, lo > um, u, um)        # above the limit: held at it
        lo, hi = bounds(u)
        u = select(lo >= -um, hi < -um, u, -um)     # below: at minus it
    x1, v1, bad, kink = _flow(z[0], z[1], u, dt, cs, f.get("rev"))
    if info is not None:
        info.update(q_cand=cq, l_cand=cl, rev_undecided=kink)
    if "rev" in f:
        kink = kink & ~(np.asarray(f["rev"]) >= 0)
    return [x1, v1, z[0]] + list(z[2:-1]), uncovered | bad, kinks | kink
