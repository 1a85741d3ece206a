"""The design search: a sweep of the certified candidates, then a local pattern search.

Why a sweep and a pattern search rather than a gradient optimiser: every candidate is
judged by the certification engine (a periodic orbit by Newton, its lifted monodromy, a
verified certificate, the worst-case radius), which is piecewise smooth at best (the
window grid ties omega to dt, the median switches its selection, a window can land on a
reversal) and undefined where there is no orbit. The sweep finds the feasible region and
its best corner; the pattern search (steps halving on a, K and the period's lattice of
windows) refines it; the discrete variables (window, median, switch) are then tried at
the refined point. Every number in the result is a certificate's, never a surrogate's.

Examples
--------
>>> space = DesignSpace(grid=2, rounds=0, discrete=False)
>>> space.K
(0.5, 4.0)
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..certify.loop_models import DEFAULT_PHASES, ENVELOPE_MARGIN
from ..exceptions import ConfigError
from ..executor import map_tasks, open_executor
from ..setup import SWITCHES, Setup, setup_to_toml
from .evaluate import LIMIT_NAMES, Candidate, Evaluation, dead_zone, default_x_max, evaluate, pattern_problem
from .sensitivity import PlantBox, RobustCheck, robust_check, screen_box

__all__ = ["DesignSpace", "DesignResult", "design", "OBJECTIVES", "NICE_DT", "SCREEN_PHASES"]

#: What the design optimises: the certified radius over a (subject to the rate limit), the rate, or the
#: largest radius over a among the plants of a parameter box (checked at its corners and centre).
OBJECTIVES = ("radius", "rate", "robust")
#: Phases of the window grid each candidate of the search is certified at (and the refined worst): a
#: candidate that holds only at phase 0 (a window instant clear of a reversal's stuck interval by
#: luck) is dropped early; the readback then certifies the best over DEFAULT_PHASES and the refined worst.
SCREEN_PHASES = 4
#: Windows the discrete stage tries, within [dt_min, dt_max] [s].
NICE_DT = (0.002, 0.0025, 0.003, 0.004, 0.005, 0.006, 0.0075, 0.01, 0.0125, 0.015, 0.02)


@dataclass(frozen=True)
class DesignSpace:
    """Where the search looks, and how hard."""

    a: tuple[float, float] | None = None
    """Amplitude range [m]; None: from the dead-zone limit up to the travel limit over the envelope margin."""
    period: tuple[float, float] = (0.75, 3.0)
    """Orbit period range [s] (omega = 2 pi / period; the period is a whole number of windows)."""
    K: tuple[float, float] = (0.5, 4.0)
    """Gain range (searched on a log scale)."""
    grid: int = 3
    """Points per continuous axis in the sweep."""
    rounds: int = 3
    """Rounds of the pattern search (each halves the steps)."""
    discrete: bool = True
    """Try the windows of :data:`NICE_DT` within the limits, the medians 1, 3, 5 and both switches at the
    refined point."""
    medians: tuple[int, ...] = (1, 3, 5)
    """Median lengths the discrete stage tries."""
    verify: int = 6
    """Best candidates certified over the window grid's phases (as ``certify`` reads the design back), in
    order, until one holds."""
    box_phases: int = DEFAULT_PHASES
    """Objective ``robust``: phases of the window grid each plant of the box is certified at (and the refined
    worst when > 1)."""

    def __post_init__(self) -> None:
        for name in ("period", "K") + (("a",) if self.a is not None else ()):
            lo, hi = getattr(self, name)
            if not (0 < lo <= hi and math.isfinite(hi)):
                raise ConfigError(f"DesignSpace.{name} must be an increasing positive range, got {(lo, hi)}")
        if self.box_phases < 1:
            raise ConfigError(f"DesignSpace.box_phases must be >= 1, got {self.box_phases}")
        if self.grid < 1 or self.rounds < 0:
            raise ConfigError(f"DesignSpace.grid must be >= 1 and rounds >= 0, got {self.grid}, {self.rounds}")


@dataclass(frozen=True)
class DesignResult:
    """The chosen design with its evaluation, the paper's (the base setup's) beside it, and the search."""

    feasible: bool
    """A certified candidate within every limit was found."""
    objective: str
    """``radius`` or ``rate``."""
    best: Evaluation | None
    """The chosen candidate's evaluation (at the running phase)."""
    setup: Setup | None
    """The chosen design as a complete setup."""
    baseline: Evaluation
    """The base setup's own design under the same limits, same model, same error bound."""
    evaluations: tuple[Evaluation, ...]
    """Every candidate evaluated, in order."""
    reason: str
    """Why the design is what it is, or which limit is binding and the numbers that show it."""
    binding: str | None = None
    """The limit that makes the problem infeasible, None when feasible."""
    seconds: dict[str, float] = field(default_factory=dict)
    """Time of each stage [s]."""
    robust: RobustCheck | None = None
    """Objective ``robust``: the chosen design's check over the plant box (None otherwise)."""
    baseline_robust: RobustCheck | None = None
    """Objective ``robust``: the baseline's check over the same box, for comparison."""

    def to_dict(self) -> dict[str, Any]:
        """Plain data (the report's JSON).

        Returns
        -------
        dict
        """
        return {"feasible": self.feasible, "objective": self.objective, "reason": self.reason,
                "binding": self.binding, "best": None if self.best is None else self.best.to_dict(),
                "baseline": self.baseline.to_dict(), "evaluated": len(self.evaluations),
                "evaluations": [e.to_dict() for e in self.evaluations], "seconds": self.seconds,
                "design_toml": None if self.setup is None else setup_to_toml(self.setup),
                "robust": None if self.robust is None else self.robust.to_dict(),
                "baseline_robust": None if self.baseline_robust is None else self.baseline_robust.to_dict()}


def _task(item: tuple[Setup, int]) -> Evaluation:
    setup, phases = item
    return evaluate(setup, iss=True, phases=phases)


def _task_key(item: tuple[Setup, int]) -> str:
    return setup_to_toml(item[0]) + f"\nphases={item[1]}"


def _score(ev: Evaluation, objective: str) -> float:
    """Smaller is better; inf when infeasible."""
    if not ev.feasible:
        return math.inf
    return -float(ev.certified_rate or 0.0) if objective == "rate" else ev.radius_rel


def _snap(cand: Candidate, period: float) -> Candidate:
    """The candidate with its period a whole number of windows."""
    n = max(4, round(period / cand.dt))
    return replace(cand, omega=2 * math.pi / (n * cand.dt))


def _a_range(base: Setup, space: DesignSpace) -> tuple[float, float]:
    if space.a is not None:
        return space.a
    lim = base.limits
    x_max = default_x_max(base) if lim.x_max is None else lim.x_max
    hi = x_max / ENVELOPE_MARGIN
    lo = min(dead_zone(base) / lim.dead_zone_max, hi)
    return lo, hi


def _precheck(base: Setup) -> str | None:
    """A limit no candidate can meet (or patterns the law cannot use), found without certifying anything."""
    problem = pattern_problem(base)
    if problem is not None:
        return problem
    lim, pl = base.limits, base.plant
    drag = max(abs(pl.p3_fwd) / pl.p2_fwd, abs(pl.p3_bwd) / pl.p2_bwd)
    if lim.u_max <= drag:
        return (f"u_max: u_max = {lim.u_max:g} is below the duty cycle the drag alone needs on any orbit, "
                f"max(|p3| / p2) = {drag:.4f} (forward {abs(pl.p3_fwd) / pl.p2_fwd:.4f}, backward "
                f"{abs(pl.p3_bwd) / pl.p2_bwd:.4f})")
    x_max = default_x_max(base) if lim.x_max is None else lim.x_max
    a_min = dead_zone(base) / lim.dead_zone_max
    if a_min * ENVELOPE_MARGIN >= x_max:
        return (f"x_max: the travel limit {x_max:.4f} m (patterns' width through fx, Z and the kernels) leaves no "
                f"amplitude above the dead-zone limit's a >= {a_min:.4f} m times the envelope margin "
                f"{ENVELOPE_MARGIN:g}")
    return None


def _binding(evals: list[Evaluation]) -> tuple[str, str]:
    """The limit that the candidates closest to feasible break, with the numbers."""
    orbits = [e for e in evals if not any(n == "orbit" for n, _, _ in e.violations)]
    if not orbits:
        return "orbit", f"no candidate has a certified periodic orbit (e.g. {evals[0].status})" if evals \
            else "no candidate evaluated"
    fewest = min(len(e.violations) for e in orbits)
    near = [e for e in orbits if len(e.violations) == fewest]
    counts = {n: sum(any(v[0] == n for v in e.violations) for e in near) for n in LIMIT_NAMES}
    name = max(counts, key=lambda n: counts[n])
    vals = [v for e in near for v in e.violations if v[0] == name]
    best = (max(vals, key=lambda v: v[1]) if name == "alpha_min"
            else min(vals, key=lambda v: v[1] / v[2] if v[2] else math.inf))
    verb = "largest" if name == "alpha_min" else "smallest"
    return name, (f"{name}: no candidate meets {name} = {best[2]:.4g}; the {verb} value among the "
                  f"{len(near)} candidates that break the fewest limits is {best[1]:.4g} "
                  f"({len(orbits)} certified orbits of {len(evals)} candidates)")


def design(setup: Setup, objective: str = "radius", space: DesignSpace | None = None, executor: Any = None,
           progress: Callable[[str], None] | None = None, store: Any = None,
           box: PlantBox | None = None) -> DesignResult:
    """Choose a, omega, K, dt, median and switch under ``setup.limits``, every candidate certified.

    Parameters
    ----------
    setup : Setup
        Camera, patterns, kernels, plant and ``limits``; its own orbit and control are the
        baseline (the paper's hand-picked design for the paper's setup) and the start.
    objective : str
        ``radius``: the smallest certified ISS radius over a (``sampled`` model, Theorem 1's error
        bound over each candidate's envelope), subject to the certified rate >= ``limits.alpha_min``;
        ``rate``: the largest certified rate within the limits; ``robust``: among the best candidates of
        the ``radius`` search that hold over the window grid's phases, the smallest largest radius over a
        among the plants at the corners and centre of ``box`` (law (8)'s constants nominal), each
        certified with rate >= ``limits.alpha_min`` (checked at those plants, not proved between them).
    space : DesignSpace, optional
        Ranges and effort; :class:`DesignSpace` defaults.
    executor : optional
        Where candidates are evaluated (:func:`ebvs_cert.executor.map_tasks`): ``serial`` (default),
        ``processes[:N]``, ``dask-local[:N]``, ``dask:ADDRESS``, an Executor or a dask Client.
    progress : callable, optional
        Called with one line of text after each stage and batch.
    store : str or Path, optional
        Directory of finished evaluations: a rerun with the same inputs resumes from it.
    box : PlantBox, optional
        Objective ``robust``: the relative errors on p1, p2, p3 (default +-10 % each).

    Returns
    -------
    DesignResult
        ``feasible`` False with ``binding`` naming the limit when no candidate meets the limits.

    Raises
    ------
    ConfigError
        If the objective is unknown.
    """
    if objective not in OBJECTIVES:
        raise ConfigError(f"objective must be one of {OBJECTIVES}, got {objective!r}")
    with open_executor(executor) as runner:  # one pool or cluster for every stage
        return _design(setup, objective, space or DesignSpace(), runner, progress, store, box or PlantBox())


def _design(setup: Setup, objective: str, space: DesignSpace, executor: Any,
            progress: Callable[[str], None] | None, store: Any, box: PlantBox) -> DesignResult:
    say = progress or (lambda _msg: None)
    sec: dict[str, float] = {}
    evals: list[Evaluation] = []
    seen: dict[Candidate, Evaluation] = {}

    def run(cands: list[Candidate], label: str) -> list[Evaluation]:
        new = [c for c in dict.fromkeys(cands) if c not in seen]
        if new:
            def tick(done: int, total: int) -> None:
                say(f"{label}: {done}/{total} candidates")
            out = map_tasks(_task, [(c.apply(setup), SCREEN_PHASES) for c in new], executor=executor, progress=tick,
                            store=store, key=_task_key)
            for c, e in zip(new, out):
                seen[c] = e
                evals.append(e)
        return [seen[c] for c in cands]

    t0 = time.perf_counter()
    base = Candidate.of(setup)
    baseline = run([base], "baseline")[0]
    sec["baseline"] = time.perf_counter() - t0
    pre = _precheck(setup)
    if pre is not None:
        return DesignResult(False, objective, None, None, baseline, tuple(evals), pre, pre.split(":")[0], sec)
    t0 = time.perf_counter()
    a_lo, a_hi = _a_range(setup, space)
    g = space.grid
    a_grid = np.linspace(a_lo, a_hi, g + 2)[1:-1] if g > 1 else [0.5 * (a_lo + a_hi)]
    p_grid = np.geomspace(*space.period, g) if g > 1 else [math.sqrt(space.period[0] * space.period[1])]
    k_grid = np.geomspace(*space.K, g) if g > 1 else [math.sqrt(space.K[0] * space.K[1])]
    sweep = [_snap(replace(base, a=float(a), K=float(k)), float(p)) for a in a_grid for p in p_grid for k in k_grid]
    run(sweep, "sweep")
    sec["sweep"] = time.perf_counter() - t0
    best = min(evals, key=lambda e: _score(e, objective))
    say(f"sweep: {sum(e.feasible for e in evals)} feasible of {len(evals)}")
    t0 = time.perf_counter()
    steps = {"a": (a_hi - a_lo) / (2 * (g + 1)), "logK": math.log(space.K[1] / space.K[0]) / (2 * max(g - 1, 1)),
             "logT": math.log(space.period[1] / space.period[0]) / (2 * max(g - 1, 1))}
    for r in range(space.rounds):
        if not math.isfinite(_score(best, objective)):
            break
        c = best.candidate
        T = 2 * math.pi / c.omega
        moves = [replace(c, a=min(max(c.a + s * steps["a"], a_lo), a_hi)) for s in (-1, 1)]
        moves += [replace(c, K=c.K * math.exp(s * steps["logK"])) for s in (-1, 1)]
        moves += [_snap(c, T * math.exp(s * steps["logT"])) for s in (-1, 1)]
        res = run(moves, f"refine {r + 1}/{space.rounds}")
        cand = min(res, key=lambda e: _score(e, objective))
        if _score(cand, objective) < _score(best, objective):
            best = cand
        else:
            steps = {k: v / 2 for k, v in steps.items()}
    sec["refine"] = time.perf_counter() - t0
    if space.discrete and math.isfinite(_score(best, objective)):
        t0 = time.perf_counter()
        c = best.candidate
        T = 2 * math.pi / c.omega
        lim = setup.limits
        dts = [d for d in NICE_DT if lim.dt_min <= d <= lim.dt_max]
        alts = [_snap(replace(c, dt=d), T) for d in dts]
        alts += [replace(c, median=m) for m in space.medians] + [replace(c, switch=s) for s in SWITCHES]
        res = run(alts, "window, median, switch")
        best = min([best, *res], key=lambda e: _score(e, objective))
        sec["discrete"] = time.perf_counter() - t0
    if not best.feasible:
        name, why = _binding(evals)
        return DesignResult(False, objective, None, None, baseline, tuple(evals), why, name, sec)
    # the readback: the best candidates over the grid's phases, as `certify` checks them
    t0 = time.perf_counter()
    ranked = sorted((e for e in evals if e.feasible), key=lambda e: _score(e, objective))
    if objective == "robust":  # first the candidates whose rate holds at the box's corners (a quick look)
        ranked, fail = _screen(setup, ranked, max(space.verify, 1), box, executor, store, say)
        sec["box screen"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        if not ranked:
            why = (f"robust: no candidate of the search holds at the {len(box.plants(setup.plant)) - 1} corners of the "
                   f"box +-({box.p1:g}, {box.p2:g}, {box.p3:g}) on (p1, p2, p3) (rate certificate at the running "
                   f"phase); the best by nominal radius: {fail[1] if fail else 'none feasible'}")
            return DesignResult(False, objective, None, None, baseline, tuple(evals), why,
                                fail[0] if fail else "robust", sec)
    ranked = ranked[:max(space.verify, 1)]
    cands = list(dict.fromkeys(e.candidate for e in [*ranked, baseline]))  # the baseline may rank among the best
    items = [(c.apply(setup), DEFAULT_PHASES) for c in cands]
    done = dict(zip(cands, map_tasks(_task, items, executor=executor, store=store, key=_task_key,
                                     progress=lambda d, n: say(f"every grid phase: {d}/{n} candidates"))))
    baseline = done[baseline.candidate]
    held = [done[e.candidate] for e in ranked if done[e.candidate].feasible]
    sec["phases"] = time.perf_counter() - t0
    if not held:
        first = done[ranked[0].candidate]
        why = (f"none of the {len(ranked)} best candidates holds at every phase of the window grid (e.g. "
               f"{first.status}; limits broken: {', '.join(v[0] for v in first.violations) or 'none'})")
        return DesignResult(False, objective, None, None, baseline, tuple(evals), why, "phases", sec)
    if objective == "robust":
        return _robust(setup, held, baseline, evals, box, space.box_phases, executor, store, say, sec)
    best = min(held, key=lambda e: _score(e, objective))
    chosen = best.candidate.apply(setup)
    if objective == "radius":
        why = (f"smallest certified radius over a, {best.radius_rel:.4g}, among {len(evals)} candidates with rate "
               f">= {setup.limits.alpha_min:g}/s, certified over {DEFAULT_PHASES} phases of the window grid and the "
               f"refined worst (the baseline's, the same way: {baseline.radius_rel:.4g})")
    else:
        why = (f"largest certified rate, {best.certified_rate:.4g}/s, among {len(evals)} candidates within the "
               f"limits (the baseline's: {baseline.certified_rate or 0.0:.4g}/s)")
    return DesignResult(True, objective, best, chosen, baseline, tuple(evals), why, None, sec)


def _screen(setup: Setup, ranked: list[Evaluation], want: int, box: PlantBox, executor: Any, store: Any,
            say: Callable[[str], None]) -> tuple[list[Evaluation], tuple[str, str] | None]:
    """The ranked candidates whose rate holds at the box's corners, in order, screened in batches until ``want``."""
    kept: list[Evaluation] = []
    first: tuple[str, str] | None = None
    for i in range(0, len(ranked), want):
        batch = ranked[i:i + want]
        res = screen_box([e.candidate.apply(setup) for e in batch], box, executor, store, say)
        kept += [e for e, bad in zip(batch, res) if bad is None]
        first = first or next((bad for bad in res if bad is not None), None)
        if len(kept) >= want:
            break
    return kept, first


def _robust(setup: Setup, held: list[Evaluation], baseline: Evaluation, evals: list[Evaluation], box: PlantBox,
            phases: int, executor: Any, store: Any, say: Callable[[str], None], sec: dict[str, float]) -> DesignResult:
    """Objective ``robust``: the held candidates checked over the plant box, the smallest worst radius chosen."""
    t0 = time.perf_counter()
    checks = []
    for i, e in enumerate(held):
        checks.append(robust_check(e.candidate.apply(setup), box, phases, executor, store, centre=e,
                                   progress=lambda m, i=i: say(f"candidate {i + 1}/{len(held)}, {m}")))
    base_rc = (robust_check(setup, box, phases, executor, store, centre=baseline,
                            progress=lambda m: say(f"baseline, {m}")) if baseline.certified else None)
    sec["robust"] = time.perf_counter() - t0
    ok = [(e, rc) for e, rc in zip(held, checks) if rc.holds]
    n_pl = len(box.plants(setup.plant))
    if not ok:
        name, why = checks[0].failure() or ("robust", "no candidate holds over the box")
        why = (f"robust: none of the {len(held)} best candidates holds at the {n_pl - 1} corners and the centre of "
               f"the box +-({box.p1:g}, {box.p2:g}, {box.p3:g}) on (p1, p2, p3); the best by nominal radius: {why}")
        return DesignResult(False, "robust", None, None, baseline, tuple(evals), why, name, sec, None, base_rc)
    best, rc = min(ok, key=lambda t: t[1].worst_radius_rel)
    base_txt = ("not certified" if base_rc is None else
                f"{base_rc.worst_radius_rel:.4g}" + ("" if base_rc.holds else " (does not hold over the box)"))
    why = (f"smallest largest certified radius over a among the plants at the {n_pl - 1} corners and centre of "
           f"the box +-({box.p1:g}, {box.p2:g}, {box.p3:g}) on (p1, p2, p3), {rc.worst_radius_rel:.4g} (nominal "
           f"{best.radius_rel:.4g}), rate >= {setup.limits.alpha_min:g}/s at each (worst {rc.worst_rate:.4g}/s); "
           f"{len(ok)} of {len(held)} candidates hold there; checked at those plants, not proved between them "
           f"(the baseline's largest radius over a there: {base_txt})")
    return DesignResult(True, "robust", best, best.candidate.apply(setup), baseline, tuple(evals), why, None, sec,
                        rc, base_rc)
