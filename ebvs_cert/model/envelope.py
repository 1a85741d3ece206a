"""The motion Theorem 1's bounds hold for: a position range, a speed and an acceleration bound.

Plain numbers, no symbolic stack: the simulator's motions and the loop models use it without
loading sympy.

Examples
--------
>>> MotionEnvelope.from_orbit(0.18, 4.0)
MotionEnvelope(x_min=-0.18, x_max=0.18, v_max=0.72, a_max=2.88)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..exceptions import ProfileError

__all__ = ["MotionEnvelope"]


@dataclass(frozen=True)
class MotionEnvelope:
    """Motion the bounds of Theorem 1 are valid for: position range, speed and acceleration bounds.

    Parameters
    ----------
    x_min, x_max : float
        Position range [m].
    v_max : float
        Bound on |xdot| [m/s].
    a_max : float
        Bound on |xddot| [m/s^2].

    Raises
    ------
    ProfileError
        If a value is not finite, the range is reversed or a bound is negative.
    """

    x_min: float
    """Smallest position x [m]."""
    x_max: float
    """Largest position x [m]."""
    v_max: float
    """Bound on |xdot| [m/s]."""
    a_max: float
    """Bound on |xddot| [m/s^2]."""

    def __post_init__(self) -> None:
        for name in ("x_min", "x_max", "v_max", "a_max"):
            v = getattr(self, name)
            if not math.isfinite(v):
                raise ProfileError(f"MotionEnvelope.{name} must be finite, got {v}")
        if self.x_min > self.x_max:
            raise ProfileError(f"MotionEnvelope x_min={self.x_min} > x_max={self.x_max}")
        if self.v_max < 0 or self.a_max < 0:
            raise ProfileError("MotionEnvelope v_max and a_max must be >= 0")

    @classmethod
    def from_orbit(cls, a: float, omega: float, margin: float = 1.0) -> MotionEnvelope:
        """Envelope of the orbit x = a sin(omega t), scaled by ``margin``.

        Parameters
        ----------
        a : float
            Orbit amplitude [m].
        omega : float
            Angular frequency [rad/s].
        margin : float
            Factor applied to every bound.

        Returns
        -------
        MotionEnvelope
            |x| <= margin a, |xdot| <= margin a omega, |xddot| <= margin a omega^2.
        """
        return cls(-margin * a, margin * a, margin * a * omega, margin * a * omega**2)
