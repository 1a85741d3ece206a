"""Simulation: the DVS camera model, the closed loop with events in it, the estimator study."""

from .closed_loop import SimConfig, SimulationResult, orbit_metrics, plot_simulation, simulate
from .dvs import DvsCamera, DvsParams
from .study import calibrate_alphas, estimator_study

__all__ = ["SimConfig", "SimulationResult", "orbit_metrics", "plot_simulation", "simulate", "DvsCamera",
           "DvsParams", "calibrate_alphas", "estimator_study"]
