"""ebvs_cert: certified event-based visual servoing.

The flat namespace holds what a user needs (as python-control's does); the
subpackages hold one concept a module, imports flowing one way::

    setup -> model -> certify, events -> codegen -> sim -> runtime -> paper -> cli

Heavy parts (cvxpy, numba, casadi) load on first use of a name that needs them,
so ``import ebvs_cert`` and ``ebvs-cert --version`` stay quick.

Examples
--------
>>> import ebvs_cert as ec
>>> s = ec.paper_setup().replace(control={"K": 2.0})
>>> s.control.K
2.0
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from .exceptions import (
    ActuatorError,
    CertificationError,
    CodegenError,
    ConfigError,
    EbvsError,
    EventFormatError,
    KernelError,
    PeriodicSystemError,
    ProfileError,
    SimulationError,
)
from .setup import Camera, Control, IssEnvelope, Kernel, Orbit, Pattern, Plant, Setup, load_setup, paper_setup

__version__ = "0.1.0"

#: Facade names loaded on first use, and the module that defines each.
_LAZY = {
    "derive_estimator": "model.estimator",
    "estimator_bounds": "model.estimator",
    "MotionEnvelope": "model.estimator",
    "PeriodicSystem": "certify.ltv",
    "floquet": "certify.ltv",
    "certify_setup": "certify.orbit",
    "SetupCertificate": "certify.orbit",
    "stability_map": "certify.maps",
    "count_file": "events.counting",
    "open_events": "events.io",
    "KernelBox": "events.types",
    "generate": "codegen",
    "simulate": "sim.closed_loop",
    "SimConfig": "sim.closed_loop",
    "run": "runtime.loop",
    "RuntimeConfig": "runtime.loop",
}

__all__ = [
    "__version__", "paper_setup", "load_setup", "Setup", "Camera", "Control", "IssEnvelope", "Kernel",
    "Orbit", "Pattern", "Plant", "EbvsError", "ConfigError", "ProfileError", "KernelError",
    "CertificationError", "PeriodicSystemError", "EventFormatError", "ActuatorError", "CodegenError",
    "SimulationError", *_LAZY,
]


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'ebvs_cert' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


if TYPE_CHECKING:  # pragma: no cover
    from .certify.ltv import PeriodicSystem, floquet  # noqa: F401
    from .certify.maps import stability_map  # noqa: F401
    from .certify.orbit import SetupCertificate, certify_setup  # noqa: F401
    from .codegen import generate  # noqa: F401
    from .events.counting import count_file  # noqa: F401
    from .events.io import open_events  # noqa: F401
    from .events.types import KernelBox  # noqa: F401
    from .model.estimator import MotionEnvelope, derive_estimator, estimator_bounds  # noqa: F401
    from .runtime.loop import RuntimeConfig, run  # noqa: F401
    from .sim.closed_loop import SimConfig, simulate  # noqa: F401
