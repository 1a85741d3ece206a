"""Setup description: camera, kernels, plant, orbit, gain and the ISS envelope.

Every parameter set is a frozen dataclass with its unit in the field
docstring and its validation in ``__post_init__``; sweeps use
:func:`dataclasses.replace` or :meth:`Setup.replace`.

Examples
--------
>>> s = Setup()
>>> round(s.orbit.a * s.orbit.a * s.control.K, 4)   # delta = K a^2
0.0486
>>> s.replace(control={"K": 2.5}).control.K
2.5
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..exceptions import ConfigError, KernelError
from .limits import Limits
from .patterns import Pattern
from .validation import check_finite, check_positive

__all__ = ["Camera", "Kernel", "Plant", "Orbit", "Control", "IssEnvelope", "Limits", "Setup", "SWITCHES"]

@dataclass(frozen=True)
class Camera:
    """Pinhole event camera looking at the monitor."""

    fx: float = 1646.0
    """Horizontal focal length [px] (assumed: 8 mm lens / 4.86 um pixel)."""
    Z: float = 0.4
    """Distance from the camera centre to the monitor plane [m] (assumed)."""
    C: float = 0.05
    """Contrast threshold [log-intensity units per event] (assumed: sensitive EVK4 biases)."""
    width: int = 1280
    """Sensor width [px] (EVK4, IMX636)."""
    height: int = 720
    """Sensor height [px] (EVK4, IMX636)."""

    def __post_init__(self) -> None:
        check_positive("Camera.fx", self.fx)
        check_positive("Camera.Z", self.Z)
        if not (isinstance(self.C, (int, float)) and math.isfinite(self.C)) or self.C <= 0:
            raise ConfigError(
                f"Camera.C (contrast threshold) must be positive, got {self.C!r}; "
                "typical DVS thresholds are 0.1 to 0.5"
            )
        for name in ("width", "height"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or v < 1:
                raise ConfigError(f"Camera.{name} must be a positive integer, got {v!r}")


@dataclass(frozen=True)
class Kernel:
    """Rectangular pixel kernel, optionally weighted.

    Pixel columns sit at ``u = offset_u + i - (nu - 1) / 2`` for ``i = 0 .. nu-1``
    (pixel centres relative to the principal point), so a kernel with
    ``offset_u = 0`` is horizontally symmetric (sum of u is 0).
    """

    nu: int = 40
    """Kernel width N_u [px] (assumed)."""
    nv: int = 40
    """Kernel height N_v [px] (assumed)."""
    offset_u: float = 0.0
    """Horizontal offset of the kernel centre from the principal point [px]."""
    offset_v: float = 0.0
    """Vertical offset of the kernel centre from the principal point [px], down positive."""
    weights: tuple[tuple[float, ...], ...] | None = None
    """Optional per-pixel weights, nv rows of nu values; None means all ones."""

    def __post_init__(self) -> None:
        for name in ("nu", "nv"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or v < 1:
                raise KernelError(f"Kernel.{name} must be a positive integer, got {v!r}")
        check_finite("Kernel.offset_u", self.offset_u)
        check_finite("Kernel.offset_v", self.offset_v)
        if self.weights is not None:
            w = np.asarray(self.weights, dtype=float)
            if w.shape != (self.nv, self.nu):
                raise KernelError(
                    f"Kernel.weights must have shape (nv, nu) = ({self.nv}, {self.nu}), "
                    f"got {w.shape}"
                )
            if not np.all(np.isfinite(w)):
                raise KernelError("Kernel.weights must be finite")
            object.__setattr__(self, "weights", tuple(tuple(float(x) for x in r) for r in w))

    @property
    def symmetric(self) -> bool:
        """True when the (weighted) first moment sum of w*u is zero."""
        return abs(self.first_moment) <= 1e-9 * max(1.0, self.total_abs_weight)

    def weight_array(self) -> np.ndarray:
        """Weights as an (nv, nu) array.

        Returns
        -------
        numpy.ndarray
            The weights (all ones for an unweighted kernel).
        """
        if self.weights is None:
            return np.ones((self.nv, self.nu))
        return np.asarray(self.weights, dtype=float)

    def column_u(self) -> np.ndarray:
        """The u coordinate of each kernel column [px].

        Returns
        -------
        numpy.ndarray
            ``offset_u + i - (nu - 1) / 2`` for i = 0 .. nu - 1.
        """
        return self.offset_u + np.arange(self.nu) - (self.nu - 1) / 2.0

    def column_weights(self) -> np.ndarray:
        """Sum of weights of each column (f depends on u only).

        Returns
        -------
        numpy.ndarray
            nu column sums.
        """
        return self.weight_array().sum(axis=0)

    @property
    def total_weight(self) -> float:
        """Sum of weights W0 (= N_u N_v for an unweighted kernel)."""
        return float(self.column_weights().sum())

    @property
    def total_abs_weight(self) -> float:
        """Sum of |w|."""
        return float(np.abs(self.weight_array()).sum())

    @property
    def first_moment(self) -> float:
        """Sum of w*u over the kernel [px]; zero for a symmetric kernel."""
        return float(self.column_weights() @ self.column_u())

    def pixel_box(self, camera: Camera) -> tuple[int, int, int, int]:
        """Sensor pixel box (x0, y0, width, height) with the principal point at the centre.

        Parameters
        ----------
        camera : Camera
            The sensor the kernel sits on.

        Returns
        -------
        tuple of int
            (x0, y0, width, height) [px].

        Raises
        ------
        KernelError
            If the kernel does not fit on the sensor.
        """
        cx = (camera.width - 1) / 2.0
        cy = (camera.height - 1) / 2.0
        x0 = int(round(cx + self.offset_u - (self.nu - 1) / 2.0))
        y0 = int(round(cy + self.offset_v - (self.nv - 1) / 2.0))
        if x0 < 0 or y0 < 0 or x0 + self.nu > camera.width or y0 + self.nv > camera.height:
            raise KernelError(
                f"kernel {self.nu}x{self.nv} at offset ({self.offset_u}, {self.offset_v}) "
                f"does not fit on the {camera.width}x{camera.height} sensor "
                f"(box x0={x0}, y0={y0}); make it smaller or move it towards the centre"
            )
        return x0, y0, self.nu, self.nv

@dataclass(frozen=True)
class Plant:
    """Longitudinal car model xddot = -p1 xdot + p2 u - p3 (identified, forward/backward)."""

    p1_fwd: float = 2.530
    """Velocity damping forward [1/s]."""
    p2_fwd: float = 33.977
    """Input gain forward [m/s^2 per unit duty]."""
    p3_fwd: float = 1.349
    """Constant drag forward [m/s^2]."""
    p1_bwd: float = 2.954
    """Velocity damping backward [1/s]."""
    p2_bwd: float = 37.497
    """Input gain backward [m/s^2 per unit duty]."""
    p3_bwd: float = -1.510
    """Constant drag backward [m/s^2]."""
    beta: float = 1000.0
    """Sharpness of the smooth forward/backward switch s = (1 + tanh(beta v))/2 [s/m]."""

    def __post_init__(self) -> None:
        for name in ("p1_fwd", "p2_fwd", "p1_bwd", "p2_bwd", "beta"):
            check_positive(f"Plant.{name}", getattr(self, name))
        check_finite("Plant.p3_fwd", self.p3_fwd)
        check_finite("Plant.p3_bwd", self.p3_bwd)

    def switch(self, v: Any) -> np.ndarray:
        """Forward weight s(v) = (1 + tanh(beta v)) / 2.

        Parameters
        ----------
        v : float or array_like
            Velocity [m/s].

        Returns
        -------
        numpy.ndarray
            s in [0, 1]: 1 forward, 0 backward.
        """
        return 0.5 * (1.0 + np.tanh(self.beta * np.asarray(v, dtype=float)))

    def params_at(self, v: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Blended (p1, p2, p3) at velocity v [m/s].

        Parameters
        ----------
        v : float or array_like
            Velocity [m/s].

        Returns
        -------
        tuple of numpy.ndarray
            p_i = s p_i_fwd + (1 - s) p_i_bwd for i = 1, 2, 3.
        """
        s = self.switch(v)
        return (
            s * self.p1_fwd + (1 - s) * self.p1_bwd,
            s * self.p2_fwd + (1 - s) * self.p2_bwd,
            s * self.p3_fwd + (1 - s) * self.p3_bwd,
        )


@dataclass(frozen=True)
class Orbit:
    """Target limit cycle x*(t) = a sin(omega t)."""

    a: float = 0.18
    """Amplitude [m]."""
    omega: float = 2 * math.pi / 1.5
    """Angular frequency [rad/s] (period 1.5 s)."""

    def __post_init__(self) -> None:
        check_positive("Orbit.a", self.a)
        check_positive("Orbit.omega", self.omega)

    @property
    def period(self) -> float:
        """Period of the orbit 2 pi / omega [s]."""
        return 2 * math.pi / self.omega


SWITCHES = ("v_hat", "reference")


@dataclass(frozen=True)
class Control:
    """Feedback gain and sensing window."""

    K: float = 1.5
    """Gain on the x xdot^2 term of law (8) [s^2/m^3... per unit, as in the paper]."""
    dt: float = 0.005
    """Event-count window [s] (assumed: 5 ms)."""
    u_max: float | None = None
    """Duty-cycle saturation |u| <= u_max, None for none."""
    alpha_q: float | None = None
    """Calibrated K1 constant [m^2/s per count] (ebvs-cert calibrate writes it); None: not calibrated."""
    alpha_l: float | None = None
    """Calibrated K2 constant [m/s per count]; None: not calibrated."""
    switch: str = "reference"
    """What picks the forward or backward plant constants of law (8): "reference" (the default:
    the sign of the orbit's velocity a omega cos(omega t)), or "v_hat" (the paper's choice: the
    sign of the velocity estimate). With events in the loop the paper's switch loses 10 % of the
    amplitude and shifts the centre by -0.1 m (the DVS dead zone after each reversal holds
    v_hat near 0, where the tanh blend mixes the constants); the reference switch holds the
    orbit (README, Simulation)."""
    median: int = 3
    """Windows in the median filter of each estimate (odd; 1: none), read by the simulator, the
    runtime and the ``sampled`` certificate alike."""

    def __post_init__(self) -> None:
        if isinstance(self.median, bool) or not isinstance(self.median, (int, np.integer)) \
                or self.median < 1 or self.median % 2 == 0:
            raise ConfigError(f"Control.median must be an odd integer >= 1, got {self.median!r}")
        if self.switch not in SWITCHES:
            raise ConfigError(f"Control.switch must be one of {SWITCHES}, got {self.switch!r}")
        check_positive("Control.K", self.K)
        check_positive("Control.dt", self.dt)
        if self.u_max is not None:
            check_positive("Control.u_max", self.u_max)
        for name in ("alpha_q", "alpha_l"):
            v = getattr(self, name)
            if v is not None:
                check_finite(f"Control.{name}", v)
                if v == 0:
                    raise ConfigError(f"Control.{name} must be non-zero")


@dataclass(frozen=True)
class IssEnvelope:
    """Estimation-error envelope entering Corollary 2 (inputs, as in the paper's Remark)."""

    h_max: float = 0.0813
    """Bound on |x xdot| [m^2/s] (paper's Remark)."""
    v_max: float = 0.4567
    """Bound on |xdot| [m/s] (paper's Remark)."""
    eps_q: float = 0.0454
    """Normalised error bound of the quadratic estimate [m^2/s] (paper's Remark)."""
    eps_l: float = 0.14
    """Normalised error bound of the linear estimate [m/s] (paper's Remark)."""

    def __post_init__(self) -> None:
        for name in ("h_max", "v_max", "eps_q", "eps_l"):
            v = getattr(self, name)
            check_finite(f"IssEnvelope.{name}", v)
            if v < 0:
                raise ConfigError(f"IssEnvelope.{name} must be >= 0, got {v}")

    def disturbance_bound(self, K: float) -> float:
        """Bound on the acceleration disturbance K (h eps_l + v eps_q + eps_q eps_l) (Corollary 2).

        Parameters
        ----------
        K : float
            Gain of law (8).

        Returns
        -------
        float
            d_max [m/s^2].
        """
        return K * (self.h_max * self.eps_l + self.v_max * self.eps_q + self.eps_q * self.eps_l)


def _replace_section(obj: Any, section: str, values: Mapping[str, Any]) -> Any:
    """``obj`` with the fields of ``values`` replaced; unknown keys and bad values raise."""
    names = {f.name for f in dataclasses.fields(obj)}
    unknown = set(values) - names
    if unknown:
        raise ConfigError(
            f"unknown key(s) {sorted(unknown)} in section [{section}]; "
            f"valid keys: {sorted(names)}"
        )
    vals = dict(values)
    if "u_range" in vals:
        vals["u_range"] = tuple(vals["u_range"])
    if "weights" in vals and vals["weights"] is not None:
        vals["weights"] = tuple(tuple(r) for r in vals["weights"])
    try:
        return dataclasses.replace(obj, **vals)
    except TypeError as exc:
        raise ConfigError(f"invalid value in section [{section}]: {exc}") from exc


def _default_quadratic_kernel() -> Kernel:
    return Kernel(nu=40, nv=40, offset_u=0.0, offset_v=-150.0)


def _default_linear_kernel() -> Kernel:
    return Kernel(nu=40, nv=40, offset_u=0.0, offset_v=150.0)


def _default_linear_pattern() -> Pattern:
    return Pattern(expr="k*u", params={"k": 2.205e-3})


@dataclass(frozen=True)
class Setup:
    """The whole experimental setup; :func:`paper_setup` gives the paper's.

    Raises
    ------
    KernelError
        If a kernel does not fit on the sensor.
    """

    camera: Camera = field(default_factory=Camera)
    """The event camera."""
    kernel_q: Kernel = field(default_factory=_default_quadratic_kernel)
    """Kernel K1 over the quadratic pattern (top of the monitor)."""
    kernel_l: Kernel = field(default_factory=_default_linear_kernel)
    """Kernel K2 over the linear pattern (bottom of the monitor)."""
    pattern_q: Pattern = field(default_factory=Pattern)
    """Quadratic pattern f(u) = -u^2 / (2 sigma^2) seen by K1 (its estimate isolates x xdot)."""
    pattern_l: Pattern = field(default_factory=_default_linear_pattern)
    """Linear pattern f(u) = k u seen by K2 (its estimate isolates xdot)."""
    plant: Plant = field(default_factory=Plant)
    """The car's identified longitudinal model."""
    orbit: Orbit = field(default_factory=Orbit)
    """The target limit cycle x* = a sin(omega t)."""
    control: Control = field(default_factory=Control)
    """Gain, window and switching of law (8)."""
    iss: IssEnvelope = field(default_factory=IssEnvelope)
    """The estimation-error envelope of Corollary 2."""
    limits: Limits = field(default_factory=Limits)
    """What a gain design must respect (read by :mod:`ebvs_cert.design` only)."""

    def __post_init__(self) -> None:
        self.kernel_q.pixel_box(self.camera)
        self.kernel_l.pixel_box(self.camera)

    @property
    def delta(self) -> float:
        """delta = K a^2 of the linearisation (Corollary 1)."""
        return self.control.K * self.orbit.a**2

    def replace(self, **sections: Any) -> Setup:
        """A copy with fields of some sections replaced.

        Parameters
        ----------
        **sections : mapping or dataclass
            For each section (``camera``, ``kernel_q``, ``kernel_l``, ``pattern_q``,
            ``pattern_l``, ``plant``, ``orbit``, ``control``, ``iss``, ``limits``) either a mapping of
            the fields to change or a whole new section object.

        Returns
        -------
        Setup
            The new setup, validated.

        Raises
        ------
        ConfigError
            If a section or a field is unknown or a value is invalid.

        Examples
        --------
        >>> Setup().replace(control={"K": 2.5}, orbit={"a": 0.1}).delta
        0.025000000000000005
        """
        names = {f.name for f in dataclasses.fields(self)}
        unknown = set(sections) - names
        if unknown:
            raise ConfigError(f"unknown section(s) {sorted(unknown)}; valid sections: {sorted(names)}")
        changes = {}
        for name, values in sections.items():
            current = getattr(self, name)
            if isinstance(values, type(current)):
                changes[name] = values
            elif isinstance(values, Mapping):
                changes[name] = _replace_section(current, name, values)
            else:
                raise ConfigError(f"section [{name}] must be a table of key = value pairs")
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """The setup as nested plain dicts (TOML- and JSON-ready), one per section.

        Returns
        -------
        dict
            ``{section: {field: value}}``; sympy expressions as strings.
        """
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            sub = getattr(self, f.name)
            d = {}
            for g in dataclasses.fields(sub):
                v = getattr(sub, g.name)
                if g.name == "expr":  # a profile: its text (a sympy expression printed)
                    v = str(v)
                elif g.name == "params":
                    v = dict(v)
                elif isinstance(v, tuple):
                    v = [list(r) if isinstance(r, tuple) else r for r in v]
                d[g.name] = v
            out[f.name] = d
        return out
