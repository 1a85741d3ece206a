"""Validation helpers shared by the setup's dataclasses."""

from __future__ import annotations

import math

import numpy as np

from ..exceptions import ConfigError

__all__ = ["check_positive", "check_finite"]


def check_positive(name: str, value: float) -> None:
    """Raise :class:`ConfigError` unless ``value`` is a finite number > 0.

    Parameters
    ----------
    name : str
        The field's name, as the message shows it (``"Orbit.a"``).
    value : float
        The value to check.

    Raises
    ------
    ConfigError
        If the value is not a finite positive number.
    """
    check_finite(name, value)
    if value <= 0:
        raise ConfigError(f"{name} must be positive, got {value!r}")


def check_finite(name: str, value: float) -> None:
    """Raise :class:`ConfigError` unless ``value`` is a finite real number.

    Parameters
    ----------
    name : str
        The field's name, as the message shows it.
    value : float
        The value to check.

    Raises
    ------
    ConfigError
        If the value is not a finite real number (bool is refused too).
    """
    if isinstance(value, bool) or not (
        isinstance(value, (int, float, np.floating, np.integer)) and math.isfinite(value)
    ):
        raise ConfigError(f"{name} must be a finite number, got {value!r}")
