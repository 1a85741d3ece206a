"""The model: Theorem 1's event-rate estimator, law (8) and its linearisation, the plant."""

from .control_law import casadi_law, law_expression, linearisation, numeric_linearisation, numpy_law
from .estimator import (
    EstimatorBounds,
    EstimatorDerivation,
    MotionEnvelope,
    derive_estimator,
    estimator_bounds,
    estimator_function,
    resolve_alphas,
    theoretical_alphas,
)
from .plant import PlantModel

__all__ = ["casadi_law", "law_expression", "linearisation", "numeric_linearisation", "numpy_law",
           "EstimatorBounds", "EstimatorDerivation", "MotionEnvelope", "derive_estimator", "estimator_bounds",
           "estimator_function", "resolve_alphas", "theoretical_alphas", "PlantModel"]
