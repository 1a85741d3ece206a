"""The car's longitudinal model: xddot = -p1 xdot + p2 u - p3, forward/backward switching.

The parameters blend smoothly, p_i = s p_i_fwd + (1 - s) p_i_bwd with
s = (1 + tanh(beta v)) / 2, as identified in the paper. Optional duty-cycle
saturation |u| <= u_max and a first-order actuator lag tau u_act' = u - u_act.

Examples
--------
>>> from ebvs_cert.setup import Plant
>>> m = PlantModel(Plant())
>>> round(float(m.acceleration(v=0.5, u=0.1)), 6)   # forward: -2.53*0.5 + 33.977*0.1 - 1.349
0.7837
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..exceptions import ConfigError
from ..setup import Plant

__all__ = ["PlantModel"]


@dataclass(frozen=True)
class PlantModel:
    """Plant dynamics with optional saturation and actuator lag.

    Parameters
    ----------
    plant : Plant
        The identified constants (forward and backward).
    u_max : float, optional
        Duty-cycle saturation |u| <= u_max; None for none.
    tau : float, optional
        Actuator time constant [s]; None for an ideal actuator.

    Raises
    ------
    ConfigError
        If ``u_max`` or ``tau`` is given and not a finite positive number.
    """

    plant: Plant
    """The identified constants (forward and backward)."""
    u_max: float | None = None
    """Duty-cycle saturation |u| <= u_max; None for none."""
    tau: float | None = None
    """Actuator time constant [s]; None for an ideal actuator."""

    def __post_init__(self) -> None:
        if self.u_max is not None and not (math.isfinite(self.u_max) and self.u_max > 0):
            raise ConfigError(f"u_max must be positive, got {self.u_max}")
        if self.tau is not None and not (math.isfinite(self.tau) and self.tau > 0):
            raise ConfigError(f"actuator lag tau must be positive, got {self.tau}")

    @property
    def n_states(self) -> int:
        """Number of states: 2 (x, v), or 3 with the actuator state u_act."""
        return 2 if self.tau is None else 3

    def saturate(self, u: Any) -> np.ndarray:
        """The duty after saturation.

        Parameters
        ----------
        u : float or array_like
            Commanded duty.

        Returns
        -------
        numpy.ndarray
            ``u`` clipped to [-u_max, u_max] (unchanged without saturation).
        """
        u = np.asarray(u, dtype=float)
        return u if self.u_max is None else np.clip(u, -self.u_max, self.u_max)

    def acceleration(self, v: Any, u: Any) -> np.ndarray:
        """xddot = -p1 v + p2 u - p3 with the constants blended at velocity v.

        Parameters
        ----------
        v : float or array_like
            Velocity [m/s].
        u : float or array_like
            Applied duty (after saturation and lag).

        Returns
        -------
        numpy.ndarray
            Acceleration [m/s^2].
        """
        p1, p2, p3 = self.plant.params_at(v)
        return -p1 * np.asarray(v, dtype=float) + p2 * np.asarray(u, dtype=float) - p3

    def rhs(self, state: np.ndarray, u_cmd: float) -> np.ndarray:
        """d/dt of (x, v[, u_act]) under the commanded duty u_cmd.

        Parameters
        ----------
        state : numpy.ndarray
            (x, v) or (x, v, u_act).
        u_cmd : float
            Commanded duty, saturated here.

        Returns
        -------
        numpy.ndarray
            The state derivative.
        """
        u_cmd = float(self.saturate(u_cmd))
        if self.tau is None:
            return np.array([state[1], float(self.acceleration(state[1], u_cmd))])
        return np.array([state[1], float(self.acceleration(state[1], state[2])),
                         (u_cmd - state[2]) / self.tau])

    def as_iosystem(self, name: str = "qcar") -> Any:
        """The plant as a python-control ``NonlinearIOSystem`` (input u, outputs x, v).

        Parameters
        ----------
        name : str
            The system's name.

        Returns
        -------
        control.NonlinearIOSystem
            States x, v (and u_act with a lag).
        """
        import control

        def updfcn(t: float, x: Any, u: Any, params: Any) -> np.ndarray:
            return self.rhs(np.asarray(x, dtype=float), float(np.ravel(u)[0]))

        def outfcn(t: float, x: Any, u: Any, params: Any) -> np.ndarray:
            return np.asarray(x[:2], dtype=float)

        states = ["x", "v"] + ([] if self.tau is None else ["u_act"])
        return control.nlsys(updfcn, outfcn, inputs=["u"], outputs=["x", "v"], states=states,
                             name=name)
