"""The sampled loop over the phase of its window grid: each phase's orbit, exact rate and certificate.

The phases are ``N`` equally spaced in [0, dt), or every whole microsecond (``"us"``): the
phases a runtime can run whose window grid and reference both run on the camera's microsecond
time base (its windows start at an event's time stamp and its law reads time from the events),
dt / 1 us of them. Consecutive phases are a continuation (each phase's Newton search starts from
the previous phase's orbit); the phases are cut into blocks of consecutive phases that run where
``executor`` says (:func:`~ebvs_cert.executor.map_tasks`), each block from a cold start. A block
keeps the full orbit and certificate only of phase 0 (the simulator's and the runtime's) and of
its worst phase; of the others it keeps the summary, the certificate's figures and the motion
inside the windows, so that 5,000 phases fit in a few megabytes.

Examples
--------
>>> phase_grid(0.005, 4)
[0.0, 0.00125, 0.0025, 0.00375]
>>> len(phase_grid(0.005, "us")), phase_grid(0.005, "us")[1]
(5000, 1e-06)
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from ..exceptions import CertificationError, ConfigError
from ..executor import ExecutorSpec, map_tasks, parse_executor_spec
from ..setup import Plant, Setup
from .between import between_instants
from .discrete import DiscreteCertificate, max_discrete_rate
from .sampled import SampledLoop, SampledOrbit

__all__ = ["PHASE_QUANTUM", "PhaseResult", "certify_phase", "phase_grid", "phase_result", "scan_phases"]

#: The time base of the ``"us"`` phases [s]: the event camera's time stamps.
PHASE_QUANTUM = 1e-6
#: Phases per block when the phases are shared out among workers.
BLOCK_PHASES = 250
#: The grid phase of the simulator and the runtime: both evaluate the law's reference at
#: t_k = k dt from their first window (the runtime's clock starts at the first event).
RUNNING_PHASE = 0.0


@dataclass(frozen=True)
class PhaseResult:
    """One phase of the grid: its summary, its certificate's figures, the motion inside its windows."""

    phase: float
    """Offset of the window grid [s]."""
    rate: float
    """Exact rate [1/s] of the lifted monodromy."""
    case: dict[str, Any]
    """The orbit's summary with ``certified``, ``certified_rate``, ``kappa`` and ``status``."""
    between_kappa: float
    """The transient constant for every t (inf where it is not bounded), or nan if not certified."""
    between_gain: float
    """The largest ||d(x, v)(t_k + tau)|| / ||dz_k|| (nan if not certified)."""
    orbit: SampledOrbit | None = None
    """The full orbit, kept for phase 0 and the worst phases."""
    cert: DiscreteCertificate | None = None
    """The full certificate, kept with the orbit."""


def phase_grid(dt: float, phases: int | str) -> list[float]:
    """The phases of the window grid: ``phases`` equally spaced in [0, dt), or every whole microsecond.

    Parameters
    ----------
    dt : float
        The window [s].
    phases : int, "us" or "all"
        How many equally spaced phases, or ``"us"`` (``"all"``: the same grid).

    Returns
    -------
    list of float
        The phases [s], 0 first.

    Raises
    ------
    ConfigError
        If ``phases`` is neither a positive integer nor ``"us"`` or ``"all"``, or with those the
        window is not a whole number of microseconds.
    """
    if phases in ("us", "all"):  # "all": the same grid, the phases between proved by cells
        n = dt / PHASE_QUANTUM
        if abs(n - round(n)) > 1e-9 * max(1.0, n):  # rounding of dt's decimal only, not a fraction of a us
            raise ConfigError(f"phases {phases!r} needs a window of whole microseconds, got dt = {dt!r} s")
        return [i * PHASE_QUANTUM for i in range(round(n))]
    try:
        count = operator.index(phases) if not isinstance(phases, (bool, str)) else 0
    except TypeError:
        count = 0
    if count < 1:
        raise ConfigError(f"phases must be a positive integer, 'us' or 'all', got {phases!r}")
    return [dt * i / count for i in range(count)]


def phase_result(loop: SampledLoop, orb: SampledOrbit, cert: DiscreteCertificate) -> PhaseResult:
    """A phase's full result from its orbit and certificate (the motion inside its windows computed).

    Parameters
    ----------
    loop : SampledLoop
        The loop.
    orb : SampledOrbit
        The phase's orbit.
    cert : DiscreteCertificate
        Its certificate.

    Returns
    -------
    PhaseResult
    """
    case = {**orb.to_dict(), "certified": cert.certified,
            "certified_rate": cert.alpha if cert.certified else None,
            "kappa": cert.kappa if cert.certified else None, "status": cert.status}
    if cert.certified:
        b = between_instants(loop, orb, cert.kappa, cert.alpha)
        bk, bg = (math.inf if b.kappa is None else b.kappa), b.gain
    else:
        bk = bg = math.nan
    return PhaseResult(orb.phase, orb.rate, case, bk, bg, orb, cert)


def certify_phase(loop: SampledLoop, phase: float, z0: Any = None) -> PhaseResult:
    """The orbit, exact rate and certificate of one phase.

    Parameters
    ----------
    loop : SampledLoop
        The loop.
    phase : float
        The grid's offset [s].
    z0 : numpy.ndarray, optional
        A state near the orbit's first instant (a continuation's start).

    Returns
    -------
    PhaseResult

    Raises
    ------
    CertificationError
        If the phase has no periodic orbit the model covers, or its rate is not a number.
    """
    orb = loop.analyse(phase, z0=z0)
    if not math.isfinite(orb.rate):
        raise CertificationError(f"the rate at phase {phase * 1e3:.4f} ms is not a number ({orb.rate})")
    return phase_result(loop, orb, max_discrete_rate(list(orb.A), loop.setup.control.dt, orb.rate))


def _block(item: tuple[Setup, int, bool, Plant | None, Sequence[float]]) -> tuple[list[PhaseResult], str | None]:
    """A block of consecutive phases, a continuation from a cold start: the results, and the
    message of the first phase without an orbit (None if every phase has one)."""
    setup, median, sharp_law, law_plant, phases = item
    return _run_block(SampledLoop(setup, median=median, sharp_law=sharp_law, law_plant=law_plant), phases)


def _run_block(loop: SampledLoop, phases: Sequence[float],
               progress: Callable[[str], None] | None = None) -> tuple[list[PhaseResult], str | None]:
    out: list[PhaseResult] = []
    worst = -1  # index in out of the block's worst phase so far
    z0 = None
    for ph in phases:
        try:
            r = certify_phase(loop, ph, z0)
        except CertificationError as exc:
            return out, str(exc)
        assert r.orbit is not None  # certify_phase's result is full
        z0 = r.orbit.z[0].copy()  # the next phase's first instant is less than a window later
        if worst < 0 or r.rate < out[worst].rate:
            if worst >= 0 and out[worst].phase != RUNNING_PHASE:
                out[worst] = _light(out[worst])
            worst = len(out)
        elif r.phase != RUNNING_PHASE:
            r = _light(r)
        out.append(r)
        if progress:
            progress(f"phase {ph * 1e3:.3f} ms: rate {r.rate:.5f}/s")
    return out, None


def _light(r: PhaseResult) -> PhaseResult:
    return PhaseResult(r.phase, r.rate, r.case, r.between_kappa, r.between_gain)


def scan_phases(loop: SampledLoop, grid: Sequence[float], executor: ExecutorSpec = None,
                progress: Callable[[str], None] | None = None) -> tuple[dict[float, PhaseResult], str | None]:
    """Every phase of ``grid``: serially as one continuation, or in blocks where ``executor`` says.

    Parameters
    ----------
    loop : SampledLoop
        The loop.
    grid : sequence of float
        The phases [s], increasing.
    executor : str, Executor or Runner, optional
        Where the blocks run (:func:`~ebvs_cert.executor.map_tasks`); None: this process, one
        continuation over the whole grid.
    progress : callable, optional
        Called with a short text after each phase (serial) or each block.

    Returns
    -------
    results : dict of float to PhaseResult
        By phase; phase 0 and each block's worst phase with their full orbit and certificate.
    failure : str or None
        The message of a phase without a periodic orbit the model covers (its block stops there).
    """
    if executor is None or (isinstance(executor, str) and parse_executor_spec(executor)[0] == "serial"):
        out, failure = _run_block(loop, grid, progress)
        return {r.phase: r for r in out}, failure
    blocks = [list(grid[i:i + BLOCK_PHASES]) for i in range(0, len(grid), BLOCK_PHASES)]
    items = [(loop.setup, loop.median, loop.sharp_law, loop.law_plant, b) for b in blocks]

    def tick(done: int, total: int) -> None:
        if progress and done:
            progress(f"{min(done * BLOCK_PHASES, len(grid))} of {len(grid)} phases")

    parts = map_tasks(_block, items, executor=executor, progress=tick)
    results: dict[float, PhaseResult] = {}
    failure = None
    for out, msg in parts:
        results.update((r.phase, r) for r in out)
        failure = failure or msg
    return results, failure
