"""Simulation: the DVS camera model, the closed loop with events in it, the estimator study.

Modules: :mod:`.dvs` (the event camera looking at the monitor), :mod:`.closed_loop` (plant,
camera, counts, filter and generated controller per window), :mod:`.motion` (open-loop
motions: the paper's Table 1 protocol and a random oscillation), :mod:`.study` (open-loop
estimator study, the paper's Table 1, and the calibration of alpha_q, alpha_l).
"""

from .closed_loop import SimConfig, SimulationResult, orbit_metrics, plot_simulation, rk4_window, simulate
from .dvs import DvsCamera, DvsParams, KernelSensor
from .motion import PhaseMotion, protocol_motion
from .study import (
    Motion,
    StudyResult,
    Table1Trial,
    calibrate_alphas,
    calibrate_from_recording,
    estimator_study,
    random_oscillation,
    table1_grid,
    table1_study,
)

__all__ = ["SimConfig", "SimulationResult", "orbit_metrics", "plot_simulation", "rk4_window", "simulate",
           "DvsCamera", "DvsParams", "KernelSensor", "Motion", "StudyResult", "calibrate_alphas",
           "calibrate_from_recording", "estimator_study", "random_oscillation", "table1_grid", "PhaseMotion",
           "protocol_motion", "Table1Trial", "table1_study"]
