"""The robot's loop: event sources, streaming counts, the generated controller, actuators, logs.

Modules: :mod:`.protocols` (what a source and an actuator provide), :mod:`.streaming`
(per-window counts of a live stream), :mod:`.loop` (the loop, its watchdog and summary),
:mod:`.log` (the per-window CSV log), :mod:`.sources`, :mod:`.actuators`, :mod:`.simlink`
(the simulator as a camera process on loopback).
"""

from .actuators import open_actuator
from .log import LOG_FIELDS, plot_run_log, read_run_log
from .loop import RunSummary, RuntimeConfig, Watchdog, run
from .protocols import Actuator, Source, WordSource
from .simlink import sim_in_the_loop
from .sources import open_source
from .streaming import StreamingCounter

__all__ = ["open_actuator", "LOG_FIELDS", "plot_run_log", "read_run_log", "RunSummary", "RuntimeConfig",
           "Watchdog", "run", "Actuator", "Source", "WordSource", "sim_in_the_loop", "open_source",
           "StreamingCounter"]
