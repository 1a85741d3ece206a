"""Event data types shared by readers, writers, counters, the simulator and the runtime.

Examples
--------
>>> b = KernelBox(10, 20, 4, 3)
>>> int(kernel_lut([b], 32, 32).sum())
12
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..exceptions import KernelError

if TYPE_CHECKING:
    from ..setup import Setup

__all__ = ["EVENT_DTYPE", "MAX_KERNELS", "KernelBox", "kernel_lut", "setup_kernels"]

#: One event: time [us], pixel column and row, polarity (+1 ON, -1 OFF).
EVENT_DTYPE = np.dtype([("t", "<i8"), ("x", "<u2"), ("y", "<u2"), ("p", "i1")])

#: Kernels a look-up table holds (one bit each).
MAX_KERNELS = 8


@dataclass(frozen=True)
class KernelBox:
    """A rectangle of sensor pixels: x in [x0, x0 + width), y in [y0, y0 + height).

    A kernel of the paper (K1, K2 of eq. (5)) placed on the sensor.

    Parameters
    ----------
    x0, y0 : int
        Corner [px], non-negative.
    width, height : int
        Size [px], at least 1.
    """

    x0: int
    y0: int
    width: int
    height: int

    def __post_init__(self) -> None:
        for name in ("x0", "y0", "width", "height"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)):
                raise KernelError(f"kernel {name} must be an integer, got {v!r}")
        if self.x0 < 0 or self.y0 < 0:
            raise KernelError(f"kernel origin ({self.x0}, {self.y0}) is negative")
        if self.width < 1 or self.height < 1:
            raise KernelError(f"kernel size {self.width}x{self.height} must be at least 1x1")

    def check(self, width: int, height: int) -> None:
        """Raise :class:`~ebvs_cert.exceptions.KernelError` unless the box lies on the sensor.

        Parameters
        ----------
        width, height : int
            Sensor size [px].
        """
        if self.x0 + self.width > width or self.y0 + self.height > height:
            raise KernelError(
                f"kernel {self.x0},{self.y0},{self.width}x{self.height} lies outside the "
                f"{width}x{height} sensor"
            )


def kernel_lut(kernels: Sequence[KernelBox], width: int, height: int) -> np.ndarray:
    """Kernel look-up table: bit k set where kernel k covers the pixel.

    Parameters
    ----------
    kernels : sequence of KernelBox
        1 to :data:`MAX_KERNELS` kernels, on the sensor (they may overlap).
    width, height : int
        Sensor size [px].

    Returns
    -------
    numpy.ndarray
        (height, width) uint8 masks.
    """
    if not kernels:
        raise KernelError("at least one kernel is needed")
    if len(kernels) > MAX_KERNELS:
        raise KernelError(f"at most {MAX_KERNELS} kernels")
    lut = np.zeros((height, width), np.uint8)
    for k, b in enumerate(kernels):
        b.check(width, height)
        lut[b.y0:b.y0 + b.height, b.x0:b.x0 + b.width] |= np.uint8(1 << k)
    return lut


def setup_kernels(setup: Setup) -> tuple[KernelBox, KernelBox]:
    """Sensor pixel boxes of K1 (quadratic) and K2 (linear) of a setup.

    Parameters
    ----------
    setup : Setup
        The setup whose kernels and camera give the boxes.

    Returns
    -------
    tuple of KernelBox
        (K1, K2).
    """
    return (KernelBox(*setup.kernel_q.pixel_box(setup.camera)),
            KernelBox(*setup.kernel_l.pixel_box(setup.camera)))
