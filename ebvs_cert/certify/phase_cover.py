"""Every phase of the window grid proved: cells of phases, halved where a proof fails.

:func:`cover_phases` runs :func:`~ebvs_cert.certify.phase_cells.prove_cells` over the cells
[phi_i, phi_{i+1}] of a grid of anchors (the last up to ``end``: the grid's phases wrap at dt),
a batch of consecutive cells at a time (one Green's function per batch), and halves a cell
that is not proved, or proved below ``target``, until ``min_width``. What stays unproved is
reported with its reason: a cell where a window's instant meets a velocity reversal (the
orbit starts a window at zero velocity) or a median's selection changes cannot be proved,
since the loop's linearisation jumps there; the halving isolates such phases in cells of
``min_width``.

Blocks of consecutive cells run where ``executor`` says (:func:`~ebvs_cert.executor.map_tasks`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..cache import cached_result, stored_result
from ..exceptions import CertificationError, ConfigError
from ..executor import ExecutorSpec, map_tasks, parse_executor_spec
from ..setup import Plant, Setup
from .phase_cells import CellProof, prove_cells
from .sampled import SampledLoop

__all__ = ["PhaseCover", "cover_phases", "cover_claim", "proved_cover", "stored_cover", "BATCH", "MIN_WIDTH"]

#: Cells proved together (one Green's function, one pass of the models over all their windows).
BATCH = 24
#: Cells are halved down to this width [s].
MIN_WIDTH = 1e-9
#: A cell where a window may start at zero velocity is halved on down to this width [s]: the
#: phase where a window's instant meets the velocity reversal is a point, isolated this closely.
POINT_WIDTH = 1e-12
#: The cover's anchors: every COVER_STEP of [0, dt) (cells that wide, halved where needed) [s].
COVER_STEP = 2e-6
#: A cell proved below this fraction of the worst exact rate is halved (the claim kept tight).
TARGET_FRACTION = 0.999
#: The reason of an unproved cell the certificate may leave out, near a phase where a window's instant
#: meets the orbit's velocity reversal (there a window starts at zero velocity, and the loop's
#: linearisation is not defined): a window may start at zero velocity, on the line or in the tube.
EXCLUDABLE = "may start at zero velocity or stick"
#: The same on the line itself (the orbit moved to second order over the cell): each run left out
#: must hold one such cell.
ON_LINE = "a window of the cell may start at zero velocity"
#: The widest run of cells left out around such a phase [s], and the most runs.
RUN_WIDTH = 8 * POINT_WIDTH
MAX_RUNS = 16
#: Halvings allowed per grid cell, on average over a block (the paper's setup needs about 0.25).
SPLITS_PER_CELL = 4
#: And at least this many per block (the isolation of a reversal's phase takes about 40).
MIN_SPLITS = 200
#: Grid cells per block when blocks are shared out among workers.
BLOCK_CELLS = 250


@dataclass(frozen=True)
class PhaseCover:
    """The cells that cover the phases [start, end) of the window grid and what each proved."""

    cells: tuple[CellProof, ...]
    """Every cell at its final split, in phase order."""
    start: float
    """The first phase covered [s]."""
    end: float
    """The end of the last cell [s]."""

    @property
    def proved(self) -> tuple[CellProof, ...]:
        """The proved cells."""
        return tuple(c for c in self.cells if c.proved)

    @property
    def unproved(self) -> tuple[CellProof, ...]:
        """The cells left unproved at the least width."""
        return tuple(c for c in self.cells if not c.proved)

    @property
    def rate(self) -> float:
        """The least rate proved over the proved cells (nan if none)."""
        r = [c.rate for c in self.proved]
        return min(r) if r else math.nan

    @property
    def kappa(self) -> float:
        """The largest transient constant over the proved cells (nan if none)."""
        k = [c.kappa for c in self.proved]
        return max(k) if k else math.nan

    @property
    def unproved_width(self) -> float:
        """Total width of the unproved cells [s]."""
        return float(sum(c.hi - c.lo for c in self.unproved))

    @property
    def complete(self) -> bool:
        """Whether every phase of [start, end] lies in a proved cell."""
        return not self.unproved and bool(self.cells)

    def summary(self) -> dict[str, Any]:
        """The cover in plain data: counts, the rate, the unproved cells with their reasons.

        Returns
        -------
        dict
        """
        return {"start": self.start, "end": self.end, "cells": len(self.cells), "proved_cells": len(self.proved),
                "rate": self.rate, "kappa": self.kappa, "complete": self.complete,
                "unproved_width": self.unproved_width,
                "unproved": [{"lo": c.lo, "hi": c.hi, "why": c.status} for c in self.unproved]}


def _anchor(loop: SampledLoop, phase: float, z0: Any) -> Any:
    return loop.analyse(phase, z0=z0)


def _run(loop: SampledLoop, edges: Sequence[float], target: float, min_width: float,
         progress: Callable[[str], None] | None = None) -> list[CellProof]:
    """The cells between consecutive edges, proved in batches, halved where they fail."""
    queue = [(edges[i], edges[i + 1], None) for i in range(len(edges) - 1)]
    done: list[CellProof] = []
    z0 = None
    budget = SPLITS_PER_CELL * len(queue) + MIN_SPLITS  # a wide unprovable stretch ends, unproved
    while queue:
        batch, queue = queue[:BATCH], queue[BATCH:]
        orbs, widths = [], []
        for lo, hi, seed in batch:
            try:
                orb = _anchor(loop, lo, seed if seed is not None else z0)
            except CertificationError as exc:
                done.append(CellProof(lo, hi, False, math.nan, math.nan, math.nan, f"no orbit at the anchor: {exc}"))
                continue
            z0 = orb.z[0].copy()
            orbs.append(orb)
            widths.append(hi - lo)
        proofs = prove_cells(loop, orbs, widths) if orbs else []
        split = []
        for orb, c in zip(orbs, proofs):
            if not c.proved and ("does not map into itself" in c.status or "too far from the Green" in c.status):
                c = prove_cells(loop, [orb], [c.hi - c.lo])[0]  # its own Green's function
            least = min(min_width, POINT_WIDTH) if (not c.proved and EXCLUDABLE in c.status) else min_width
            if (c.proved and c.rate >= target) or (c.hi - c.lo) / 2 < least or budget <= 0:
                done.append(c)
            else:
                budget -= 1
                mid = c.lo + (c.hi - c.lo) / 2
                split += [(c.lo, mid, orb.z[0]), (mid, c.hi, orb.z[0])]
        queue = split + queue
        if progress:
            progress(f"{len(done)} cells done, {len(queue)} to go")
    done.sort(key=lambda c: c.lo)
    return done


def _block(item: tuple[Setup, int, bool, Plant | None, Sequence[float], float, float]) -> list[CellProof]:
    setup, median, sharp_law, law_plant, edges, target, min_width = item
    return _run(SampledLoop(setup, median=median, sharp_law=sharp_law, law_plant=law_plant), edges, target, min_width)


def cover_phases(loop: SampledLoop, grid: Sequence[float], end: float, target: float = 0.0,
                 min_width: float = MIN_WIDTH, executor: ExecutorSpec = None,
                 progress: Callable[[str], None] | None = None) -> PhaseCover:
    """Prove the orbit and the rate for every phase in [grid[0], end].

    Parameters
    ----------
    loop : SampledLoop
        The loop.
    grid : sequence of float
        The cells' anchors, increasing (e.g. :func:`~ebvs_cert.certify.phase_scan.phase_grid`).
    end : float
        The last cell's end [s] (dt: the window grid's phases wrap there).
    target : float
        A proved cell whose rate is below this [1/s] is halved too (to tighten the least rate).
    min_width : float
        Cells are halved down to this width [s].
    executor : str, Executor or Runner, optional
        Where blocks of cells run (:func:`~ebvs_cert.executor.map_tasks`); None: this process.
    progress : callable, optional
        Called with a short text after each batch (serial) or block.

    Returns
    -------
    PhaseCover

    Raises
    ------
    ConfigError
        If the grid is empty or not increasing below ``end``.
    """
    edges = [float(g) for g in grid] + [float(end)]
    if len(edges) < 2 or any(b <= a for a, b in zip(edges, edges[1:])):
        raise ConfigError("the phases of a cover must increase and end below its end")
    if not (min_width > 0):
        raise ConfigError(f"min_width must be positive, got {min_width!r}")
    if executor is None or (isinstance(executor, str) and parse_executor_spec(executor)[0] == "serial"):
        return PhaseCover(tuple(_run(loop, edges, target, min_width, progress)), edges[0], edges[-1])
    blocks = [edges[i:i + BLOCK_CELLS + 1] for i in range(0, len(edges) - 1, BLOCK_CELLS)]
    items = [(loop.setup, loop.median, loop.sharp_law, loop.law_plant, b, target, min_width) for b in blocks]

    def tick(done: int, total: int) -> None:
        if progress and done:
            progress(f"{done} of {total} blocks of cells")

    parts = map_tasks(_block, items, executor=executor, progress=tick)
    cells = sorted((c for part in parts for c in part), key=lambda c: c.lo)
    return PhaseCover(tuple(cells), edges[0], edges[-1])




def cover_claim(loop: SampledLoop, exact: float, executor: ExecutorSpec = None,
                progress: Callable[[str], None] | None = None) -> tuple[PhaseCover, bool, float, str, str]:
    """The cover of every phase [0, dt) of a sampled loop, and what it lets the certificate claim.

    The claim is one rate for every phase covered: the least over the proved cells, leaving out
    the cells that stayed below ``TARGET_FRACTION`` of ``exact`` at the least width (their
    lower rates are listed). The phases it may leave out and still certify the loop are those
    of cells where a window's instant meets the orbit's velocity reversal: there the orbit
    starts a window at zero velocity and the loop's linearisation is not defined.

    Parameters
    ----------
    loop : SampledLoop
        The loop.
    exact : float
        The worst exact rate over the phases computed.
    executor : str, Executor or Runner, optional
        Where blocks of cells run.
    progress : callable, optional
        Called with a short text now and then.

    Returns
    -------
    cover : PhaseCover
    ok : bool
        Whether every phase is in a cell proved at the claimed rate but cells of at most twice
        ``POINT_WIDTH`` where a window's instant meets the velocity reversal.
    rate : float
        The rate claimed for every phase covered [1/s] (nan if none).
    covers : str
        What the claim covers.
    status : str
        What was proved, or why not.
    """
    dt = loop.setup.control.dt
    count = max(1, math.ceil(dt / COVER_STEP - 1e-9))
    target = TARGET_FRACTION * exact
    cov = cover_phases(loop, [i * COVER_STEP for i in range(count)], dt, target=target, executor=executor,
                       progress=progress)
    # cells below the target that the halving could not lift (at the least width)
    weak = [c for c in cov.proved if c.rate < target and c.hi - c.lo < 2 * MIN_WIDTH]
    weak_ids = {id(c) for c in weak}
    strong = [c for c in cov.proved if id(c) not in weak_ids]
    left = sorted(list(cov.unproved) + weak, key=lambda c: c.lo)
    rate = min((c.rate for c in strong), default=math.nan)
    # what the claim may leave out: runs of adjacent cells, each at most RUN_WIDTH wide, each holding
    # a cell whose line (the orbit moved to second order) may start a window at zero velocity, every
    # cell of it failing at zero velocity (on the line or in the tube), at most MAX_RUNS runs
    runs = _runs(left)
    ok = (bool(strong) and len(runs) <= MAX_RUNS and all(
        run[-1].hi - run[0].lo <= RUN_WIDTH and any(ON_LINE in c.status for c in run)
        and all(EXCLUDABLE in c.status for c in run) for run in runs))
    span = f"[0, {dt * 1e3:g} ms)"
    width = float(sum(c.hi - c.lo for c in left))
    where = f"every phase of the window grid in {span}"
    if left:
        places = _places(left)
        at = ", ".join(f"{lo * 1e3:.7f}" for lo, _ in places[:6]) + (", ..." if len(places) > 6 else "")
        where += f" but {len(left)} cell(s) of {width * 1e9:.3g} ns in all, at {len(places)} place(s) ({at} ms)"
    branch = sum(1 for c in strong if "undecided branch" in c.status)
    covers = (f"{where}: {len(strong)} cells, each proved whole (a tube holding the orbit of every phase of the "
              "cell, and a bound of the lifted monodromy's spectral radius over it)")
    if branch:
        covers += (f"; in {branch} of them a median's selection or a reversal's window changes: the rate there is "
                   "proved branch by branch, for every phase but those where the branch changes (the linearisation "
                   "is not defined at those)")
    zero = [c for c in left if EXCLUDABLE in c.status]
    if zero:
        covers += (f"; {len(zero)} of the cells left out fail where a window may start at zero velocity (or the car "
                   "stick), on the orbit moved over the cell or in its tube"
                   + (f": {len(runs)} run(s) of at most {RUN_WIDTH * 1e12:g} ps, each around a phase where a window's "
                      "instant meets the orbit's velocity reversal (there the loop's linearisation is not defined)"
                      if ok else ""))
    if weak:
        covers += (f"; {len(weak)} cell(s) left out are proved only at lower rates, down to "
                   f"{min(c.rate for c in weak):.6g}/s")
    other = [c for c in left if id(c) not in weak_ids and EXCLUDABLE not in c.status]
    if other:
        why: dict[str, int] = {}
        for c in other:
            key = c.status.split(" (")[0]
            why[key] = why.get(key, 0) + 1
        covers += f"; {len(other)} cell(s) left out are not proved: " + "; ".join(
            f"{k} ({v})" for k, v in sorted(why.items(), key=lambda kv: -kv[1]))
    status = f"rate {rate:.6g}/s proved for {where}" if strong else "no cell of the window grid proved"
    return cov, ok, rate, covers, status


def _runs(cells: Sequence[CellProof]) -> list[list[CellProof]]:
    """The runs of adjacent cells (in phase order)."""
    runs: list[list[CellProof]] = []
    for c in sorted(cells, key=lambda c: c.lo):
        if runs and runs[-1][-1].hi == c.lo:
            runs[-1].append(c)
        else:
            runs.append([c])
    return runs


def _places(cells: Sequence[CellProof]) -> list[tuple[float, float]]:
    """The runs of adjacent cells, as (first phase, last phase)."""
    return [(run[0].lo, run[-1].hi) for run in _runs(cells)]


def _certify_sources() -> str:
    """SHA-256 of this package's certify sources (the proof's code; the result cache's own code
    hash reads the simulator's and the model's)."""
    h = hashlib.sha256()
    here = Path(__file__).resolve().parent
    for path in sorted([*here.glob("*.py"), *here.glob("*.c")]):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()


#: The certify sources' hash when this module was loaded (the code that runs, not the files as they
#: are later): part of a stored proof's key.
CERTIFY_SOURCES = _certify_sources()


def _cover_key(loop: SampledLoop) -> dict[str, Any]:
    return {"setup": loop.setup.to_dict(), "median": loop.median, "sharp_law": loop.sharp_law,
            "law_plant": None if loop.law_plant is None else dataclasses.asdict(loop.law_plant),
            "certify": CERTIFY_SOURCES, "cells": [COVER_STEP, TARGET_FRACTION, MIN_WIDTH, BATCH]}


def proved_cover(loop: SampledLoop, exact: float, executor: ExecutorSpec = None,
                 progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """:func:`cover_claim` as plain data, stored in the result cache (keyed by the setup, the loop's
    options and the code) and read back by later runs, :func:`stored_cover` among them.

    Parameters
    ----------
    loop : SampledLoop
        The loop.
    exact : float
        The worst exact rate over the phases computed.
    executor : str, Executor or Runner, optional
        Where blocks of cells run.
    progress : callable, optional
        Called with a short text now and then.

    Returns
    -------
    dict
        ``summary`` (:meth:`PhaseCover.summary`), ``ok``, ``rate``, ``covers`` and ``status``.
    """
    def compute() -> dict[str, Any]:
        cov, ok, rate, covers, status = cover_claim(loop, exact, executor, progress)
        return {"summary": cov.summary(), "ok": ok, "rate": rate, "covers": covers, "status": status}

    if os.environ.get("EBVS_CERT_NO_STORED_PROOFS") == "1":  # computed afresh, not read back
        return compute()
    return cached_result("phase_cover", _cover_key(loop), compute,
                         valid=_is_cover)


def stored_cover(loop: SampledLoop) -> dict[str, Any] | None:
    """The proof of every phase :func:`proved_cover` stored for this loop and this code, or None.

    Parameters
    ----------
    loop : SampledLoop
        The loop.

    Returns
    -------
    dict or None
        As :func:`proved_cover` returns it; nothing is computed. None too where the environment
        sets ``EBVS_CERT_NO_STORED_PROOFS=1``.
    """
    if os.environ.get("EBVS_CERT_NO_STORED_PROOFS") == "1":  # the grid's claim alone, as before any proof
        return None
    got = stored_result("phase_cover", _cover_key(loop))
    return got if _is_cover(got) else None


def _is_cover(got: Any) -> bool:
    """Whether a stored result has the shape :func:`proved_cover` gives."""
    return isinstance(got, dict) and {"summary", "ok", "rate", "covers", "status"} <= set(got)
