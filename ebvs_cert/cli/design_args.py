"""The limit flags of ``ebvs-cert design`` (kept light: the parser imports it at start-up)."""

__all__ = ["LIMIT_FLAGS", "LIMIT_HELP"]

#: Flags that override a field of ``[limits]``.
LIMIT_FLAGS = {"alpha_min": "--alpha-min", "u_max": "--u-max", "x_max": "--x-max", "v_max": "--v-max",
               "a_max": "--a-max", "dt_min": "--dt-min", "dt_max": "--dt-max", "event_rate_max": "--event-rate-max",
               "dead_zone_max": "--dead-zone-max"}
#: What each limit flag bounds (the parser's help).
LIMIT_HELP = {"alpha_min": "smallest certified decay rate [1/s]", "u_max": "largest duty cycle, feedback included",
              "x_max": "largest |x| with the certified tube [m] (default: the patterns' width)",
              "v_max": "robot speed limit [m/s]", "a_max": "robot acceleration limit [m/s^2]",
              "dt_min": "shortest window [s]", "dt_max": "longest window [s]",
              "event_rate_max": "sensor event-rate limit per kernel [events/s]",
              "dead_zone_max": "largest DVS dead zone after a reversal, fraction of a"}
