"""The paper's setup as a preset, and what it assumes where the paper prints nothing.

Values the paper does not print (focal length, distance, threshold, kernel
size, window) are assumptions chosen for a Prophesee EVK4 (IMX636, 1280 x 720,
4.86 um pixels) with an 8 mm lens, 0.4 m from the monitor, on a 1/10-scale car.
They are listed with their reasons in :data:`PAPER_ASSUMPTIONS`.

Examples
--------
>>> s = paper_setup()
>>> s.orbit.a, s.control.K
(0.18, 1.5)
"""

from __future__ import annotations

from .parameters import Setup

__all__ = ["PAPER_ASSUMPTIONS", "paper_setup"]

#: Fields of the preset that the paper does not print, and what was assumed.
PAPER_ASSUMPTIONS: dict[str, str] = {
    "camera.fx": "1646 px: 8 mm lens on 4.86 um EVK4 pixels",
    "camera.Z": "0.4 m camera-to-monitor distance (the +-0.18 m orbit spans +-741 px)",
    "camera.C": (
        "0.05 contrast threshold (sensitive EVK4 biases). After each reversal a pixel must "
        "travel 2C in log intensity before it fires the other polarity: a dead zone of "
        "2C / (k fx / Z) of robot travel for the linear kernel. With C = 0.2 (the v2e default) "
        "and k = 1.3e-3 it is 0.11 m and the event loop diverges in simulation; with C = 0.05, "
        "k = 2.205e-3 it is 0.011 m"
    ),
    "kernel_q/kernel_l": "40 x 40 px, centred horizontally, 150 px above/below the centre",
    "pattern_q.sigma": "330 px (one of the Table 1 values)",
    "pattern_l.k": "2.205e-3 per px (one of the Table 1 values)",
    "pattern.u_range": "+-1200 px of monitor pattern around the principal point (0.58 m at Z = 0.4 m)",
    "control.dt": (
        "5 ms counting window: the median filter's delay acts through the law's forward/backward "
        "switching on v_hat, so short windows keep the closed loop on its orbit"
    ),
    "control.switch": (
        "reference: law (8)'s forward/backward constants follow the sign of the orbit's velocity "
        "cos(omega t). The paper switches on sign(v_hat) (`switch = \"v_hat\"`); with events in the loop "
        "that holds v_hat near 0 in the DVS dead zone after each reversal, the tanh blend mixes the "
        "constants there, and the simulated orbit is 10 % short with its centre 0.1 m off; the "
        "reference switch holds the amplitude and the centre (README, Simulation)"
    ),
}


def paper_setup() -> Setup:
    """The paper's setup (Sec. V): plant, orbit a = 0.18 m, period 1.5 s, K = 1.5.

    See :data:`PAPER_ASSUMPTIONS` for the values the paper does not print.

    Returns
    -------
    Setup
        The preset every command runs on by default.
    """
    return Setup()
