"""ebvs_cert: certified event-based visual servoing.

The flat namespace holds what a user needs (as python-control's does); the
subpackages hold one concept a module, imports flowing one way::

    setup -> model -> certify, events -> codegen -> sim -> runtime, design -> paper -> cli

``ebvs_cert.design.design(setup)`` designs gains under ``setup.limits`` (the subpackage and the
function share the name, so the facade exports only its result types).

Every name but the errors loads on first use (sympy, cvxpy, numba and casadi are heavy),
so ``import ebvs_cert`` and ``ebvs-cert --version`` stay quick.

Examples
--------
>>> import ebvs_cert as ec
>>> s = ec.paper_setup().replace(control={"K": 2.0})
>>> s.control.K
2.0
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .exceptions import (
    ActuatorError,
    CertificationError,
    CodegenError,
    ConfigError,
    EbvsError,
    EventFormatError,
    ExecutorError,
    KernelError,
    PeriodicSystemError,
    ProfileError,
    SimulationError,
)
from .lazy import lazy_exports

__version__ = "0.1.0"

#: Facade names loaded on first use, and the module that defines each.
_LAZY = {
    "paper_setup": "setup",
    "load_setup": "setup",
    "Setup": "setup",
    "Camera": "setup",
    "Control": "setup",
    "IssEnvelope": "setup",
    "Kernel": "setup",
    "Orbit": "setup",
    "Pattern": "setup",
    "Plant": "setup",
    "Limits": "setup",
    "derive_estimator": "model",
    "estimator_bounds": "model",
    "MotionEnvelope": "model",
    "PeriodicSystem": "certify",
    "floquet": "certify",
    "certify_setup": "certify",
    "SetupCertificate": "certify",
    "certify_ltv": "certify.pipeline",
    "LtvCertificate": "certify.pipeline",
    "stability_map": "certify",
    "count_file": "events",
    "open_events": "events",
    "KernelBox": "events",
    "generate": "codegen",
    "simulate": "sim",
    "SimConfig": "sim",
    "SimulationResult": "sim",
    "plot_simulation": "sim",
    "run": "runtime",
    "RuntimeConfig": "runtime",
    "RunSummary": "runtime",
    "open_source": "runtime",
    "open_actuator": "runtime",
    "sim_in_the_loop": "runtime",
    "plot_run_log": "runtime",
    "DesignSpace": "design",
    "DesignResult": "design",
    "map_tasks": "executor",
}

__all__ = [
    "__version__", "EbvsError", "ConfigError", "ProfileError", "KernelError",
    "CertificationError", "PeriodicSystemError", "ExecutorError", "EventFormatError", "ActuatorError", "CodegenError",
    "SimulationError", *_LAZY,
]

__getattr__, __dir__ = lazy_exports(__name__, _LAZY)


if TYPE_CHECKING:  # pragma: no cover
    from .certify import PeriodicSystem, SetupCertificate, certify_setup, floquet, stability_map  # noqa: F401
    from .certify.pipeline import LtvCertificate, certify_ltv  # noqa: F401
    from .codegen import generate  # noqa: F401
    from .design import DesignResult, DesignSpace  # noqa: F401
    from .events import KernelBox, count_file, open_events  # noqa: F401
    from .executor import map_tasks  # noqa: F401
    from .model import MotionEnvelope, derive_estimator, estimator_bounds  # noqa: F401
    from .runtime import (  # noqa: F401
        RunSummary,
        RuntimeConfig,
        open_actuator,
        open_source,
        plot_run_log,
        run,
        sim_in_the_loop,
    )
    from .setup import (  # noqa: F401
        Camera,
        Control,
        IssEnvelope,
        Kernel,
        Limits,
        Orbit,
        Pattern,
        Plant,
        Setup,
        load_setup,
        paper_setup,
    )
    from .sim import SimConfig, SimulationResult, plot_simulation, simulate  # noqa: F401
