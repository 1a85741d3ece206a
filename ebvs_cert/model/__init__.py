"""The model: Theorem 1's event-rate estimator, law (8) and its linearisation, the plant, the loop.

The names load on first use (the loop models need neither the estimator's nor CasADi's stack).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..lazy import lazy_exports

#: name -> module of this package that defines it.
_LAZY = {
    **dict.fromkeys(("casadi_law", "law_expression", "linearisation", "numeric_linearisation", "numpy_law"),
                    "control_law"),
    **dict.fromkeys(("EstimatorBounds", "EstimatorDerivation", "derive_estimator", "estimator_bounds",
                     "estimator_function", "theoretical_alphas"), "estimator"),
    "MotionEnvelope": "envelope",
    "resolve_alphas": "alphas",
    "PlantModel": "plant",
}

__all__ = list(_LAZY)

__getattr__, __dir__ = lazy_exports(__name__, _LAZY)


if TYPE_CHECKING:  # pragma: no cover
    from .alphas import resolve_alphas  # noqa: F401
    from .control_law import casadi_law, law_expression, linearisation, numeric_linearisation, numpy_law  # noqa: F401
    from .envelope import MotionEnvelope  # noqa: F401
    from .estimator import (  # noqa: F401
        EstimatorBounds,
        EstimatorDerivation,
        derive_estimator,
        estimator_bounds,
        estimator_function,
        theoretical_alphas,
    )
    from .plant import PlantModel  # noqa: F401
