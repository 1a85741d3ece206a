"""The simulator's per-window kernels, compiled from C (:file:`kernels.c`) and called by ctypes.

Three kernels run once per window: the kernel's columns on the pattern (:func:`column_grid`),
one window of every DVS pixel with the shot noise in it (:func:`window_events`, or
:func:`bind_window` for the camera's loop) and the plant under the held command
(:func:`rk4_window`). They take and fill preallocated arrays, so a window costs no allocation.

The C source is built on first use with the C compiler the law (8) is built with
(:func:`ebvs_cert.ckernels.build_kernels`: for this processor, cached) and loaded in a few
milliseconds, so a simulation imports no JIT compiler. Each operation is rounded as written,
whatever the vector width, and the tests check the results bit for bit against the same
arithmetic in Python and in numba, and the portable build against the native one.

Every public function checks the type, dtype, alignment, contiguity and lengths of the arrays
it is given before it passes their addresses to C (a wrong one raises ``TypeError`` or
``ValueError``), and the C code reads no flag byte past the last pixel and no noise event
before the stream's start. The arrays a call writes must be distinct (the C code assumes they
do not overlap), and a bound window, like a bound plant, is for one thread at a time.
"""

from __future__ import annotations

import ctypes
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from ..ckernels import address, load_kernels

__all__ = ["column_grid", "window_events", "bind_window", "rk4_window", "bind_plant", "flag_buffer"]

_SOURCE = Path(__file__).with_name("kernels.c")

_P = ctypes.c_void_p
_F8 = np.dtype(np.float64)
_L = ctypes.c_long
_D = ctypes.c_double
_SIGNATURES: dict[str, tuple[list[Any], Any]] = {
    "ebvs_column_grid": ([_P, _L, _D, _P, _L, _P, _P], None),
    "ebvs_window_events": ([_P, _P, _L, _P], None),
    "ebvs_rk4_window": ([_D, _D, _D, _D, _D, _L, _P, _P, _D, _P, _P, _P, _P], None),
}


@lru_cache(maxsize=2)
def _load(native: bool = True) -> Any:
    """The kernels' library (built on first use: :func:`~ebvs_cert.ckernels.build_kernels`)."""
    return load_kernels(_SOURCE, _SIGNATURES, native)


def _lib() -> Any:
    return _load(True)


def column_grid(x: np.ndarray, g: float, u_cols: np.ndarray, u: np.ndarray) -> tuple[float, float]:
    """Each sample's kernel columns on the pattern, u[k, c] = u_cols[c] - g x[k], in one pass.

    The same roundings as numpy's ``u_cols[None, :] - g * x[:, None]``; the extremes of the
    shift are exact (NaN if any shift is NaN, as numpy's ``min`` and ``max``).

    Parameters
    ----------
    x : numpy.ndarray
        Robot positions relative to the pattern [m], one per sample (float64).
    g : float
        Pixels per metre on the monitor, fx / Z.
    u_cols : numpy.ndarray
        The kernel's column coordinates [px] (float64).
    u : numpy.ndarray
        (len(x), len(u_cols)) float64 output, filled in.

    Returns
    -------
    tuple of float
        The smallest and the largest shift g x.
    """
    px = address(x, "x", np.float64)
    pc = address(u_cols, "u_cols", np.float64)
    n, nu = x.size, u_cols.size
    pu = address(u, "u", np.float64, writable=True, shape=(n, nu))
    lohi = np.empty(2)
    _lib().ebvs_column_grid(px, n, float(g), pc, nu, pu, int(lohi.ctypes.data))
    return float(lohi[0]), float(lohi[1])


def flag_buffer(npix: int) -> np.ndarray:
    """The byte flags :func:`window_events` needs for ``npix`` pixels, whole 64-bit words of zeros.

    Parameters
    ----------
    npix : int
        Pixels of the kernel.

    Returns
    -------
    numpy.ndarray
        uint8 zeros, ``npix`` rounded up to a multiple of 8, 8-byte aligned.
    """
    return np.zeros((npix + 7) // 8, np.uint64).view(np.uint8)


class _WindowState(ctypes.Structure):
    """ctypes mirror of ``ebvs_window_state`` in :file:`kernels.c`."""

    _fields_ = [("nu", _L), ("npix", _L), ("ref", _P), ("c_on", _P), ("c_off", _P), ("t_last", _P),
                ("refr", _D), ("leak", _D), ("ev_t", _P), ("ev_pix", _P), ("ev_p", _P), ("cap", _L),
                ("store", _L), ("flags", _P), ("nwords", _L), ("noise_t", _P), ("noise_pix", _P),
                ("noise_p", _P), ("n_noise", _L), ("noise_pos", _P),
                ("out", ctypes.c_int64 * 3)]


class _BoundWindow:
    """:func:`window_events` with the pixels' state and buffers fixed (checked once, see
    :func:`bind_window`); a call takes one window's levels and sample times."""

    def __init__(self, ref: np.ndarray, c_on: np.ndarray, c_off: np.ndarray, t_last: np.ndarray, refr: float,
                 leak: float, ev_t: np.ndarray, ev_pix: np.ndarray, ev_p: np.ndarray, store: bool,
                 flags: np.ndarray, noise_t: np.ndarray, noise_pix: np.ndarray, noise_p: np.ndarray,
                 noise_pos: np.ndarray) -> None:
        npix = ref.shape[0] if isinstance(ref, np.ndarray) else 0
        cap = ev_t.shape[0] if isinstance(ev_t, np.ndarray) else 0
        nn = noise_t.shape[0] if isinstance(noise_t, np.ndarray) else 0
        if isinstance(flags, np.ndarray) and flags.size % 8:
            raise ValueError("flags must be whole 64-bit words (flag_buffer)")
        nbytes = flags.size if isinstance(flags, np.ndarray) else 0
        if nbytes < npix:
            raise ValueError(f"flags has {nbytes} bytes for {npix} pixels (flag_buffer)")
        self._arrays = (ref, c_on, c_off, t_last, ev_t, ev_pix, ev_p, flags, noise_t, noise_pix, noise_p,
                        noise_pos)  # kept alive while their addresses are bound
        self.npix = npix
        self._noise_pos = noise_pos
        st = self._state = _WindowState(
            0, npix, address(ref, "ref", np.float64, writable=True), address(c_on, "c_on", np.float64, npix),
            address(c_off, "c_off", np.float64, npix), address(t_last, "t_last", np.float64, npix, writable=True),
            float(refr), float(leak), address(ev_t, "ev_t", np.float64, writable=True),
            address(ev_pix, "ev_pix", np.int64, cap, writable=True), address(ev_p, "ev_p", np.int8, cap, writable=True),
            cap, int(bool(store)), address(flags, "flags", np.uint8, writable=True), nbytes // 8,
            address(noise_t, "noise_t", np.float64), address(noise_pix, "noise_pix", np.int64, nn),
            address(noise_p, "noise_p", np.int8, nn), nn, address(noise_pos, "noise_pos", np.int64, 1, writable=True))
        self._st_ptr = ctypes.addressof(st)
        self._out = st.out
        self._times: np.ndarray | None = None  # the last sample times and their address
        self._times_ptr = 0
        self._fn = _lib().ebvs_window_events

    def holds(self, ref: np.ndarray, c_on: np.ndarray, c_off: np.ndarray, t_last: np.ndarray) -> bool:
        """Whether these are the per-pixel arrays bound (the same objects)."""
        a = self._arrays
        return a[0] is ref and a[1] is c_on and a[2] is c_off and a[3] is t_last

    def __call__(self, L: np.ndarray, times: np.ndarray) -> tuple[int, int, int]:
        if not (type(L) is np.ndarray and L.dtype is _F8 and L.flags.c_contiguous and L.flags.aligned):
            address(L, "L", np.float64)  # the full check: raises, saying what is wrong
        if L.ndim != 2:
            raise ValueError(f"L must be 2-D, not {L.ndim}-D")
        K1, nu = L.shape
        if times is not self._times:  # a loop passes the same buffer of sample times each window;
            self._times_ptr = address(times, "times", np.float64)  # held, so its data cannot move
            self._times = times
        if times.ndim != 1 or times.shape[0] != K1 or K1 < 1:
            raise ValueError(f"L has {K1} rows for {times.shape[0]} sample times")
        st = self._state
        if self._noise_pos[0] < 0:
            raise ValueError(f"noise_pos must be >= 0, not {self._noise_pos[0]}")
        if nu != st.nu:
            if nu == 0 or self.npix % nu:
                raise ValueError(f"{self.npix} pixels are not whole rows of {nu} columns")
            st.nu = nu
        self._fn(L.ctypes.data, self._times_ptr, K1 - 1, self._st_ptr)
        out = self._out
        return out[0], out[1], out[2]


def bind_window(ref: np.ndarray, c_on: np.ndarray, c_off: np.ndarray, t_last: np.ndarray, refr: float,
                leak: float, ev_t: np.ndarray, ev_pix: np.ndarray, ev_p: np.ndarray, store: bool,
                flags: np.ndarray, noise_t: np.ndarray, noise_pix: np.ndarray, noise_p: np.ndarray,
                noise_pos: np.ndarray) -> _BoundWindow:
    """:func:`window_events` with everything but the window's levels and times bound.

    The arrays are checked once and held, so each window's call checks only ``L`` and
    ``times``. The arrays must not be replaced while bound (bind again after replacing one);
    their contents are updated in place, as by :func:`window_events`.

    Parameters
    ----------
    ref, c_on, c_off, t_last, refr, leak, ev_t, ev_pix, ev_p, store, flags, noise_t, noise_pix, noise_p, noise_pos
        As :func:`window_events`.

    Returns
    -------
    callable
        ``f(L, times) -> (pixel events, noise events, net count)``.
    """
    return _BoundWindow(ref, c_on, c_off, t_last, refr, leak, ev_t, ev_pix, ev_p, store, flags, noise_t, noise_pix,
                        noise_p, noise_pos)


def window_events(L: np.ndarray, times: np.ndarray, ref: np.ndarray, c_on: np.ndarray, c_off: np.ndarray,
                  t_last: np.ndarray, refr: float, leak: float, ev_t: np.ndarray, ev_pix: np.ndarray,
                  ev_p: np.ndarray, store: bool, flags: np.ndarray, noise_t: np.ndarray, noise_pix: np.ndarray,
                  noise_p: np.ndarray, noise_pos: np.ndarray) -> tuple[int, int, int]:
    """One window of every pixel, and the shot noise in it, in one compiled call.

    The rule per sub-interval [times[k], times[k + 1]] and pixel: the reference moves down
    by the leak, then the pixel fires while the level at the sub-interval's end is a
    threshold away from the reference (the event at the interpolated crossing time, delayed
    to the end of the refractory period or, past the sub-interval's end, left to the next).

    Sub-interval by sub-interval, one pass over every pixel subtracts the leak and tests both
    thresholds; the pixels that pass are then found eight at a time from the byte flags and
    fire one by one. Every pixel gets the same operations in the same order as when taken
    alone, so the references, times and counts are bit-identical to advancing each pixel
    through each sub-interval; the events come out sub-interval by sub-interval, pixels in order.

    Parameters
    ----------
    L : numpy.ndarray
        (K + 1, nu) float64 log intensity of each column at each sample (C order).
    times : numpy.ndarray
        The K + 1 sample times [s].
    ref, c_on, c_off, t_last : numpy.ndarray
        Per pixel, pixel p in row p // nu and column p % nu: reference level (updated), ON
        and OFF thresholds, time of the last event [s] (updated); float64, C-contiguous.
    refr : float
        Refractory period [s].
    leak : float
        Fall of the reference per second.
    ev_t, ev_pix, ev_p : numpy.ndarray
        Event buffers (time [s] float64, pixel int64, polarity int8); their length is the capacity.
    store : bool
        Fill the event buffers (else count only).
    flags : numpy.ndarray
        :func:`flag_buffer` of the pixels (zeros past the last pixel).
    noise_t, noise_pix, noise_p : numpy.ndarray
        The shot-noise stream (time [s], pixel, polarity), in time order.
    noise_pos : numpy.ndarray
        One int64: the stream's first event not yet used; moved past the window's.

    Returns
    -------
    tuple of int
        (pixel events, noise events, net count ON - OFF); the noise events of
        [times[0], times[-1]) follow the pixels' in the buffers.

    Raises
    ------
    TypeError, ValueError
        For an array of the wrong dtype, layout or length.
    """
    return bind_window(ref, c_on, c_off, t_last, refr, leak, ev_t, ev_pix, ev_p, store, flags, noise_t, noise_pix,
                       noise_p, noise_pos)(L, times)


class _BoundPlant:
    """:func:`rk4_window` with the plant and the sample buffers fixed (checked once, see
    :func:`bind_plant`); a call takes the window's start state, command and times."""

    def __init__(self, nsub: int, pf: np.ndarray, pb: np.ndarray, beta: float, out_t: np.ndarray,
                 out_x: np.ndarray, out_v: np.ndarray) -> None:
        nsub = int(nsub)
        if nsub < 1:
            raise ValueError(f"nsub must be at least 1, not {nsub}")
        self.nsub = nsub
        self._arrays = (pf, pb, out_t, out_x, out_v)  # kept alive while their addresses are bound
        self._end = (ctypes.c_double * 2)()
        self._tail = (address(pf, "pf", np.float64, 3), address(pb, "pb", np.float64, 3), float(beta),
                      address(out_t, "out_t", np.float64, nsub + 1, writable=True),
                      address(out_x, "out_x", np.float64, nsub + 1, writable=True),
                      address(out_v, "out_v", np.float64, nsub + 1, writable=True), self._end)
        self._fn = _lib().ebvs_rk4_window

    def __call__(self, x: float, v: float, u: float, t0: float, dt: float) -> tuple[float, float]:
        self._fn(x, v, u, t0, dt, self.nsub, *self._tail)
        return self._end[0], self._end[1]


def bind_plant(nsub: int, pf: np.ndarray, pb: np.ndarray, beta: float, out_t: np.ndarray, out_x: np.ndarray,
               out_v: np.ndarray) -> _BoundPlant:
    """:func:`rk4_window` with the plant, the step count and the sample buffers bound.

    Parameters
    ----------
    nsub, pf, pb, beta, out_t, out_x, out_v
        As :func:`rk4_window`; checked once and held (the buffers are filled at each call).

    Returns
    -------
    callable
        ``f(x, v, u, t0, dt) -> (x, v)`` at the window's end. A bound plant is not to be
        called from two threads at once (it owns one result buffer).
    """
    return _BoundPlant(nsub, pf, pb, beta, out_t, out_x, out_v)


def rk4_window(x: float, v: float, u: float, t0: float, dt: float, nsub: int, pf: np.ndarray, pb: np.ndarray,
               beta: float, out_t: np.ndarray, out_x: np.ndarray, out_v: np.ndarray) -> tuple[float, float]:
    """Integrate the plant over one window with the command held (compiled C).

    xddot = -p1 v + p2 u - p3, the coefficients blended between the forward and backward
    sets by sw = (1 + tanh(beta v)) / 2 (the plant of :class:`~ebvs_cert.model.plant.PlantModel`),
    by ``nsub`` RK4 steps.

    Parameters
    ----------
    x, v : float
        Position [m] and velocity [m/s] at the window's start.
    u : float
        Duty command, held over the window.
    t0 : float
        The window's start [s].
    dt : float
        Window length [s].
    nsub : int
        RK4 steps in the window (at least 1).
    pf, pb : numpy.ndarray
        (p1, p2, p3) forward and backward (float64).
    beta : float
        Sharpness of the forward/backward switch [s/m].
    out_t, out_x, out_v : numpy.ndarray
        ``nsub + 1`` float64 samples of time, position and velocity, filled in (the start included).

    Returns
    -------
    tuple of float
        Position and velocity at the window's end.

    Raises
    ------
    TypeError, ValueError
        For an array of the wrong dtype, layout or length, or ``nsub < 1``.
    """
    return bind_plant(nsub, pf, pb, beta, out_t, out_x, out_v)(float(x), float(v), float(u), float(t0), float(dt))
