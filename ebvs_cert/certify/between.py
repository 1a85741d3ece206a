"""The sampled loop between its window instants: the motion inside each window, bounded.

The sampled certificate proves the decay of the state z_k at the window instants t_k. Inside
window k the command u_k is held and the plant moves in closed form, so the deviation of
(x, v) from the orbit at t_k + tau, 0 <= tau <= dt, is, to first order,

    d(x, v)(t_k + tau) = S_z(tau) (dx_k, dv_k) + S_u(tau) du_k,   du_k = g_k . dz_k + h_k . e_k,

with S the sensitivities of the window's flow over tau (:class:`~ebvs_cert.model.loop.WindowFlow`
over the window's first tau seconds), g_k the command's gradient in the state and h_k in the
estimation errors e_k. d x / d x0 = 1 and d v / d x0 = 0 throughout. Each of the four other
sensitivities is, on each smooth piece of the window (before and after a velocity reversal),
a sum of at most two functions monotone in tau, so the range of its values over the whole
window lies between the values at the piece's ends (:func:`window_sensitivity_ranges`): a
bound for every instant of the window, not a sample of them.

From these, :func:`between_instants` gives

- ``gain``: max_k sup_tau ||E_k(tau)||_2, E_k(tau) the (2, n) map from dz_k to d(x, v)(t_k + tau),
  bounded by the spectral norm of the entrywise bound of its interval matrix; with the
  certificate's ||dz_k|| <= kappa e^{-alpha (t_k - t_0)} ||dz_0|| this gives
  ||d(x, v)(t)|| <= kappa_between e^{-alpha (t - t_0)} ||dz_0|| for every t >= t_0, where
  kappa_between = kappa gain e^{alpha dt};
- ``position_upper``: a bound on the asymptotic worst case of |x - x*| at every instant,
  from the worst cases of |dx|, |dv| at the window instants (the peak sums) and the command's
  deviation: sup |dx(t_k + tau)| <= X + s_v V + s_u U_k.

Examples
--------
>>> from ebvs_cert.setup import paper_setup
>>> r = window_sensitivity_ranges(paper_setup().plant, 0.0, 0.5, 0.1, 0.005)
>>> bool(r[0, 0] == 0.0 and 0.0049 < r[0, 1] < 0.005)  # dx/dv0 grows from 0 to about dt
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..exceptions import ConfigError
from ..model.loop import mode_constants
from ..setup import Plant
from .sampled import SampledLoop, SampledOrbit

__all__ = ["window_sensitivity_ranges", "BetweenInstants", "between_instants", "orbit_position_peak",
           "SENSITIVITIES"]

#: The rows of :func:`window_sensitivity_ranges`.
SENSITIVITIES = ("dx/dv0", "dx/du", "dv/dv0", "dv/du")


def _span(*ends: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """Interval sum of the ranges of monotone terms, each given by its values at a piece's ends:
    (..., 2) [lo, hi]."""
    lo = sum(np.minimum(a, b) for a, b in ends)
    hi = sum(np.maximum(a, b) for a, b in ends)
    return np.stack(np.broadcast_arrays(lo, hi), axis=-1)


def _mode_piece(p1: np.ndarray, p2: np.ndarray, tau: np.ndarray) -> list[np.ndarray]:
    """The four sensitivities of one mode from its start over [0, tau], each (..., 2):
    dx/dv0 = (1 - e)/p1, dx/du = dc_du (s - (1 - e)/p1), dv/dv0 = e, dv/du = dc_du (1 - e),
    e = e^{-p1 s}, each monotone in s."""
    e = np.exp(-p1 * tau)
    phi = (1.0 - e) / p1
    dc_du = p2 / p1
    zero = np.zeros_like(tau)
    return [_span((zero, phi)), _span((zero, dc_du * (tau - phi))), _span((np.ones_like(tau), e)),
            _span((zero, dc_du * (1.0 - e)))]


def _first_mode(plant: Plant, v0: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, ...]:
    """Per window: the mode it starts in (fwd), that mode's and the other's constants, the
    velocity c the first mode approaches and the time tau_r it reaches zero (inf: never),
    as in :class:`~ebvs_cert.model.loop.WindowFlow`."""
    fwd = v0 > 0
    pf, pb = mode_constants(plant, True), mode_constants(plant, False)
    p1, p2, p3 = (np.where(fwd, f, b) for f, b in zip(pf, pb))
    q1, q2, q3 = (np.where(fwd, b, f) for f, b in zip(pf, pb))
    c = (p2 * u - p3) / p1
    crosses = ~(((c > 0) == fwd) | (c == 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        tau = np.where(crosses, -np.log(np.where(crosses, -c / (v0 - c), 1.0)) / p1, np.inf)
    return fwd, p1, p2, p3, q1, q2, q3, c, tau


def window_sensitivity_ranges(plant: Plant, x0: Any, v0: Any, u: Any, h: float) -> np.ndarray:
    """Ranges over tau in [0, h] of the flow's sensitivities dx/dv0, dx/du, dv/dv0, dv/du.

    The same pieces as :class:`~ebvs_cert.model.loop.WindowFlow`: one mode when the velocity
    does not reach zero within h; else the first mode up to the reversal time tau_r, then the
    other mode from rest (its sensitivities carry the reversal time's, d tau_r), or the car
    held by static friction. On each piece every sensitivity is a sum of at most two terms
    monotone in tau, so its values lie in the interval sum of the terms' end values.

    Parameters
    ----------
    plant : Plant
        The identified constants.
    x0, v0 : float or numpy.ndarray
        State at the window's start [m, m/s] (v0 != 0), one value or one per window (x0 does
        not enter: d x / d x0 = 1 throughout).
    u : float or numpy.ndarray
        The held command.
    h : float
        Window length [s].

    Returns
    -------
    numpy.ndarray
        (4, 2), or (K, 4, 2) for K windows: [lo, hi] of each of :data:`SENSITIVITIES`.

    Raises
    ------
    ConfigError
        If a v0 is zero (the window's flow is not defined there).
    """
    scalar = np.ndim(v0) == 0 and np.ndim(u) == 0
    v0 = np.atleast_1d(np.asarray(v0, dtype=float))
    u = np.broadcast_to(np.asarray(u, dtype=float), v0.shape)
    if np.any(v0 == 0.0):
        raise ConfigError("a window must not start exactly at zero velocity")
    fwd, p1, p2, _, q1, q2, q3, c, tau = _first_mode(plant, v0, u)
    rev = tau < h
    t1 = np.minimum(tau, h)
    out = np.stack(_mode_piece(p1, p2, t1), axis=-2)  # (K, 4, 2): the whole window, or up to tau_r
    if np.any(rev):
        i = np.flatnonzero(rev)
        p1r, v0r, cr, tr, ur = p1[i], v0[i], c[i], tau[i], u[i]
        dc_du = p2[i] / p1r
        dtau1 = 1.0 / (p1r * (v0r - cr))                   # d tau_r / d v0
        dtau2 = -dc_du * v0r / (p1r * cr * (v0r - cr))     # d tau_r / d u
        dxc1, dxc2 = 1.0 / p1r + cr * dtau1, dc_du * tr + cr * dtau2
        cq = (q2[i] * ur - q3[i]) / q1[i]
        stuck = ((cq > 0) == fwd[i]) | (cq == 0.0)
        s = h - tr                                          # the second piece: s in [0, h - tau_r]
        e = np.exp(-q1[i] * s)
        v2 = np.where(stuck, 0.0, cq * (1.0 - e))          # its velocity, monotone in s
        a2 = np.where(stuck, 0.0, q1[i] * cq * e)          # its acceleration, monotone in s
        a20 = np.where(stuck, 0.0, q1[i] * cq)
        dcq_du = np.where(stuck, 0.0, q2[i] / q1[i])
        psi = dcq_du * (s - (1.0 - e) / q1[i])
        zero = np.zeros_like(s)
        second = np.stack([
            _span((dxc1, dxc1 - v2 * dtau1)),                                   # dx/dv0 = dxc1 - v2 dtau1
            _span((dxc2, dxc2), (zero, psi), (zero, -v2 * dtau2)),              # dx/du = dxc2 + psi - v2 dtau2
            _span((-a20 * dtau1, -a2 * dtau1)),                                 # dv/dv0 = -a2 dtau1
            _span((zero, dcq_du * (1.0 - e)), (-a20 * dtau2, -a2 * dtau2)),     # dv/du
        ], axis=-2)
        out[i, :, 0] = np.minimum(out[i, :, 0], second[..., 0])
        out[i, :, 1] = np.maximum(out[i, :, 1], second[..., 1])
    return out[0] if scalar else out


@dataclass(frozen=True)
class BetweenInstants:
    """Bounds on the motion of the sampled loop inside its windows (at one grid phase)."""

    gain: float
    """max_k sup_tau ||E_k(tau)||_2: ||d(x, v)(t_k + tau)|| <= gain ||dz_k|| (>= 1)."""
    kappa: float | None
    """kappa e^{alpha dt} gain: ||d(x, v)(t)|| <= kappa e^{-alpha (t - t_0)} ||dz_0|| for every t
    (None without a certificate)."""
    position_upper: float | None
    """Upper bound of the asymptotic worst case of |x - x*| at every instant [m] (None without
    the radii at the window instants)."""
    dx_dv0_max: float
    """The largest |dx/dv0| inside a window [s] (about dt)."""
    dx_du_max: float
    """The largest |dx/du| inside a window [m per duty]."""
    phase: float
    """The grid phase of the orbit [s]."""

    def to_dict(self) -> dict[str, Any]:
        """Plain data.

        Returns
        -------
        dict
        """
        return dict(self.__dict__)


def between_instants(loop: SampledLoop, orbit: SampledOrbit, kappa: float | None = None,
                     alpha: float | None = None, x_peak: float | None = None, v_peak: float | None = None,
                     d: np.ndarray | None = None) -> BetweenInstants:
    """The motion inside the windows of a sampled orbit: transient constant and worst-case |x|.

    Parameters
    ----------
    loop : SampledLoop
        The loop the orbit belongs to.
    orbit : SampledOrbit
        Its periodic orbit at one grid phase.
    kappa, alpha : float, optional
        The certificate at the window instants (||dz_k|| <= kappa e^{-alpha (t_k - t_j)} ||dz_j||);
        without them ``kappa`` of the result is None.
    x_peak, v_peak : float, optional
        Upper bounds of the asymptotic worst cases of |dx| and |dv| at the window instants
        (``position_upper`` and ``velocity_upper`` of
        :func:`~ebvs_cert.certify.loop_models.discrete_peak_gain` for the error bounds ``d``);
        without them ``position_upper`` of the result is None.
    d : numpy.ndarray, optional
        (2,) bounds of the errors of (xv_hat, v_hat) fed back in each window.

    Returns
    -------
    BetweenInstants
    """
    dt, n = loop.setup.control.dt, loop.n
    if orbit.du is None or orbit.dud is None:
        raise ConfigError("the orbit carries no command gradients (SampledLoop.analyse gives them)")
    z, du, dud = orbit.z, orbit.du, orbit.dud
    r = window_sensitivity_ranges(loop.setup.plant, z[:, 0], z[:, 1], orbit.u, dt)  # (N, 4, 2)
    # E_k(tau) = [dS/d(x0, v0)] + dS/du du_k^T entrywise as intervals: rows x and v, columns of dz
    lo = np.zeros((len(z), 2, n))
    hi = np.zeros((len(z), 2, n))
    for row, s_u in ((0, r[:, 1]), (1, r[:, 3])):
        a, b = s_u[:, :1] * du, s_u[:, 1:] * du
        lo[:, row], hi[:, row] = np.minimum(a, b), np.maximum(a, b)
    lo[:, 0, 0] += 1.0
    hi[:, 0, 0] += 1.0
    lo[:, 0, 1] += r[:, 0, 0]
    hi[:, 0, 1] += r[:, 0, 1]
    lo[:, 1, 1] += r[:, 2, 0]
    hi[:, 1, 1] += r[:, 2, 1]
    M = np.maximum(np.abs(lo), np.abs(hi))  # |E_k(tau)| <= M_k entrywise, so ||E_k(tau)||_2 <= ||M_k||_2
    S = M @ M.transpose(0, 2, 1)            # (N, 2, 2): ||M_k||_2^2 = lambda_max(S_k), in closed form
    half_tr, half_gap = 0.5 * (S[:, 0, 0] + S[:, 1, 1]), 0.5 * (S[:, 0, 0] - S[:, 1, 1])
    lam = half_tr + np.sqrt(half_gap ** 2 + S[:, 0, 1] ** 2)
    gain = max(1.0, float(np.sqrt(lam.max())) * (1.0 + 1e-12))  # the closed form's rounding, outward
    sv, su = np.max(np.abs(r[:, 0]), axis=1), np.max(np.abs(r[:, 1]), axis=1)
    pos = None
    if x_peak is not None and v_peak is not None and d is not None:
        zpeak = np.full(n, float(x_peak))  # the delayed positions peak as the position does
        zpeak[1] = float(v_peak)
        U = np.abs(du) @ zpeak + np.abs(dud) @ np.asarray(d, float)  # the command's deviation, per window
        pos = float(x_peak) + float(np.max(sv * float(v_peak) + su * U))
    kb = None if kappa is None or alpha is None else float(kappa) * gain * math.exp(float(alpha) * dt)
    return BetweenInstants(gain, kb, pos, float(sv.max()), float(su.max()), float(orbit.phase))


def orbit_position_peak(loop: SampledLoop, orbit: SampledOrbit) -> float:
    """The largest |x| of the orbit at every instant, inside the windows included [m].

    Within a window the position is monotone on each piece (the velocity keeps its sign until
    a reversal), so the extremes are at the window's ends and at the reversal, where the
    first piece ends at x0 + c tau_r + v0 / p1 (:class:`~ebvs_cert.model.loop.WindowFlow`).

    Parameters
    ----------
    loop : SampledLoop
        The loop the orbit belongs to.
    orbit : SampledOrbit
        Its periodic orbit at one grid phase.

    Returns
    -------
    float
    """
    x0, v0, u = orbit.z[:, 0], orbit.z[:, 1], orbit.u
    dt = loop.setup.control.dt
    _, p1, _, _, _, _, _, c, tau = _first_mode(loop.setup.plant, v0, u)
    rev = tau < dt
    xc = np.where(rev, x0 + c * np.where(rev, tau, 0.0) + v0 / p1, x0)
    ends = np.abs(np.concatenate([x0, np.roll(x0, -1)]))  # the next window starts where this one ends
    return float(max(ends.max(), np.abs(xc).max()))
