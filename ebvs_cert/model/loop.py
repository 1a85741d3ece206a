"""The loop that runs: law (8) with its forward/backward switch on the switched plant.

The paper's linearisation A(t) takes the forward constants throughout. The robot's
plant switches p1, p2 and p3 with the sign of its velocity (p3 jumps by
p3_fwd - p3_bwd = 2.86 m/s^2 at each reversal), and law (8) switches its own copies
of the constants on the sign of the velocity fed back (``switch = "v_hat"``) or of
the orbit's velocity a omega cos(omega t) (``"reference"``). This module gives both
pieces in executable form, with their derivatives:

- :class:`SwitchedLaw`: u(t, xv_hat, v_hat) and its gradient, the constants blended
  by s = (1 + tanh(beta sw)) / 2 (``sharp=False``, as the generated C code does) or
  chosen by the sign of sw (``sharp=True``);
- :class:`WindowFlow`: the plant over one counting window with the command held,
  in closed form (each mode is linear: v(t) = c + (v0 - c) e^{-p1 t}), with the
  exact Jacobian of the end state, the velocity reversal inside the window included;
- :func:`closed_loop_field`: the continuous-time vector field of the plant under law
  (8) with exact feedback (x xdot^2 fed back), for one plant mode, with its Jacobian.

Examples
--------
>>> from ebvs_cert.setup import paper_setup
>>> s = paper_setup()
>>> flow = WindowFlow(s.plant)
>>> x1, v1, J, info = flow(0.0, 0.5, 0.1, 0.005)
>>> info
'forward'
>>> round(v1, 6)
0.503894
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..exceptions import ConfigError
from ..setup import Plant, Setup

__all__ = ["PARAM_NAMES", "law_parameters", "mode_constants", "law_and_gradient", "SwitchedLaw", "WindowFlow",
           "closed_loop_field"]

#: Order of the parameter vector of the parametric law (8) (the generated C code's ``params``).
PARAM_NAMES = ("p1_fwd", "p2_fwd", "p3_fwd", "p1_bwd", "p2_bwd", "p3_bwd", "beta", "a", "omega", "K")


def law_parameters(setup: Setup) -> dict[str, float]:
    """Values of :data:`PARAM_NAMES` for ``setup``.

    Parameters
    ----------
    setup : Setup
        Plant, orbit and gain.

    Returns
    -------
    dict of str to float
        ``{name: value}`` in the order of :data:`PARAM_NAMES`.
    """
    p = setup.plant
    return {"p1_fwd": p.p1_fwd, "p2_fwd": p.p2_fwd, "p3_fwd": p.p3_fwd, "p1_bwd": p.p1_bwd,
            "p2_bwd": p.p2_bwd, "p3_bwd": p.p3_bwd, "beta": p.beta, "a": setup.orbit.a,
            "omega": setup.orbit.omega, "K": setup.control.K}


def mode_constants(plant: Plant, forward: bool) -> tuple[float, float, float]:
    """(p1, p2, p3) of one plant mode.

    Parameters
    ----------
    plant : Plant
        The identified constants.
    forward : bool
        True for the forward mode (v > 0), False for the backward mode.

    Returns
    -------
    tuple of float
        (p1 [1/s], p2 [m/s^2 per duty], p3 [m/s^2]).
    """
    if forward:
        return plant.p1_fwd, plant.p2_fwd, plant.p3_fwd
    return plant.p1_bwd, plant.p2_bwd, plant.p3_bwd


def law_and_gradient(t: float, xv: float, vh: float, p1: float, p2: float, p3: float, a: float, w: float,
                     K: float) -> tuple[float, float, float, float, float, float]:
    """Law (8) with given constants, and its partial derivatives (paper eq. (8)):

        u = (p3 + a omega p1 cos(omega t) - a omega^2 sin(omega t)
             - K (xv_hat v_hat - a^3 omega^2 sin(omega t) cos^2(omega t))) / p2.

    Plain arithmetic (no sympy on the loop models' path); the sampled loop's compiled kernel
    carries the same formula, and tests check both against the symbolic
    :func:`~ebvs_cert.model.control_law.law_expression`.

    Parameters
    ----------
    t : float
        Time [s].
    xv, vh : float
        The fed-back estimates of x xdot [m^2/s] and xdot [m/s].
    p1, p2, p3 : float
        The law's plant constants.
    a, w, K : float
        Orbit amplitude [m], frequency [rad/s] and gain.

    Returns
    -------
    tuple of float
        (u, du/dxv, du/dvh, du/dp1, du/dp2, du/dp3).
    """
    s, c = math.sin(w * t), math.cos(w * t)
    num = p3 + a * w * p1 * c - a * w * w * s - K * (xv * vh - a ** 3 * w * w * s * c * c)
    u = num / p2
    return u, -K * vh / p2, -K * xv / p2, a * w * c / p2, -u / p2, 1.0 / p2


@dataclass(frozen=True)
class SwitchedLaw:
    """Law (8) with its constants switched forward/backward (paper eq. (8)).

    Parameters
    ----------
    setup : Setup
        Plant constants, orbit (a, omega), gain K and ``control.switch``.
    sharp : bool
        Choose the constants by the sign of the switching variable (True), or blend them
        with s = (1 + tanh(beta sw)) / 2 as the generated controller does (False).
    """

    setup: Setup
    """Plant constants, orbit, gain and the switch."""
    sharp: bool = False
    """Sign switch (True) or the tanh blend of the generated code (False)."""
    _c: tuple[float, ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        s = self.setup
        object.__setattr__(self, "_c", (s.orbit.a, s.orbit.omega, s.control.K))

    def switching_variable(self, t: float, v_hat: float) -> float:
        """The quantity whose sign picks the constants: v_hat, or cos(omega t).

        Parameters
        ----------
        t : float
            Time [s].
        v_hat : float
            Velocity fed back [m/s].

        Returns
        -------
        float
        """
        if self.setup.control.switch == "v_hat":
            return v_hat
        return math.cos(self.setup.orbit.omega * t)

    def weight(self, sw: float) -> tuple[float, float]:
        """Forward weight s of the constants and its derivative ds/dsw.

        Parameters
        ----------
        sw : float
            The switching variable.

        Returns
        -------
        tuple of float
            (s, ds/dsw); (1 or 0, 0) for the sharp switch.
        """
        if self.sharp:
            return (1.0 if sw > 0 else 0.0), 0.0
        beta = self.setup.plant.beta
        th = math.tanh(beta * sw)
        return 0.5 * (1.0 + th), 0.5 * beta * (1.0 - th * th)

    def constants(self, s: float) -> tuple[float, float, float]:
        """The law's (p1, p2, p3) at forward weight s.

        Parameters
        ----------
        s : float
            Forward weight in [0, 1].

        Returns
        -------
        tuple of float
        """
        pf = mode_constants(self.setup.plant, True)
        pb = mode_constants(self.setup.plant, False)
        return tuple(s * f + (1 - s) * b for f, b in zip(pf, pb))  # type: ignore[return-value]

    def __call__(self, t: float, xv_hat: float, v_hat: float) -> tuple[float, np.ndarray]:
        """The command and its gradient in the fed-back estimates.

        Parameters
        ----------
        t : float
            Time [s] of the command.
        xv_hat : float
            Estimate of x xdot [m^2/s].
        v_hat : float
            Estimate of xdot [m/s].

        Returns
        -------
        u : float
            The duty cycle.
        grad : numpy.ndarray
            (du/dxv_hat, du/dv_hat), the switch's own slope included (tanh blend on v_hat).
        """
        sw = self.switching_variable(t, v_hat)
        s, ds = self.weight(sw)
        p = self.constants(s)
        g = law_and_gradient(t, xv_hat, v_hat, *p, *self._c)
        u = g[0]
        du = np.array([g[1], g[2]], dtype=float)
        if ds and self.setup.control.switch == "v_hat":
            pl = self.setup.plant
            dp = (pl.p1_fwd - pl.p1_bwd, pl.p2_fwd - pl.p2_bwd, pl.p3_fwd - pl.p3_bwd)
            du[1] += ds * (g[3] * dp[0] + g[4] * dp[1] + g[5] * dp[2])
        return float(u), du


def _mode_flow(x0: float, v0: float, u: float, h: float, p: tuple[float, float, float]):
    """End state of one linear mode after h, and its Jacobian in (x0, v0, u)."""
    p1, p2, p3 = p
    c = (p2 * u - p3) / p1
    e = math.exp(-p1 * h)
    x1 = x0 + c * h + (v0 - c) * (1.0 - e) / p1
    v1 = c + (v0 - c) * e
    dc_du = p2 / p1
    J = np.array([[1.0, (1.0 - e) / p1, dc_du * (h - (1.0 - e) / p1)],
                  [0.0, e, dc_du * (1.0 - e)]])
    return x1, v1, J


@dataclass(frozen=True)
class WindowFlow:
    """The plant over one window of constant command, in closed form, with its Jacobian.

    Each mode is linear, xddot = -p1 v + p2 u - p3, so v(t) = c + (v0 - c) e^{-p1 t}
    with c = (p2 u - p3) / p1. The velocity crosses zero at most once in a window (it
    approaches c monotonically); at the crossing the constants switch (sharp plant).
    Differentiating through the crossing time gives the jump (saltation) of the
    variational equation automatically.

    Parameters
    ----------
    plant : Plant
        The identified forward and backward constants.
    """

    plant: Plant
    """The identified constants."""

    def __call__(self, x0: float, v0: float, u: float, h: float) -> tuple[float, float, np.ndarray, str]:
        """Integrate one window.

        Parameters
        ----------
        x0, v0 : float
            State at the window's start [m, m/s].
        u : float
            The held command (duty).
        h : float
            Window length [s].

        Returns
        -------
        x1, v1 : float
            State at the window's end.
        J : numpy.ndarray
            (2, 3) Jacobian of (x1, v1) in (x0, v0, u).
        info : str
            ``forward`` / ``backward`` (no reversal), ``forward->backward`` /
            ``backward->forward`` (a reversal inside), or ``stuck`` (the velocity reaches
            zero and friction holds the car: the map is not differentiable there).
        """
        if v0 == 0.0:
            raise ConfigError("a window must not start exactly at zero velocity")
        fwd = v0 > 0
        p = mode_constants(self.plant, fwd)
        p1, p2, p3 = p
        c = (p2 * u - p3) / p1
        if (c > 0) == fwd or c == 0.0:  # approaches c without crossing zero
            x1, v1, J = _mode_flow(x0, v0, u, h, p)
            return x1, v1, J, "forward" if fwd else "backward"
        ratio = -c / (v0 - c)  # e^{-p1 tau} at the crossing, in (0, 1)
        tau = -math.log(ratio) / p1
        if tau >= h:
            x1, v1, J = _mode_flow(x0, v0, u, h, p)
            return x1, v1, J, "forward" if fwd else "backward"
        # crossing: xc = x0 + c tau + v0 / p1 (since 1 - e^{-p1 tau} = v0 / (v0 - c))
        dc_du = p2 / p1
        dtau = np.array([0.0, 1.0 / (p1 * (v0 - c)), -dc_du * v0 / (p1 * c * (v0 - c))])
        # d tau / d(x0, v0, u): tau = (ln(v0 - c) - ln(-c)) / p1
        xc = x0 + c * tau + v0 / p1
        dxc = np.array([1.0, 1.0 / p1, dc_du * tau]) + c * dtau
        q = mode_constants(self.plant, not fwd)
        cq = (q[1] * u - q[2]) / q[0]
        if (cq > 0) == fwd or cq == 0.0:  # the other mode pushes back: static friction holds it
            return xc, 0.0, np.vstack([dxc, np.zeros(3)]), "stuck"
        r = h - tau
        x1, v1, J2 = _mode_flow(xc, 0.0, u, r, q)
        # v' at the start of the second piece: the second mode's acceleration at v = 0
        acc2 = q[1] * u - q[2]
        # d(x1, v1) = J2[:, 0] dxc + J2[:, 2] du - (d/dr of the flow) dtau, d/dr = (v(r), v'(r))
        dflow_dr = np.array([v1, -q[0] * v1 + acc2])
        J = np.outer(J2[:, 0], dxc) - np.outer(dflow_dr, dtau)
        J[:, 2] += J2[:, 2]
        return x1, v1, J, "forward->backward" if fwd else "backward->forward"


def closed_loop_field(setup: Setup, t: float, y: np.ndarray, forward: bool, law_forward: bool | None,
                      with_input: bool = False) -> Any:
    """Vector field of the plant in one mode under law (8) with exact feedback, and its Jacobian.

    Parameters
    ----------
    setup : Setup
        Plant, orbit and gain.
    t : float
        Time [s].
    y : numpy.ndarray
        State (x [m], v [m/s]).
    forward : bool
        The plant's mode (the sign of v).
    law_forward : bool or None
        The law's constants: forward (True), backward (False), or None for the tanh
        blend of ``switch`` evaluated at (t, v) with its slope.
    with_input : bool
        Also return the input matrix of additive errors in the fed-back (x xdot, xdot).

    Returns
    -------
    f : numpy.ndarray
        (v, xddot).
    Df : numpy.ndarray
        (2, 2) Jacobian in (x, v).
    Bf : numpy.ndarray
        (2, 2) Jacobian in the errors of (xv_hat, v_hat) (only with ``with_input``).
    """
    x, v = float(y[0]), float(y[1])
    p1, p2, p3 = mode_constants(setup.plant, forward)
    law = SwitchedLaw(setup, sharp=law_forward is not None)
    if law_forward is None:
        u, g = law(t, x * v, v)
    else:
        pl = law.constants(1.0 if law_forward else 0.0)
        gg = law_and_gradient(t, x * v, v, *pl, setup.orbit.a, setup.orbit.omega, setup.control.K)
        u = gg[0]
        g = np.array([gg[1], gg[2]])
    acc = -p1 * v + p2 * u - p3
    du_dx = g[0] * v
    du_dv = g[0] * x + g[1]
    Df = np.array([[0.0, 1.0], [p2 * du_dx, -p1 + p2 * du_dv]])
    if with_input:
        return np.array([v, acc]), Df, np.array([[0.0, 0.0], [p2 * g[0], p2 * g[1]]])
    return np.array([v, acc]), Df
