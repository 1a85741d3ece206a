"""Gain design under limits: orbit, gain, window, median and switch, judged by the certificate of the loop that runs.

:func:`design` searches; :func:`evaluate` judges one candidate; :mod:`ebvs_cert.design.report`
writes the design's setup, report and figures and validates it in simulation;
:func:`sensitivity` steps the design's variables and plant constants, :func:`robust_check` checks
its controller at the corners and centre of a box of plant errors.
"""

from .evaluate import LIMIT_NAMES, Candidate, Evaluation, dead_zone, default_x_max, evaluate
from .search import NICE_DT, OBJECTIVES, DesignResult, DesignSpace, design
from .sensitivity import PlantBox, RobustCheck, Sensitivity, robust_check, sensitivity

__all__ = ["Candidate", "Evaluation", "evaluate", "default_x_max", "dead_zone", "LIMIT_NAMES", "DesignSpace",
           "DesignResult", "design", "OBJECTIVES", "NICE_DT", "PlantBox", "RobustCheck", "Sensitivity",
           "robust_check", "sensitivity"]
