"""The ``[limits]`` section: what a gain design must respect (actuator, travel, robot, sensor).

Every limit is optional (None: not imposed) except the duty cycle, whose physical bound is 1.
:mod:`ebvs_cert.design` reads them; ``certify``, ``simulate`` and ``run`` ignore them.

Examples
--------
>>> Limits(u_max=0.12).u_max
0.12
>>> Limits(dt_min=0.01, dt_max=0.005)
Traceback (most recent call last):
...
ebvs_cert.exceptions.ConfigError: Limits.dt_min = 0.01 s is above Limits.dt_max = 0.005 s
"""

from __future__ import annotations

from dataclasses import dataclass

from ..exceptions import ConfigError
from .validation import check_positive

__all__ = ["Limits"]


@dataclass(frozen=True)
class Limits:
    """Limits of a design: duty cycle, travel, speed, acceleration, window, sensor, dead zone, rate."""

    u_max: float = 1.0
    """Largest duty cycle |u| along the orbit, with the feedback's worst case [-] (1: the motor's full range)."""
    x_max: float | None = None
    """Largest |x| [m] over the orbit and its certified tube; None: the travel that keeps both kernels on
    their patterns (the patterns' ``u_range``, fx, Z and the kernel widths give it)."""
    v_max: float | None = None
    """Largest robot speed [m/s]; None: not imposed."""
    a_max: float | None = None
    """Largest robot acceleration [m/s^2]; None: not imposed."""
    dt_min: float = 0.002
    """Shortest counting window [s]."""
    dt_max: float = 0.02
    """Longest counting window [s]."""
    event_rate_max: float | None = None
    """Largest event rate per kernel [events/s] (the sensor's or the link's); None: not imposed."""
    dead_zone_max: float = 0.15
    """Largest DVS dead zone after a reversal, 2 C / (k fx / Z) for the linear kernel, as a fraction of a;
    the loop diverges in simulation when it is large."""
    alpha_min: float = 0.05
    """Smallest certified decay rate of the design [1/s]."""

    def __post_init__(self) -> None:
        for name in ("u_max", "dt_min", "dt_max", "dead_zone_max", "alpha_min"):
            check_positive(f"Limits.{name}", getattr(self, name))
        for name in ("x_max", "v_max", "a_max", "event_rate_max"):
            v = getattr(self, name)
            if v is not None:
                check_positive(f"Limits.{name}", v)
        if self.dt_min > self.dt_max:
            raise ConfigError(f"Limits.dt_min = {self.dt_min:g} s is above Limits.dt_max = {self.dt_max:g} s")
