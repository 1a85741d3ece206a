"""Setup description: camera, kernels, patterns, plant, orbit and gain.

Every parameter set is a frozen dataclass with its unit in the field
docstring and its validation in ``__post_init__``; sweeps use
:func:`dataclasses.replace`.  :func:`paper_setup` is the paper's setup and the
default of every command; :func:`load_setup` overrides any field from a TOML
file.

Values the paper does not print (focal length, distance, threshold, kernel
size, window) are assumptions chosen for a Prophesee EVK4 (IMX636, 1280 x 720,
4.86 um pixels) with an 8 mm lens, 0.4 m from the monitor, on a 1/10-scale car.
They are marked ``assumed`` in :data:`PAPER_ASSUMPTIONS`.

Examples
--------
>>> s = paper_setup()
>>> round(s.orbit.a * s.orbit.a * s.control.K, 4)   # delta = K a^2
0.0486
>>> from dataclasses import replace
>>> replace(s.orbit, a=0.1).a
0.1
"""

from __future__ import annotations

import dataclasses
import math
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import sympy as sp

from .exceptions import ConfigError, KernelError, ProfileError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "Camera",
    "Kernel",
    "Pattern",
    "Plant",
    "Orbit",
    "Control",
    "IssEnvelope",
    "Setup",
    "paper_setup",
    "load_setup",
    "PAPER_ASSUMPTIONS",
    "U",
]

#: The horizontal pixel coordinate of a profile f(u), relative to the principal point.
U = sp.Symbol("u", real=True)


def _positive(name: str, value: float) -> None:
    if not (isinstance(value, (int, float, np.floating, np.integer)) and math.isfinite(value)):
        raise ConfigError(f"{name} must be a finite number, got {value!r}")
    if value <= 0:
        raise ConfigError(f"{name} must be positive, got {value!r}")


def _finite(name: str, value: float) -> None:
    if not (isinstance(value, (int, float, np.floating, np.integer)) and math.isfinite(value)):
        raise ConfigError(f"{name} must be a finite number, got {value!r}")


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
        _positive("Camera.fx", self.fx)
        _positive("Camera.Z", self.Z)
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
        _finite("Kernel.offset_u", self.offset_u)
        _finite("Kernel.offset_v", self.offset_v)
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
        """Weights as an (nv, nu) array."""
        if self.weights is None:
            return np.ones((self.nv, self.nu))
        return np.asarray(self.weights, dtype=float)

    def column_u(self) -> np.ndarray:
        """The u coordinate of each kernel column [px]."""
        return self.offset_u + np.arange(self.nu) - (self.nu - 1) / 2.0

    def column_weights(self) -> np.ndarray:
        """Sum of weights of each column (f depends on u only)."""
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


def _parse_profile(expr: Any, param_names: set[str]) -> sp.Expr:
    local = {name: sp.Symbol(name, positive=True) for name in param_names}
    local["u"] = U
    try:
        e = sp.sympify(expr, locals=local) if isinstance(expr, str) else sp.sympify(expr)
    except (sp.SympifyError, SyntaxError, TypeError) as exc:
        raise ProfileError(f"cannot parse profile {expr!r}: {exc}") from exc
    if not isinstance(e, sp.Expr):
        raise ProfileError(f"profile {expr!r} is not a scalar expression")
    # Map any plain Symbol('u') the caller built to our real u.
    e = e.subs({s: U for s in e.free_symbols if s.name == "u" and s != U})
    return e


@dataclass(frozen=True)
class Pattern:
    """A horizontally varying log-intensity pattern f(u) on the monitor.

    ``expr`` is a sympy expression (or string) in ``u`` [px] and in the named
    parameters of ``params``; parameters without a value stay symbolic in the
    symbolic derivations.
    """

    expr: Any = "-u**2/(2*sigma**2)"
    """Log intensity f(u) seen at image column u [px] when the robot is at x = 0."""
    params: Any = field(default_factory=lambda: {"sigma": 330.0})
    """Parameter values, e.g. {"sigma": 330.0} [px] (Table 1 value, assumed default)."""
    u_range: tuple[float, float] = (-1200.0, 1200.0)
    """Image columns [px] over which the monitor shows the profile."""

    def __post_init__(self) -> None:
        params = dict(self.params or {})
        for k, v in params.items():
            if not isinstance(k, str) or not k.isidentifier():
                raise ProfileError(f"parameter name {k!r} is not an identifier")
            if v is not None:
                _finite(f"Pattern.params[{k!r}]", v)
        object.__setattr__(self, "params", tuple(sorted(params.items())))
        e = _parse_profile(self.expr, set(params))
        extra = {s.name for s in e.free_symbols} - {"u"} - set(params)
        if extra:
            raise ProfileError(
                f"profile {self.expr!r} must be a function of u alone, but it also depends "
                f"on {sorted(extra)}; give them values as parameters "
                f"(e.g. params={{{sorted(extra)[0]!r}: 1.0}})"
            )
        if U not in e.free_symbols:
            raise ProfileError(
                f"profile {self.expr!r} does not depend on u: a uniform pattern produces no "
                "events under horizontal motion"
            )
        object.__setattr__(self, "expr", e)
        lo, hi = self.u_range
        _finite("Pattern.u_range[0]", lo)
        _finite("Pattern.u_range[1]", hi)
        if not lo < hi:
            raise ProfileError(f"Pattern.u_range must be increasing, got {self.u_range}")
        object.__setattr__(self, "u_range", (float(lo), float(hi)))

    @property
    def param_dict(self) -> dict[str, float | None]:
        return dict(self.params)

    def symbols(self) -> dict[str, sp.Symbol]:
        """The parameter symbols used in ``expr``."""
        names = {name for name, _ in self.params}
        return {s.name: s for s in self.expr.free_symbols if s.name in names}

    def numeric_expr(self) -> sp.Expr:
        """``expr`` with every parameter that has a value substituted.

        Raises
        ------
        ProfileError
            If a parameter has no value.
        """
        syms = self.symbols()
        subs = {}
        for name, v in self.params:
            if name in syms:
                if v is None:
                    raise ProfileError(f"parameter {name!r} needs a value for numeric work")
                subs[syms[name]] = v
        return self.expr.subs(subs)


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
            _positive(f"Plant.{name}", getattr(self, name))
        _finite("Plant.p3_fwd", self.p3_fwd)
        _finite("Plant.p3_bwd", self.p3_bwd)

    def switch(self, v):
        """Forward weight s(v) = (1 + tanh(beta v)) / 2."""
        return 0.5 * (1.0 + np.tanh(self.beta * np.asarray(v, dtype=float)))

    def params_at(self, v) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Blended (p1, p2, p3) at velocity v [m/s]."""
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
        _positive("Orbit.a", self.a)
        _positive("Orbit.omega", self.omega)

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
    switch: str = "v_hat"
    """What picks the forward or backward plant constants of law (8): "v_hat" (the paper: the
    sign of the velocity estimate), or "reference" (the sign of the orbit's velocity
    a omega cos(omega t), the switching the certificate's linearisation assumes)."""

    def __post_init__(self) -> None:
        if self.switch not in SWITCHES:
            raise ConfigError(f"Control.switch must be one of {SWITCHES}, got {self.switch!r}")
        _positive("Control.K", self.K)
        _positive("Control.dt", self.dt)
        if self.u_max is not None:
            _positive("Control.u_max", self.u_max)
        for name in ("alpha_q", "alpha_l"):
            v = getattr(self, name)
            if v is not None:
                _finite(f"Control.{name}", v)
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
            _finite(f"IssEnvelope.{name}", v)
            if v < 0:
                raise ConfigError(f"IssEnvelope.{name} must be >= 0, got {v}")

    def disturbance_bound(self, K: float) -> float:
        """Bound on the acceleration disturbance K (h eps_l + v eps_q + eps_q eps_l)."""
        return K * (self.h_max * self.eps_l + self.v_max * self.eps_q + self.eps_q * self.eps_l)


def _default_quadratic_kernel() -> Kernel:
    return Kernel(nu=40, nv=40, offset_u=0.0, offset_v=-150.0)


def _default_linear_kernel() -> Kernel:
    return Kernel(nu=40, nv=40, offset_u=0.0, offset_v=150.0)


def _default_linear_pattern() -> Pattern:
    return Pattern(expr="k*u", params={"k": 2.205e-3})


@dataclass(frozen=True)
class Setup:
    """The whole experimental setup; :func:`paper_setup` gives the paper's."""

    camera: Camera = field(default_factory=Camera)
    kernel_q: Kernel = field(default_factory=_default_quadratic_kernel)
    """Kernel K1 over the quadratic pattern (top of the monitor)."""
    kernel_l: Kernel = field(default_factory=_default_linear_kernel)
    """Kernel K2 over the linear pattern (bottom of the monitor)."""
    pattern_q: Pattern = field(default_factory=Pattern)
    pattern_l: Pattern = field(default_factory=_default_linear_pattern)
    plant: Plant = field(default_factory=Plant)
    orbit: Orbit = field(default_factory=Orbit)
    control: Control = field(default_factory=Control)
    iss: IssEnvelope = field(default_factory=IssEnvelope)

    def __post_init__(self) -> None:
        self.kernel_q.pixel_box(self.camera)
        self.kernel_l.pixel_box(self.camera)

    @property
    def delta(self) -> float:
        """delta = K a^2 of the linearisation."""
        return self.control.K * self.orbit.a**2

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            sub = getattr(self, f.name)
            d = {}
            for g in dataclasses.fields(sub):
                v = getattr(sub, g.name)
                if isinstance(v, sp.Basic):
                    v = str(v)
                elif g.name == "params":
                    v = dict(v)
                elif isinstance(v, tuple):
                    v = [list(r) if isinstance(r, tuple) else r for r in v]
                d[g.name] = v
            out[f.name] = d
        return out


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
}


def paper_setup() -> Setup:
    """The paper's setup (Sec. V): plant, orbit a = 0.18 m, period 1.5 s, K = 1.5.

    See :data:`PAPER_ASSUMPTIONS` for the values the paper does not print.
    """
    return Setup()


def _replace_section(obj: Any, section: str, values: Mapping[str, Any]) -> Any:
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


def setup_from_dict(data: Mapping[str, Any], base: Setup | None = None) -> Setup:
    """Override fields of ``base`` (default: the paper's setup) from nested mappings."""
    base = base or paper_setup()
    sections = {f.name for f in dataclasses.fields(base)}
    unknown = set(data) - sections
    if unknown:
        raise ConfigError(
            f"unknown section(s) {sorted(unknown)}; valid sections: {sorted(sections)}"
        )
    changes = {}
    for name, values in data.items():
        if not isinstance(values, Mapping):
            raise ConfigError(f"section [{name}] must be a table of key = value pairs")
        changes[name] = _replace_section(getattr(base, name), name, values)
    return dataclasses.replace(base, **changes)


def load_setup(path: str | Path | None = None) -> Setup:
    """The paper's setup, with any field overridden by the TOML file at ``path``.

    Raises
    ------
    ConfigError
        If the file is missing, is not valid TOML or names an unknown field.
    """
    if path is None:
        return paper_setup()
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"configuration file {str(p)!r} does not exist")
    try:
        data = tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML: {exc}") from exc
    return setup_from_dict(data)
