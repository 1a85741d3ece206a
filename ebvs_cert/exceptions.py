"""The project's exceptions.

Each one subclasses the built-in exception a caller would expect, so that
``except ValueError`` keeps working, and each message says what failed and
what to try.
"""

from __future__ import annotations

__all__ = [
    "EbvsError",
    "ConfigError",
    "ProfileError",
    "KernelError",
    "CertificationError",
    "PeriodicSystemError",
    "EventFormatError",
    "ActuatorError",
    "CodegenError",
    "SimulationError",
    "ExecutorError",
]


class EbvsError(Exception):
    """Base class of every error raised on purpose by ebvs_cert."""


class ConfigError(EbvsError, ValueError):
    """A setup parameter or configuration file is invalid."""


class ProfileError(EbvsError, ValueError):
    """A log-intensity profile f(u) cannot be used (wrong symbols, not C^3, ...)."""


class KernelError(EbvsError, ValueError):
    """A pixel kernel does not fit the sensor or has invalid weights."""


class CertificationError(EbvsError, RuntimeError):
    """A certification step could not be carried out (not: "not certified")."""


class PeriodicSystemError(EbvsError, ValueError):
    """A periodic linear system is malformed (shape, period, non-finite entries)."""


class EventFormatError(EbvsError, ValueError):
    """Events or an event file do not fit the format (or the file is corrupt)."""


class ActuatorError(EbvsError, RuntimeError):
    """An actuator cannot be opened or refused a command."""


class CodegenError(EbvsError, RuntimeError):
    """Code generation or compilation failed (no compiler, compiler error, bad output dir)."""


class SimulationError(EbvsError, RuntimeError):
    """A simulation cannot run as asked (too short, diverged, bad output path)."""


class ExecutorError(EbvsError, ValueError):
    """A sweep cannot run where asked: a bad executor spec, dask missing, a scheduler out of reach."""
