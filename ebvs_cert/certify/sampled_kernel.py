"""Compiled period map of the sampled loop (the same window step as :meth:`SampledLoop.step`).

One call runs the N windows of one orbit period: window averages, the median of the
last m, law (8) with its switched constants, the held command and the switched plant in
closed form, with each window's Jacobians. It is the Python step of
:mod:`ebvs_cert.certify.sampled` written in C (:file:`kernels.c`, loaded by :mod:`.kernels`;
tests check the two agree to rounding on every window, and the C map bit for bit against
the numba kernel it replaced); the Python step stays the readable reference.

Law (8) appears in the C source as its formula, the same as the Python step's
:func:`ebvs_cert.model.loop.law_and_gradient`; tests check both and their gradients against
the symbolic :func:`~ebvs_cert.model.control_law.law_expression`.

Flags per window (bits of ``flags``): :data:`TIE_Q`, :data:`TIE_L` (the median ties),
:data:`HIGH_GAIN_ZONE`, :data:`SATURATED`, :data:`STUCK`, :data:`ZERO_VELOCITY`.
"""

from __future__ import annotations

import ctypes

import numpy as np

from ..ckernels import address
from ..exceptions import ConfigError
from .kernels import library

__all__ = ["period_map", "law_and_gradient", "median_index", "MAX_MEDIAN", "TIE_Q", "TIE_L", "HIGH_GAIN_ZONE", "SATURATED", "STUCK",
           "ZERO_VELOCITY"]

#: The median of the x xdot windows has a tie on the orbit.
TIE_Q = 1
#: The median of the xdot windows has a tie on the orbit.
TIE_L = 2
#: The tanh switch on v_hat is in its high-gain zone.
HIGH_GAIN_ZONE = 4
#: The command was clipped at u_max.
SATURATED = 8
#: Static friction holds the car inside the window.
STUCK = 16
#: A window starts at exactly zero velocity (the map is not defined).
ZERO_VELOCITY = 32


#: The longest median the compiled map takes.
MAX_MEDIAN = 63

_F8 = np.float64


def law_and_gradient(t: float, xv: float, vh: float, p1: float, p2: float, p3: float, a: float, w: float,
                     K: float) -> tuple[float, float, float, float, float, float]:
    """Law (8) as the compiled map evaluates it: u and its partial derivatives in
    (xv_hat, v_hat, p1, p2, p3), as :func:`ebvs_cert.model.loop.law_and_gradient`.

    Parameters
    ----------
    t, xv, vh : float
        Time [s] and the two estimates.
    p1, p2, p3, a, w, K : float
        The law's constants, the orbit's amplitude and frequency and the gain.

    Returns
    -------
    tuple of float
        (u, du/dxv_hat, du/dv_hat, du/dp1, du/dp2, du/dp3).
    """
    g = (ctypes.c_double * 6)()
    library().ebvs_law_and_gradient(t, xv, vh, p1, p2, p3, a, w, K, g)
    return g[0], g[1], g[2], g[3], g[4], g[5]


def median_index(w: np.ndarray, m: int, tie_tol: float) -> tuple[int, bool]:
    """The median's selection as the compiled map makes it: the index of the median of w[:m]
    in a stable sort (NaN last, as numpy's), and whether two sorted values tie.

    Parameters
    ----------
    w : numpy.ndarray
        The window values (float64; only the first m count).
    m : int
        The median's length (1 to :data:`MAX_MEDIAN`).
    tie_tol : float
        Relative closeness that counts as a tie.

    Returns
    -------
    index : int
    tie : bool
    """
    if not 1 <= m <= min(MAX_MEDIAN, w.size):
        raise ConfigError(f"the median length must be 1..{min(MAX_MEDIAN, w.size)}, got {m}")
    tie = ctypes.c_int64()
    i = library().ebvs_median_index(address(w, "w", _F8), m, tie_tol, ctypes.byref(tie))
    return int(i), bool(tie.value)


def period_map(phase: float, z0: np.ndarray, steps: int, dt: float, m: int, pf: np.ndarray, pb: np.ndarray,
               a: float, w: float, K: float, beta: float, on_reference: bool, sharp: bool, u_max: float,
               tie_tol: float, high_gain: float, lf: np.ndarray, lb: np.ndarray) -> tuple[np.ndarray, ...]:
    """Run ``steps`` windows from z0 at t_k = phase + k dt (compiled C).

    The car follows the plant (pf, pb: (p1, p2, p3) forward and backward); law (8) is built on
    (lf, lb) and ``beta`` (the plant's own constants, or a model of them: a plant-parameter error).

    Parameters
    ----------
    phase : float
        The grid's offset [s].
    z0 : numpy.ndarray
        (m + 2,) the state at t_0.
    steps, dt, m : int, float, int
        Windows to run, their length [s] and the median's length.
    pf, pb, lf, lb : numpy.ndarray
        The plant's and the law's (p1, p2, p3), forward and backward.
    a, w, K, beta : float
        The orbit's amplitude and frequency, the gain and the switch's sharpness.
    on_reference, sharp : bool
        Switch the law on cos(omega t) (else on v_hat); by sign (else the tanh blend).
    u_max : float
        The command's limit (<= 0: none).
    tie_tol, high_gain : float
        Relative closeness that counts as a tie; the |beta v_hat| of the high-gain zone.

    Returns
    -------
    tuple of numpy.ndarray
        (z_end, zs (N, n), A (N, n, n), B (N, n, 2), u (N,), flags (N,), sel (N, 2): the windows
        the medians selected, 0 the newest; du (N, n) and dud (N, 2): the command's gradients in
        the state and in the errors of (xv_hat, v_hat)). Where a window starts at zero velocity
        the map stops there (its flag :data:`ZERO_VELOCITY`; the later rows are not filled).
    """
    if not 1 <= m <= MAX_MEDIAN:
        raise ConfigError(f"the median length must be 1..{MAX_MEDIAN}, got {m}")
    n = m + 2
    steps = int(steps)
    z0 = np.ascontiguousarray(z0, dtype=float)
    consts = [np.ascontiguousarray(v, dtype=float) for v in (pf, pb, lf, lb)]  # held through the call
    cpf, cpb, clf, clb = (address(v, name, _F8, 3) for name, v in zip(("pf", "pb", "lf", "lb"), consts))
    z_end = np.empty(n)
    zs = np.empty((steps, n))
    As = np.zeros((steps, n, n))
    Bs = np.zeros((steps, n, 2))
    us = np.empty(steps)
    flags = np.zeros(steps, np.int64)
    sel = np.zeros((steps, 2), np.int64)
    dus = np.zeros((steps, n))
    duds = np.zeros((steps, 2))
    library().ebvs_period_map(
        float(phase), address(z0, "z0", _F8, n), steps, float(dt), int(m), cpf, cpb, float(a), float(w), float(K),
        float(beta), int(bool(on_reference)), int(bool(sharp)), float(u_max), float(tie_tol), float(high_gain), clf,
        clb, int(z_end.ctypes.data), int(zs.ctypes.data), int(As.ctypes.data), int(Bs.ctypes.data),
        int(us.ctypes.data), int(flags.ctypes.data), int(sel.ctypes.data), int(dus.ctypes.data),
        int(duds.ctypes.data))
    return z_end, zs, As, Bs, us, flags, sel, dus, duds
