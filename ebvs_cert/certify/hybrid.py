"""The continuous loop on the switched plant: its orbit and monodromy across the reversals.

Law (8) with exact feedback drives the plant whose constants switch with the sign of
the velocity, and whose law switches its own constants on the sign of v (``switch =
"v_hat"``) or of cos(omega t) (``"reference"``). With the sharp switch the vector field
jumps on the surface g(x, v) = v = 0; the variational equation of a trajectory that
crosses it transversally jumps by the saltation matrix

    S = I + (f+ - f-) (grad g)^T / (grad g . f-),      grad g = (0, 1),

(Aizerman and Gantmacher). The monodromy is the product of the flows' transition
matrices and the saltation matrices; its eigenvalues give the exact rate. With the
plant's smooth switch s = (1 + tanh(beta v)) / 2 the field is smooth but stiff, and the
plain variational equation applies; :class:`PlantLoop` does both, and the two agree as
beta grows (tested).

The orbit of this loop is not exactly a sin(omega t): it is found by Newton on the
period map (period T = 2 pi / omega), started from the paper's orbit.

Examples
--------
>>> from ebvs_cert.setup import paper_setup
>>> r = PlantLoop(paper_setup().replace(control={"switch": "reference"})).analyse()
>>> 0.05 < r.rate < 0.2
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..exceptions import CertificationError
from ..model.loop import closed_loop_field
from ..setup import Setup

__all__ = ["PlantLoop", "PlantOrbit"]

#: Integration tolerances of the flow and its variational equation.
RTOL = 1e-11
ATOL = 1e-13
#: Instants of the period at which the orbit's position is kept (amplitude, centre).
ORBIT_SAMPLES = 480
#: Newton on the period map.
NEWTON_STEPS = 20
NEWTON_TOL = 1e-11


class _Crossing:
    """The event v = 0 of solve_ivp, in one direction, ending the integration."""

    terminal = True

    def __init__(self, direction: int) -> None:
        self.direction = direction

    def __call__(self, t: float, w: np.ndarray) -> float:
        return float(w[1])


@dataclass(frozen=True)
class PlantOrbit:
    """The continuous loop's periodic orbit, monodromy and exact rate."""

    y0: np.ndarray
    """State (x, v) on the orbit at t = 0."""
    monodromy: np.ndarray
    """(2, 2) monodromy, saltation jumps included."""
    multipliers: np.ndarray
    """Its eigenvalues, largest modulus first."""
    rate: float
    """Exact rate -ln rho(M) / T [1/s]."""
    crossings: tuple[float, ...]
    """Times [s] at which the orbit's velocity changes sign."""
    amplitude: float
    """Half the peak-to-peak position [m]."""
    center: float
    """Mid-range position [m]."""
    transitions: tuple[tuple[float, np.ndarray], ...] = field(default=(), repr=False)
    """(t, Phi(t, 0)) on a grid of the period, for certificates between instants."""
    sharp: bool = True
    """Sharp (saltation) or smooth (tanh) switch."""
    input_integrals: tuple[np.ndarray, ...] = field(default=(), repr=False)
    """G(t) = int_0^t Phi(s, 0)^{-1} B(s) ds on the grid of ``transitions`` (B: the errors of
    the fed-back x xdot and xdot): errors held over [t_k, t_{k+1}] move the state by
    Phi(t_{k+1}, 0) (G(t_{k+1}) - G(t_k)) their values."""

    def to_dict(self) -> dict[str, Any]:
        """The orbit's summary.

        Returns
        -------
        dict
        """
        return {"rate": self.rate, "multipliers_abs": np.abs(self.multipliers).tolist(),
                "crossings": list(self.crossings), "amplitude": self.amplitude, "center": self.center,
                "switch": "sharp" if self.sharp else "smooth"}


@dataclass(frozen=True)
class PlantLoop:
    """Law (8) with exact feedback on the switched plant, in continuous time.

    Parameters
    ----------
    setup : Setup
        Plant, orbit, gain and the law's switch.
    sharp : bool
        Sign switches with saltation jumps (True), or the smooth tanh(beta .) blends of
        the plant and the generated law (False).
    """

    setup: Setup
    """Plant, orbit, gain and switch."""
    sharp: bool = True
    """The plant switches by the sign of v, with saltation matrices (True), or blends by
    tanh(plant_beta v) (False)."""
    sharp_law: bool = False
    """The law's constants by the sign of its switching variable, instead of the generated
    code's tanh(beta .) blend (beta = ``setup.plant.beta``)."""
    plant_beta: float | None = None
    """Sharpness of the smooth plant's switch [s/m]; None: ``setup.plant.beta``."""

    def _law_mode(self, t: float, forward: bool) -> bool | None:
        if not self.sharp_law:
            return None
        if self.setup.control.switch == "v_hat":
            return forward
        return math.cos(self.setup.orbit.omega * t) > 0

    def _field_sharp(self, t: float, y: np.ndarray, forward: bool):
        return closed_loop_field(self.setup, t, y, forward, self._law_mode(t, forward), with_input=True)

    def _field_smooth(self, t: float, y: np.ndarray):
        beta = self.setup.plant.beta if self.plant_beta is None else self.plant_beta
        th = math.tanh(beta * y[1])
        s, ds = 0.5 * (1 + th), 0.5 * beta * (1 - th * th)
        law = self._law_mode(t, bool(y[1] > 0))
        ff, Jf, Bf = closed_loop_field(self.setup, t, y, True, law, with_input=True)
        fb, Jb, Bb = closed_loop_field(self.setup, t, y, False, law, with_input=True)
        f = s * ff + (1 - s) * fb
        J = s * Jf + (1 - s) * Jb
        J[:, 1] += ds * (ff - fb)
        return f, J, s * Bf + (1 - s) * Bb

    def _rhs(self, forward: bool | None):
        """w = (y, Phi(t, 0), G(t)) with G' = Phi^{-1} B: the errors' effect is
        Phi(t1, 0) (G(t1) - G(t0)) for errors held over [t0, t1]."""
        def rhs(t, w):
            y = w[:2]
            f, J, Bf = self._field_smooth(t, y) if forward is None else self._field_sharp(t, y, forward)
            Phi = w[2:6].reshape(2, 2)
            return np.concatenate([f, (J @ Phi).ravel(), np.linalg.solve(Phi, Bf).ravel()])
        return rhs

    def _law_breaks(self, t0: float, t1: float) -> list[float]:
        """Times in (t0, t1) where the reference switch of the law flips (sharp only)."""
        if not self.sharp_law or self.setup.control.switch != "reference":
            return []
        w = self.setup.orbit.omega
        k0 = math.ceil((w * t0 - math.pi / 2) / math.pi)
        out: list[float] = []
        k = k0
        while True:
            tk = (math.pi / 2 + k * math.pi) / w
            if tk >= t1:
                return out
            if tk > t0:
                out.append(tk)
            k += 1

    def period_map(self, y0: np.ndarray, grid: int = 0):
        """Flow and transition matrix over one period from t = 0.

        Parameters
        ----------
        y0 : numpy.ndarray
            State (x, v) at t = 0.
        grid : int
            Also return Phi(t, 0) at this many equally spaced times (0: none).

        Returns
        -------
        y : numpy.ndarray
            State at T.
        Phi : numpy.ndarray
            (2, 2) transition matrix, saltation jumps included.
        crossings : list of float
            Times of the velocity's sign changes.
        samples : list of (float, numpy.ndarray, numpy.ndarray, numpy.ndarray)
            (t, Phi(t, 0), y(t), G(t)) on the grid.
        """
        from scipy.integrate import solve_ivp  # imported here: the sampled model's start stays fast

        T = self.setup.orbit.period
        times = list(np.linspace(0, T, grid + 1)[1:]) if grid else []
        w = np.concatenate([np.asarray(y0, float), np.eye(2).ravel(), np.zeros(4)])
        t = 0.0
        crossings: list[float] = []
        samples: list[tuple[float, np.ndarray, np.ndarray, np.ndarray]] = []
        stops = sorted(set(self._law_breaks(0.0, T) + [T]))
        for t_stop in stops:
            while t < t_stop - 1e-15:
                teval = sorted({s for s in times if t < s <= t_stop} | {t_stop})
                if not self.sharp:
                    sol = solve_ivp(self._rhs(None), (t, t_stop), w, method="Radau", rtol=RTOL,
                                                    atol=ATOL, t_eval=teval)
                    if not sol.success:
                        raise CertificationError(f"integration failed: {sol.message}")
                    self._keep(sol.t, sol.y, times, samples)
                    w, t = sol.y[:, -1], t_stop
                    break
                fwd = w[1] > 0
                ev = _Crossing(-1 if fwd else 1)
                sol = solve_ivp(self._rhs(fwd), (t, t_stop), w, method="DOP853", rtol=RTOL,
                                                atol=ATOL, events=ev, t_eval=teval)
                if not sol.success:
                    raise CertificationError(f"integration failed: {sol.message}")
                self._keep(sol.t, sol.y, times, samples)
                if sol.t_events[0].size:
                    tc = float(sol.t_events[0][0])
                    wc = sol.y_events[0][0].copy()
                    wc[1] = 0.0
                    f_minus = self._field_sharp(tc, wc[:2], fwd)[0]
                    f_plus = self._field_sharp(tc, wc[:2], not fwd)[0]
                    if (f_plus[1] > 0) == fwd or abs(f_minus[1]) < 1e-12:
                        raise CertificationError(
                            f"the orbit does not cross v = 0 transversally at t = {tc:.6f} s "
                            "(static friction would hold the car): no saltation matrix")
                    S = np.eye(2) + np.outer(f_plus - f_minus, [0.0, 1.0]) / f_minus[1]
                    Phi = S @ wc[2:6].reshape(2, 2)
                    # step just past the surface in the new mode (G, an integral, is continuous)
                    w = np.concatenate([wc[:2], Phi.ravel(), wc[6:]])
                    w[1] = f_plus[1] * 1e-14
                    crossings.append(tc)
                    t = tc
                else:
                    w, t = sol.y[:, -1], t_stop
        return w[:2], w[2:6].reshape(2, 2), crossings, samples

    @staticmethod
    def _keep(ts: np.ndarray, ys: np.ndarray, times: list[float], samples: list) -> None:
        """Keep (t, Phi, y) at the requested sample times among an integration's outputs."""
        ys = np.asarray(ys)
        if not len(ts) or ys.size == 0:  # a terminal event before the first output time
            return
        wanted = set(times)
        for s, col in zip(ts, ys.T):
            if float(s) in wanted:
                samples.append((float(s), col[2:6].reshape(2, 2).copy(), col[:2].copy(),
                                col[6:].reshape(2, 2).copy()))

    def analyse(self, y0: np.ndarray | None = None, grid: int = 0) -> PlantOrbit:
        """The periodic orbit (Newton on the period map), monodromy and exact rate.

        Parameters
        ----------
        y0 : numpy.ndarray, optional
            Starting guess at t = 0 (default: the paper's orbit, (0, a omega)).
        grid : int
            Keep Phi(t, 0) at this many instants of the period (for certificates).

        Returns
        -------
        PlantOrbit

        Raises
        ------
        CertificationError
            No periodic orbit found, or a crossing that is not transversal.
        """
        a, w = self.setup.orbit.a, self.setup.orbit.omega
        y = np.array([0.0, a * w]) if y0 is None else np.asarray(y0, float)
        res = math.inf
        for _ in range(NEWTON_STEPS):
            yT, Phi, _, _ = self.period_map(y)
            F = yT - y
            res = float(np.max(np.abs(F)))
            if res < NEWTON_TOL:
                break
            y = y - np.linalg.solve(Phi - np.eye(2), F)
            if not np.all(np.isfinite(y)) or abs(y[0]) > 10:
                raise CertificationError("Newton on the period map diverged: no periodic orbit near the paper's")
        if res > 1e-8:
            raise CertificationError(f"no periodic orbit found: residual {res:.3g}")
        yT, M, crossings, samples = self.period_map(y, max(grid, ORBIT_SAMPLES))
        if grid and grid != ORBIT_SAMPLES and ORBIT_SAMPLES % grid:
            samples_cert = self.period_map(y, grid)[3]
        else:
            step = max(grid, ORBIT_SAMPLES) // grid if grid else 1
            samples_cert = samples[step - 1::step] if grid else []
        mult = np.linalg.eigvals(M)
        mult = mult[np.argsort(-np.abs(mult))]
        rho = float(np.abs(mult[0]))
        T = self.setup.orbit.period
        xs = np.array([y[0]] + [s[2][0] for s in samples])
        return PlantOrbit(y, M, mult, -math.log(rho) / T, tuple(crossings), 0.5 * float(xs.max() - xs.min()),
                          0.5 * float(xs.max() + xs.min()), tuple((t, P) for t, P, _, _ in samples_cert), self.sharp,
                          tuple(G for _, _, _, G in samples_cert))
