"""The robot's loop: event sources, streaming counts, the generated controller, actuators, logs."""

from .actuators import open_actuator
from .loop import RunSummary, RuntimeConfig, StreamingCounter, plot_run_log, read_run_log, run
from .simlink import sim_in_the_loop
from .sources import open_source

__all__ = ["open_actuator", "RunSummary", "RuntimeConfig", "StreamingCounter", "plot_run_log", "read_run_log",
           "run", "sim_in_the_loop", "open_source"]
