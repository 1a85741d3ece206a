"""The sampled loop as the simulator and the robot run it: windows, median, held command.

Per window k, t_k = phi + k dt (phi: the grid's phase relative to the orbit), the
counts measure window averages; for exact counts

    q_k = (x_k^2 - x_{k-1}^2) / (2 dt)   (of x xdot),     l_k = (x_k - x_{k-1}) / dt   (of xdot),

the estimates are the medians of the last m of each, the command
u_k = law(t_k, median q, median l) is held over [t_k, t_k + dt], and the plant
switches its constants with the sign of its velocity. The state at t_k is
z_k = (x_k, v_k, x_{k-1}, ..., x_{k-m}); over one orbit period T = N dt the map
z_k -> z_{k+N} is a periodic discrete-time system. Its fixed point is the loop's
orbit, the product of the window Jacobians its lifted monodromy, whose spectral
radius gives the exact rate at that phase.

The median of m windows, linearised, selects the middle window at each phase; where
two windows tie on the orbit the map is not differentiable and the result says so.

Examples
--------
>>> from ebvs_cert.setup import paper_setup
>>> loop = SampledLoop(paper_setup().replace(control={"switch": "reference"}))
>>> r = loop.analyse(phase=0.001)
>>> 0.05 < r.rate < 0.2
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..exceptions import CertificationError, ConfigError
from ..model.loop import SwitchedLaw, WindowFlow
from ..setup import Plant, Setup
from .discrete import discrete_monodromy
from .sampled_kernel import (
    HIGH_GAIN_ZONE,
    MAX_MEDIAN,
    SATURATED,
    STUCK,
    TIE_L,
    TIE_Q,
    ZERO_VELOCITY,
    period_map,
)

__all__ = ["SampledLoop", "SampledOrbit", "PERIOD_TOL"]

#: How close N dt must be to the orbit's period for the loop to be periodic [relative].
PERIOD_TOL = 1e-9
#: Relative closeness of two window values that counts as a tie of the median.
TIE_TOL = 1e-9
#: |beta v_hat| below which the tanh switch of law (8) is in its high-gain zone.
HIGH_GAIN = 3.0
#: Newton iterations and tolerance for the orbit's fixed point.
NEWTON_STEPS = 30
NEWTON_TOL = 1e-12
#: Orbit periods simulated before Newton starts.
WARMUP_PERIODS = 4


@dataclass(frozen=True)
class SampledOrbit:
    """The periodic orbit of the sampled loop at one phase, with its lifted linearisation."""

    phase: float
    """Offset phi [s] of the window grid: t_k = phi + k dt."""
    t: np.ndarray
    """(N,) window instants of one period [s]."""
    z: np.ndarray
    """(N, n) the state at each instant: x, v, then the m previous positions."""
    u: np.ndarray
    """(N,) the held command of each window."""
    A: np.ndarray
    """(N, n, n) the Jacobian of each window's map."""
    B: np.ndarray
    """(N, n, 2) the Jacobian of each window's map in the errors of (xv_hat, v_hat)."""
    multipliers: np.ndarray
    """Eigenvalues of the lifted monodromy, largest modulus first."""
    rate: float
    """Exact rate -ln rho(M) / T [1/s] at this phase."""
    residual: float
    """|F^N(z*) - z*| of the fixed point found."""
    notes: tuple[str, ...] = field(default=())
    """What the model does not cover here: median ties, stiction, the switch's high-gain zone."""
    selected: np.ndarray | None = field(default=None, repr=False)
    """(N, 2) the windows the medians of x xdot and xdot selected at each instant (0: the newest)."""
    du: np.ndarray | None = field(default=None, repr=False)
    """(N, n) the gradient of each window's command in the state (zero where it saturates)."""
    dud: np.ndarray | None = field(default=None, repr=False)
    """(N, 2) the gradient of each window's command in the errors of (xv_hat, v_hat)."""

    @property
    def amplitude(self) -> float:
        """Half the peak-to-peak position over the period [m]."""
        return 0.5 * float(self.z[:, 0].max() - self.z[:, 0].min())

    @property
    def center(self) -> float:
        """Mid-range position of the orbit [m]."""
        return 0.5 * float(self.z[:, 0].max() + self.z[:, 0].min())

    def to_dict(self) -> dict[str, Any]:
        """The orbit's summary (arrays left out).

        Returns
        -------
        dict
        """
        return {"phase": self.phase, "rate": self.rate, "multipliers_abs": np.abs(self.multipliers).tolist(),
                "amplitude": self.amplitude, "center": self.center, "residual": self.residual,
                "notes": list(self.notes)}


@dataclass(frozen=True)
class SampledLoop:
    """The sampled closed loop of a setup (window ``control.dt``, median of ``median`` windows).

    Parameters
    ----------
    setup : Setup
        Plant, orbit, gain, window and the law's switch.
    median : int
        Number of windows in the median (odd).
    sharp_law : bool
        Switch the law's constants by sign (True) instead of the tanh blend the generated
        controller uses (False).
    law_plant : Plant, optional
        The constants (and ``beta``) law (8) is built with, when they differ from the plant's:
        ``setup.plant`` is then the true plant the car follows and ``law_plant`` the model the
        controller was designed on (a plant-parameter error). None (default): the law uses
        ``setup.plant``, as everywhere else.
    """

    setup: Setup
    """Plant, orbit, gain, window and switch."""
    median: int = 3
    """Windows in the median (odd)."""
    sharp_law: bool = False
    """Sign switch of the law's constants instead of the generated code's tanh blend."""
    law_plant: Plant | None = None
    """The law's constants when they are not the plant's (None: ``setup.plant``)."""

    _law: SwitchedLaw = field(init=False, repr=False, compare=False)
    _flow: WindowFlow = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (isinstance(self.median, int) and self.median >= 1 and self.median % 2 == 1):
            raise ConfigError(f"the median length must be an odd integer >= 1, got {self.median!r}")
        if self.median > MAX_MEDIAN:
            raise ConfigError(f"the sampled loop's certificate takes medians of up to {MAX_MEDIAN} windows, "
                              f"got {self.median}")
        if self.law_plant == self.setup.plant:  # the same constants: the one-plant loop (the compiled map)
            object.__setattr__(self, "law_plant", None)
        object.__setattr__(self, "_law", SwitchedLaw(self._law_setup, sharp=self.sharp_law))
        object.__setattr__(self, "_flow", WindowFlow(self.setup.plant))

    @property
    def _law_setup(self) -> Setup:
        """The setup law (8) is built from (the plant replaced by ``law_plant`` when given)."""
        return self.setup if self.law_plant is None else self.setup.replace(plant=self.law_plant)

    @property
    def n(self) -> int:
        """State dimension m + 2."""
        return self.median + 2

    @property
    def steps(self) -> int:
        """Windows per orbit period, N = T / dt.

        Raises
        ------
        CertificationError
            When dt does not divide the period: the sampled loop is then not periodic.
        """
        T, dt = self.setup.orbit.period, self.setup.control.dt
        N = round(T / dt)
        if N < 1 or abs(N * dt - T) > PERIOD_TOL * T:
            raise CertificationError(
                f"the window dt = {dt} s does not divide the orbit's period T = {T:.9g} s "
                f"(T / dt = {T / dt:.6f}): the sampled loop is not periodic, so it has no Floquet rate; "
                f"choose dt = T / N, e.g. {T / max(N, 1):.9g} s")
        return N

    def command(self, t: float, z: np.ndarray) -> tuple[float, np.ndarray, np.ndarray, list[str]]:
        """The command of the window starting at t_k: window averages, medians, law (8).

        Parameters
        ----------
        t : float
            The window instant t_k [s].
        z : numpy.ndarray
            (n,) the state at t_k.

        Returns
        -------
        u : float
            The command held over the window.
        du : numpy.ndarray
            (n,) its gradient in z (zero where it saturates).
        dud : numpy.ndarray
            (2,) its gradient in additive errors of (xv_hat, v_hat).
        notes : list of str
            Ties of the median, the switch's high-gain zone, saturation (empty when none).
        """
        m, n, dt = self.median, self.n, self.setup.control.dt
        xs = [float(z[0])] + [float(v) for v in z[2:]]  # x_k, x_{k-1}, ..., x_{k-m}
        q = [(xs[j] * xs[j] - xs[j + 1] * xs[j + 1]) / (2 * dt) for j in range(m)]
        ell = [(xs[j] - xs[j + 1]) / dt for j in range(m)]
        notes = []
        oq = sorted(range(m), key=q.__getitem__)
        ol = sorted(range(m), key=ell.__getitem__)
        iq, il = oq[m // 2], ol[m // 2]
        for name, w, o in (("x xdot", q, oq), ("xdot", ell, ol)):
            scale = max(1e-12, max(abs(v) for v in w))
            if any(w[o[j + 1]] - w[o[j]] <= TIE_TOL * scale for j in range(m - 1)):
                notes.append(f"median tie in {name} at t = {t:.6f} s")
        u, g = self._law(t, q[iq], ell[il])
        if not self.sharp_law and self.setup.control.switch == "v_hat" \
                and abs(self._law_setup.plant.beta * ell[il]) < HIGH_GAIN:
            notes.append(f"v_hat in the tanh switch's high-gain zone (|beta v_hat| < {HIGH_GAIN:g}) at t = {t:.6f} s")

        def pos(j: int) -> int:  # index of x_{k-j} in z
            return 0 if j == 0 else 1 + j

        du = np.zeros(n)
        du[pos(iq)] += g[0] * xs[iq] / dt
        du[pos(iq + 1)] -= g[0] * xs[iq + 1] / dt
        du[pos(il)] += g[1] / dt
        du[pos(il + 1)] -= g[1] / dt
        dud = np.array([g[0], g[1]])
        u_max = self.setup.control.u_max
        if u_max is not None and abs(u) > u_max:
            u, du, dud = math.copysign(u_max, u), np.zeros(n), np.zeros(2)
            notes.append(f"command saturated at t = {t:.6f} s")
        return u, du, dud, notes

    def step(self, t: float, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, list[str]]:
        """One window of the loop: estimates, median, command, plant.

        Parameters
        ----------
        t : float
            The window instant t_k [s].
        z : numpy.ndarray
            (n,) the state at t_k.

        Returns
        -------
        z_next : numpy.ndarray
            State at t_k + dt.
        A : numpy.ndarray
            (n, n) Jacobian of the map.
        B : numpy.ndarray
            (n, 2) Jacobian in additive errors of (xv_hat, v_hat).
        u : float
            The command held over the window.
        notes : list of str
            Ties of the median, stiction, high-gain switch (empty when none).
        """
        n, dt = self.n, self.setup.control.dt
        u, du, dud, notes = self.command(t, z)
        if z[1] == 0.0:
            raise CertificationError(f"the orbit starts a window at zero velocity (t = {t:.6f} s)")
        x1, v1, Jw, info = self._flow(float(z[0]), float(z[1]), u, dt)
        if info == "stuck":
            notes.append(f"static friction holds the car in the window at t = {t:.6f} s")
        z1 = np.empty(n)
        z1[0], z1[1], z1[2] = x1, v1, z[0]
        z1[3:] = z[2:-1]
        A = np.zeros((n, n))
        A[:2, 0] += Jw[:, 0]
        A[:2, 1] += Jw[:, 1]
        A[:2, :] += np.outer(Jw[:, 2], du)
        A[2, 0] = 1.0
        for j in range(3, n):
            A[j, j - 1] = 1.0
        B = np.zeros((n, 2))
        B[:2, :] = np.outer(Jw[:, 2], dud)
        return z1, A, B, u, notes

    def _period_map(self, phase: float, z: np.ndarray):
        """The N windows of one period from z at t_0 = phase (the compiled step)."""
        st, c, pl = self.setup, self.setup.control, self.setup.plant
        pf = np.array([pl.p1_fwd, pl.p2_fwd, pl.p3_fwd])
        pb = np.array([pl.p1_bwd, pl.p2_bwd, pl.p3_bwd])
        lp = self._law_setup.plant  # the law's constants: the plant's, or law_plant's
        lf = np.array([lp.p1_fwd, lp.p2_fwd, lp.p3_fwd])
        lb = np.array([lp.p1_bwd, lp.p2_bwd, lp.p3_bwd])
        zN, zs, As, Bs, us, flags, sel, dus, duds = period_map(
            float(phase), np.asarray(z, float), self.steps, c.dt, self.median, pf, pb, st.orbit.a, st.orbit.omega,
            c.K, lp.beta, c.switch == "reference", self.sharp_law, -1.0 if c.u_max is None else c.u_max, TIE_TOL,
            HIGH_GAIN, lf, lb)
        t = phase + c.dt * np.arange(len(flags))
        bad = np.flatnonzero(flags & ZERO_VELOCITY)
        if bad.size:
            raise CertificationError(f"the orbit starts a window at zero velocity (t = {t[bad[0]]:.6f} s)")
        notes = []
        for k in np.flatnonzero(flags):
            f, tk = int(flags[k]), float(t[k])
            if f & TIE_Q:
                notes.append(f"median tie in x xdot at t = {tk:.6f} s")
            if f & TIE_L:
                notes.append(f"median tie in xdot at t = {tk:.6f} s")
            if f & HIGH_GAIN_ZONE:
                notes.append(f"v_hat in the tanh switch's high-gain zone (|beta v_hat| < {HIGH_GAIN:g}) "
                             f"at t = {tk:.6f} s")
            if f & SATURATED:
                notes.append(f"command saturated at t = {tk:.6f} s")
            if f & STUCK:
                notes.append(f"static friction holds the car in the window at t = {tk:.6f} s")
        return zN, zs, As, Bs, us, notes, sel, dus, duds

    def initial_state(self, phase: float) -> np.ndarray:
        """The paper's orbit x* = a sin(omega t) sampled at the grid: a starting guess.

        Parameters
        ----------
        phase : float
            Grid offset phi [s].

        Returns
        -------
        numpy.ndarray
        """
        a, w, dt = self.setup.orbit.a, self.setup.orbit.omega, self.setup.control.dt
        z = np.empty(self.n)
        z[0], z[1] = a * math.sin(w * phase), a * w * math.cos(w * phase)
        z[2:] = a * np.sin(w * (phase - dt * np.arange(1, self.median + 1)))
        return z

    def analyse(self, phase: float = 0.0, z0: np.ndarray | None = None) -> SampledOrbit:
        """The loop's periodic orbit at a phase, its lifted monodromy and exact rate.

        Parameters
        ----------
        phase : float
            Grid offset phi [s] (t_k = phi + k dt).
        z0 : numpy.ndarray, optional
            Starting guess (default: the paper's orbit sampled at the grid).

        Returns
        -------
        SampledOrbit

        Raises
        ------
        CertificationError
            When dt does not divide the period, or no periodic orbit is found (the loop
            diverges or Newton does not converge).
        """
        z = self.initial_state(phase) if z0 is None else np.asarray(z0, float)
        for _ in range(WARMUP_PERIODS if z0 is None else 0):
            z = self._period_map(phase, z)[0]
            if not np.all(np.isfinite(z)) or abs(z[0]) > 10:
                raise CertificationError("the sampled loop diverges from the paper's orbit: no periodic orbit")
        res = math.inf
        for _ in range(NEWTON_STEPS):
            zN, zs, As, Bs, us, notes, sel, _, _ = self._period_map(phase, z)
            F = zN - z
            res = float(np.max(np.abs(F)))
            if res < NEWTON_TOL:
                break
            M = discrete_monodromy(list(As))
            try:
                z = z - np.linalg.solve(M - np.eye(self.n), F)
            except np.linalg.LinAlgError as exc:
                raise CertificationError(f"the orbit's Newton step is singular ({exc})") from exc
        else:
            if res > 1e-8:
                raise CertificationError(f"no periodic orbit found at phase {phase}: residual {res:.3g}")
        zN, zs, As, Bs, us, notes, sel, dus, duds = self._period_map(phase, z)
        M = discrete_monodromy(list(As))
        mult = np.linalg.eigvals(M)
        mult = mult[np.argsort(-np.abs(mult))]
        rho = float(np.abs(mult[0]))
        T = self.setup.orbit.period
        rate = math.inf if rho == 0 else -math.log(rho) / T
        dt = self.setup.control.dt
        t = phase + dt * np.arange(self.steps)
        return SampledOrbit(phase, t, zs, us, As, Bs, mult, rate, float(np.max(np.abs(zN - z))),
                            tuple(dict.fromkeys(notes)), sel, dus, duds)
