"""Sensitivity of a design's certificate, and its check over a box of plant-parameter errors.

:func:`sensitivity` moves each design variable one small step either side of the design (a and K
by a stated relative step, the period by one window at fixed dt, the window dt by one window per
period at fixed period, the median by 2) and each plant constant (p1, p2, p3, forward and backward
apart) by +-e with the law's constants kept at their nominal values, and certifies each variant's
sampled loop the way the design was certified (:func:`~ebvs_cert.design.evaluate.evaluate`,
Theorem 1's error bound over the variant's own envelope): the certified radius relative to a and
the certified rate at each, and central (or one-sided) differences.

:func:`robust_check` certifies a design's controller (law (8) with the nominal constants) against
the plants at the corners and the centre of a box of relative errors on (p1, p2, p3), each
constant scaled by the same factor forward and backward. That is a check at 9 plants, not a proof
for the box: between the corners the rate and the radius are not bounded by anything proved here.

A plant error moves the loop's periodic orbit too (the law's feed-forward no longer matches the
plant); each perturbed certificate is about that loop's own orbit, whose amplitude and centre are
reported beside it.

Examples
--------
>>> box = PlantBox(0.1, 0.1, 0.1)
>>> [lab for lab, _ in box.plants(Plant())][:2]
['centre', 'p1 -10%, p2 -10%, p3 -10%']
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from ..certify.loop_models import DEFAULT_PHASES, certify_sampled_loop
from ..exceptions import ConfigError
from ..executor import map_tasks
from ..setup import Plant, Setup, setup_to_toml
from .evaluate import Candidate, Evaluation, evaluate

__all__ = ["PlantBox", "RobustCheck", "Sensitivity", "robust_check", "screen_box", "sensitivity", "perturbed_plant",
           "plot_sensitivity", "PLANT_CONSTANTS", "VARIABLES", "DEFAULT_PLANT_ERROR", "SENSITIVITY_PLANT_ERROR",
           "DEFAULT_STEP"]

#: The plant constants a parameter error moves.
PLANT_CONSTANTS = ("p1_fwd", "p2_fwd", "p3_fwd", "p1_bwd", "p2_bwd", "p3_bwd")
#: Half-width of the default plant box (relative, on p1, p2, p3).
DEFAULT_PLANT_ERROR = 0.10
#: Relative error on each plant constant in the sensitivity: small, because one constant off alone
#: (forward or backward only) moves the orbit's centre by about 1.5-5 m per unit of relative error
#: on the paper's design (the law has no position feedback to hold the centre).
SENSITIVITY_PLANT_ERROR = 0.02
#: The design variables :func:`sensitivity` steps.
VARIABLES = ("a", "K", "period", "dt", "median")
#: Relative step of a and K in the sensitivity.
DEFAULT_STEP = 0.01


def perturbed_plant(plant: Plant, scales: dict[str, float]) -> Plant:
    """The plant with some constants multiplied by factors.

    Parameters
    ----------
    plant : Plant
        The nominal plant.
    scales : dict of str to float
        Factor per constant (``p1_fwd`` ... ``p3_bwd``); the others (and ``beta``) unchanged.

    Returns
    -------
    Plant

    Raises
    ------
    ConfigError
        If a name is not a plant constant.
    """
    bad = set(scales) - set(PLANT_CONSTANTS)
    if bad:
        raise ConfigError(f"not plant constants: {sorted(bad)}; valid: {PLANT_CONSTANTS}")
    return replace(plant, **{k: getattr(plant, k) * f for k, f in scales.items()})


@dataclass(frozen=True)
class PlantBox:
    """Relative errors +-p1, +-p2, +-p3 on the plant constants (forward and backward scaled alike)."""

    p1: float = DEFAULT_PLANT_ERROR
    """Half-width on p1 (velocity damping), relative."""
    p2: float = DEFAULT_PLANT_ERROR
    """Half-width on p2 (input gain), relative."""
    p3: float = DEFAULT_PLANT_ERROR
    """Half-width on p3 (constant drag), relative."""

    def __post_init__(self) -> None:
        for name in ("p1", "p2", "p3"):
            v = getattr(self, name)
            if not (0 <= v < 1 and math.isfinite(v)):
                raise ConfigError(f"PlantBox.{name} must be in [0, 1), got {v!r}")

    def plants(self, plant: Plant) -> list[tuple[str, Plant]]:
        """The centre and the corners of the box around ``plant``, labelled.

        Parameters
        ----------
        plant : Plant
            The nominal plant (the centre).

        Returns
        -------
        list of (str, Plant)
            The centre first, then the distinct corners (a zero half-width gives no new corner and is
            left out of the labels).
        """
        out = [("centre", plant)]
        widths = (self.p1, self.p2, self.p3)
        seen = {plant}
        for signs in itertools.product((-1, 1), repeat=3):
            f = [1 + s * w for s, w in zip(signs, widths)]
            p = perturbed_plant(plant, {f"p{i + 1}_{m}": f[i] for i in range(3) for m in ("fwd", "bwd")})
            if p in seen:
                continue
            seen.add(p)
            out.append((", ".join(f"p{i + 1} {s * w:+.0%}" for i, (s, w) in enumerate(zip(signs, widths)) if w > 0),
                        p))
        return out

    def to_dict(self) -> dict[str, float]:
        """Plain data.

        Returns
        -------
        dict
        """
        return {"p1": self.p1, "p2": self.p2, "p3": self.p3}


def _task(item: tuple[Setup, int, Plant | None]) -> Evaluation:
    setup, phases, law = item
    return evaluate(setup, iss=True, phases=phases, law_plant=law)


def _key(item: tuple[Setup, int, Plant | None]) -> str:
    setup, phases, law = item
    return setup_to_toml(setup) + f"\nphases={phases}\nlaw_plant={law!r}"


def _run(items: Sequence[tuple[Setup, int, Plant | None]], executor: Any, store: Any, progress: Any,
         label: str) -> list[Evaluation]:
    tick = None if progress is None else (lambda d, n: progress(f"{label}: {d}/{n}"))
    return map_tasks(_task, items, executor=executor, store=store, key=_key, progress=tick)


def _rate_task(item: tuple[Setup, Plant]) -> tuple[bool, float | None, str]:
    setup, law = item
    cert = certify_sampled_loop(setup, phases=1, refine=False, iss=False, law_plant=law)
    return bool(cert.certified), cert.certified_rate, cert.status


def screen_box(setups: list[Setup], box: PlantBox, executor: Any = None, store: Any = None,
               progress: Any = None) -> list[tuple[str, str] | None]:
    """A quick look over the box: each setup's rate certificate at the running phase at every corner.

    Parameters
    ----------
    setups : list of Setup
        Designs (their plant nominal, the law's constants kept at it).
    box : PlantBox
        The box.
    executor : optional
        Where the certificates run (:func:`ebvs_cert.executor.map_tasks`).
    store : str or Path, optional
        Directory of finished results (resume).
    progress : callable, optional
        Called with one line per finished certificate.

    Returns
    -------
    list
        Per setup: None when every corner is certified at the running phase with rate >= the setup's
        ``limits.alpha_min``, else (item, reason) of the first corner that is not.
    """
    per = [box.plants(s.plant)[1:] for s in setups]
    items = [(s.replace(plant=p), s.plant) for s, pl in zip(setups, per) for _, p in pl]
    tick = None if progress is None else (lambda d, n: progress(f"plant box screen: {d}/{n}"))
    res = iter(map_tasks(_rate_task, items, executor=executor, store=store, progress=tick,
                         key=lambda it: setup_to_toml(it[0]) + f"\nrate-screen\nlaw_plant={it[1]!r}"))
    out: list[tuple[str, str] | None] = []
    for s, pl in zip(setups, per):
        got = [next(res) for _ in pl]
        bad = None
        for (lab, _), (ok, rate, status) in zip(pl, got):
            if not ok:
                bad = ("robust:certificate", f"not certified at the plant {lab} (running phase): {status}")
            elif rate < s.limits.alpha_min:
                bad = ("robust:alpha_min", f"alpha_min: the certified rate at the plant {lab} is {rate:.4g}/s < "
                                           f"alpha_min = {s.limits.alpha_min:g}/s")
            if bad:
                break
        out.append(bad)
    return out


def _held(ev: Evaluation, alpha_min: float) -> bool:
    return bool(ev.certified and ev.certified_rate is not None and ev.certified_rate >= alpha_min
                and ev.radius is not None)


@dataclass(frozen=True)
class RobustCheck:
    """A design's controller certified against the plants at the corners and centre of a box."""

    box: PlantBox
    """The box of relative errors."""
    labels: tuple[str, ...]
    """Which plant each evaluation is (``centre`` first)."""
    evaluations: tuple[Evaluation, ...]
    """The sampled certificate with the nominal law at each plant."""
    alpha_min: float
    """The rate every checked plant must reach [1/s]."""

    @property
    def holds(self) -> bool:
        """Certified, with a radius and rate >= alpha_min, at every checked plant."""
        return all(_held(e, self.alpha_min) for e in self.evaluations)

    @property
    def worst_radius_rel(self) -> float:
        """The largest certified radius over a among the checked plants (inf if one has none)."""
        return max(e.radius_rel for e in self.evaluations)

    @property
    def worst_rate(self) -> float:
        """The smallest certified rate among the checked plants [1/s] (0 if one is not certified)."""
        return min(e.certified_rate or 0.0 for e in self.evaluations)

    def failure(self) -> tuple[str, str] | None:
        """The item that fails and why, or None when the check holds.

        Returns
        -------
        tuple of str or None
            (``robust:alpha_min`` or ``robust:certificate``, a sentence naming the plant and the numbers).
        """
        for lab, e in zip(self.labels, self.evaluations):
            if not e.certified or e.radius is None:
                return "robust:certificate", f"not certified at the plant {lab}: {e.status}"
        lab, e = min(zip(self.labels, self.evaluations), key=lambda t: t[1].certified_rate or 0.0)
        if (e.certified_rate or 0.0) < self.alpha_min:
            return "robust:alpha_min", (f"alpha_min: the certified rate at the plant {lab} is "
                                        f"{e.certified_rate:.4g}/s < alpha_min = {self.alpha_min:g}/s")
        return None

    def to_dict(self) -> dict[str, Any]:
        """Plain data.

        Returns
        -------
        dict
        """
        return {"box": self.box.to_dict(), "holds": self.holds, "worst_radius_rel": self.worst_radius_rel,
                "worst_rate": self.worst_rate, "alpha_min": self.alpha_min,
                "what": f"checked at the box's {len(self.labels) - 1} corners and its centre (fwd and bwd constants "
                        "scaled alike), the law's constants nominal; not a proof for the whole box",
                "plants": [{"plant": lab, "certified": e.certified, "certified_rate": e.certified_rate,
                            "radius_rel": None if e.radius is None else e.radius_rel, "radius": e.radius,
                            "orbit_amplitude": e.orbit_amplitude, "orbit_center": e.orbit_center,
                            "limits_broken": [v[0] for v in e.violations], "status": e.status}
                           for lab, e in zip(self.labels, self.evaluations)]}


def robust_check(setup: Setup, box: PlantBox | None = None, phases: int = DEFAULT_PHASES, executor: Any = None,
                 store: Any = None, progress: Any = None, centre: Evaluation | None = None) -> RobustCheck:
    """Certify the setup's controller against the plants at the corners and centre of a box.

    Parameters
    ----------
    setup : Setup
        The design; its plant is the nominal one, the law's constants stay at it.
    box : PlantBox, optional
        Relative half-widths on p1, p2, p3 (default +-10 % each).
    phases : int
        Phases of the window grid each plant is certified at (and the refined worst).
    executor : optional
        Where the plants are certified (:func:`ebvs_cert.executor.map_tasks`).
    store : str or Path, optional
        Directory of finished evaluations (resume).
    progress : callable, optional
        Called with one line per finished plant.
    centre : Evaluation, optional
        The nominal evaluation at the same phases, if already computed.

    Returns
    -------
    RobustCheck
    """
    box = box or PlantBox()
    plants = box.plants(setup.plant)
    items = [(setup.replace(plant=p), phases, setup.plant) for _, p in plants[1:]]
    evs = _run(items, executor, store, progress, "plant box")
    first = centre if centre is not None else evaluate(setup, iss=True, phases=phases)
    return RobustCheck(box, tuple(lab for lab, _ in plants), (first, *evs), float(setup.limits.alpha_min))


@dataclass(frozen=True)
class Sensitivity:
    """The certified radius / a and rate against each design variable and each plant constant."""

    nominal: Evaluation
    """The design's own evaluation."""
    variables: tuple[dict[str, Any], ...]
    """Per design variable: name, unit, the values stepped to, radius / a and rate there, the differences."""
    plant: tuple[dict[str, Any], ...]
    """Per plant constant and sign: the scale, radius / a, rate, orbit amplitude and centre (nominal law)."""
    plant_error: float
    """The relative plant error e."""
    phases: int
    """Phases of the window grid each variant is certified at."""

    def to_dict(self) -> dict[str, Any]:
        """Plain data (the report's ``sensitivity``).

        Returns
        -------
        dict
        """
        n = self.nominal
        return {"nominal": {"radius_rel": None if n.radius is None else n.radius_rel,
                            "certified_rate": n.certified_rate, "orbit_amplitude": n.orbit_amplitude},
                "plant_error": self.plant_error, "phases": self.phases, "variables": list(self.variables),
                "plant": list(self.plant),
                "method": "one variable at a time, each variant certified like the design (sampled loop, Theorem 1's "
                          "error bound over the variant's envelope); differences are central where both sides are "
                          "certified, else one-sided; plant errors keep the law's constants nominal"}


def _num(ev: Evaluation) -> tuple[float | None, float | None]:
    return (None if ev.radius is None else ev.radius_rel), ev.certified_rate


def _diff(lo: tuple[float, Evaluation] | None, hi: tuple[float, Evaluation] | None, mid: tuple[float, Evaluation],
          which: int) -> float | None:
    """d(quantity)/d(variable): central where both sides have the quantity, else one-sided, else None."""
    pts = [(float(x), _num(e)[which]) for x, e in (p for p in (lo, mid, hi) if p is not None)]
    have = [(x, y) for x, y in pts if y is not None]
    y_lo = None if lo is None else _num(lo[1])[which]
    y_hi = None if hi is None else _num(hi[1])[which]
    xa: float
    xb: float
    ya: float
    yb: float
    if lo is not None and hi is not None and y_lo is not None and y_hi is not None:
        (xa, ya), (xb, yb) = (float(lo[0]), y_lo), (float(hi[0]), y_hi)
    elif len(have) >= 2 and _num(mid[1])[which] is not None:
        (xa, ya), (xb, yb) = have[0], have[-1]
    else:
        return None
    return (yb - ya) / (xb - xa) if xb != xa else None


def _delta(y: float | None, y0: float | None) -> float | None:
    return None if y is None or y0 is None else y - y0


def _extremum(got: list[tuple[float, Evaluation] | None], nom: Evaluation, which: int) -> bool:
    """Both neighbours move the quantity the same way from the design's: the design is a local extremum (or
    a kink) along this variable, and the central difference is not a slope there."""
    y0 = _num(nom)[which]
    ys = [None if g is None else _num(g[1])[which] for g in got]
    y_a, y_b = ys[0], ys[1]
    if y0 is None or y_a is None or y_b is None:
        return False
    return bool((y_a - y0) * (y_b - y0) > 0)


def sensitivity(setup: Setup, plant_error: float = SENSITIVITY_PLANT_ERROR, step: float = DEFAULT_STEP,
                phases: int = DEFAULT_PHASES, executor: Any = None, store: Any = None, progress: Any = None,
                nominal: Evaluation | None = None, variables: tuple[str, ...] = VARIABLES,
                constants: tuple[str, ...] = PLANT_CONSTANTS) -> Sensitivity:
    """The certified radius / a and rate of a design against its variables and the plant's constants.

    Parameters
    ----------
    setup : Setup
        The design (orbit, control, plant, limits).
    plant_error : float
        Relative error e: each plant constant scaled by 1 - e and 1 + e in turn, the law's kept nominal.
    step : float
        Relative step of a and K (the period moves by one window, dt by one window per period, the
        median by 2).
    phases : int
        Phases of the window grid each variant is certified at (the design's readback uses
        :data:`~ebvs_cert.certify.loop_models.DEFAULT_PHASES`).
    executor : optional
        Where the variants are certified (:func:`ebvs_cert.executor.map_tasks`).
    store : str or Path, optional
        Directory of finished evaluations (resume).
    progress : callable, optional
        Called with one line per finished variant.
    nominal : Evaluation, optional
        The design's evaluation at the same phases, if already computed.
    variables : tuple of str
        The design variables to step (a subset of :data:`VARIABLES`).
    constants : tuple of str
        The plant constants to perturb (a subset of :data:`PLANT_CONSTANTS`).

    Returns
    -------
    Sensitivity

    Raises
    ------
    ConfigError
        If ``plant_error`` is not in [0, 1), ``step`` not in (0, 0.5), or a variable or constant is unknown.
    """
    bad = (set(variables) - set(VARIABLES)) | (set(constants) - set(PLANT_CONSTANTS))
    if bad:
        raise ConfigError(f"unknown design variables or plant constants {sorted(bad)}; valid: {VARIABLES}, "
                          f"{PLANT_CONSTANTS}")
    if not 0 <= plant_error < 1:
        raise ConfigError(f"plant_error must be in [0, 1), got {plant_error!r}")
    if not 0 < step < 0.5:
        raise ConfigError(f"step must be in (0, 0.5), got {step!r}")
    c = Candidate.of(setup)
    T = setup.orbit.period
    N = round(T / c.dt)
    two_pi = 2 * math.pi
    # (name, unit of the variable, step text, [(value, candidate)] below and above)
    specs: list[tuple[str, str, str, float, list[tuple[float, Candidate] | None]]] = [
        ("a", "m", f"a x (1 +- {step:g})", c.a,
         [(c.a * (1 - step), replace(c, a=c.a * (1 - step))), (c.a * (1 + step), replace(c, a=c.a * (1 + step)))]),
        ("K", "-", f"K x (1 +- {step:g})", c.K,
         [(c.K * (1 - step), replace(c, K=c.K * (1 - step))), (c.K * (1 + step), replace(c, K=c.K * (1 + step)))]),
        ("period", "s", f"+- 1 window ({c.dt:g} s) at fixed dt, N = {N} -> {N - 1}, {N + 1}", T,
         [((N - 1) * c.dt, replace(c, omega=two_pi / ((N - 1) * c.dt))) if N > 4 else None,
          ((N + 1) * c.dt, replace(c, omega=two_pi / ((N + 1) * c.dt)))]),
        ("dt", "s", f"T / (N +- 1) at fixed period T = {T:g} s (N = {N})", c.dt,
         [(T / (N + 1), replace(c, dt=T / (N + 1))), (T / (N - 1), replace(c, dt=T / (N - 1))) if N > 4 else None]),
        ("median", "windows", "+- 2 windows", float(c.median),
         [(c.median - 2.0, replace(c, median=c.median - 2)) if c.median > 2 else None,
          (c.median + 2.0, replace(c, median=c.median + 2))]),
    ]
    specs = [sp for sp in specs if sp[0] in variables]
    var_items: list[tuple[Setup, int, Plant | None]] = [
        (cand.apply(setup), phases, None) for *_, sides in specs for s in sides if s is not None for cand in [s[1]]]
    plant_rows = [(name, sgn) for name in PLANT_CONSTANTS if name in constants for sgn in (-1, 1)] \
        if plant_error > 0 else []
    plant_items: list[tuple[Setup, int, Plant | None]] = [
        (setup.replace(plant=perturbed_plant(setup.plant, {n: 1 + s * plant_error})), phases, setup.plant)
        for n, s in plant_rows]
    evs = _run(var_items + plant_items, executor, store, progress, "sensitivity")
    nom = nominal if nominal is not None else evaluate(setup, iss=True, phases=phases)
    it = iter(evs[:len(var_items)])
    rows: list[dict[str, Any]] = []
    for name, unit, how, x0, sides in specs:
        got = [None if s is None else (s[0], next(it)) for s in sides]
        lo, hi = got
        d_r, d_a = _diff(lo, hi, (x0, nom), 0), _diff(lo, hi, (x0, nom), 1)
        h = max((abs(s[0] - x0) for s in sides if s is not None), default=0.0)
        rows.append({
            "variable": name, "unit": unit, "value": x0, "step": how, "step_size": h,
            "points": [{"value": None if g is None else g[0],
                        "radius_rel": None if g is None else _num(g[1])[0],
                        "certified_rate": None if g is None else _num(g[1])[1],
                        "delta_radius_rel": None if g is None else _delta(_num(g[1])[0], _num(nom)[0]),
                        "delta_rate": None if g is None else _delta(_num(g[1])[1], _num(nom)[1]),
                        "feasible": None if g is None else g[1].feasible} for g in got],
            "d_radius_rel": d_r, "d_rate": d_a, "d_radius_rel_unit": f"1/{unit}" if unit != "-" else "-",
            "d_rate_unit": f"1/s per {unit}" if unit != "-" else "1/s",
            "extremum_radius_rel": _extremum(got, nom, 0), "extremum_rate": _extremum(got, nom, 1),
            "delta_radius_rel_per_step": None if d_r is None else d_r * h,
            "delta_rate_per_step": None if d_a is None else d_a * h})
    plant = []
    r0, a0 = _num(nom)
    for (name, sgn), ev in zip(plant_rows, evs[len(var_items):]):
        r, a = _num(ev)
        plant.append({"constant": name, "scale": 1 + sgn * plant_error, "value": getattr(setup.plant, name) *
                      (1 + sgn * plant_error), "certified": ev.certified, "radius_rel": r, "certified_rate": a,
                      "delta_radius_rel": None if r is None or r0 is None else r - r0,
                      "delta_rate": None if a is None or a0 is None else a - a0,
                      "orbit_amplitude": ev.orbit_amplitude, "orbit_center": ev.orbit_center,
                      "status": ev.status, "no_radius": next((n for n in ev.notes if n.startswith("no radius")), None)})
    return Sensitivity(nom, tuple(rows), tuple(plant), float(plant_error), int(phases))


def plot_sensitivity(sens: Sensitivity, path: str | Path) -> Path:
    """Bars of the change of radius / a and of the rate at each step of each variable and each plant error.

    Parameters
    ----------
    sens : Sensitivity
        The sensitivity.
    path : str or Path
        PNG file to write.

    Returns
    -------
    Path
        The file written.
    """
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch
    from matplotlib.ticker import MaxNLocator

    labels, dr, da = [], [], []
    nvar = 0
    for v in sens.variables:
        for side, pt in zip("-+", v["points"]):
            if pt["value"] is None:
                continue
            unit = "" if v["unit"] == "-" else f" {v['unit']}"
            labels.append(f"{v['variable']} = {pt['value']:.5g}{unit} ({side}1 step)"
                          + (" *" if v["extremum_radius_rel"] else ""))
            dr.append(pt["delta_radius_rel"])
            da.append(pt["delta_rate"])
            nvar += 1
    for p in sens.plant:
        labels.append(f"{p['constant']} x {p['scale']:g} (law nominal)")
        dr.append(p["delta_radius_rel"])
        da.append(p["delta_rate"])
    fig = Figure(figsize=(12.5, 0.32 * len(labels) + 1.8), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2, sharey=True)
    n = sens.nominal
    fig.suptitle(f"Sensitivity of the certificate (sampled loop, Theorem 1's bound, {sens.phases} grid phases): "
                 f"design radius / a = {n.radius_rel:.4g}, rate = {n.certified_rate or 0.0:.4g}/s\n"
                 f"plant errors: one constant at a time x (1 +- {sens.plant_error:g}), the law's constants nominal",
                 fontsize=10)
    y = list(range(len(labels)))
    for ax, vals, what in ((ax1, dr, "change of certified radius / a [-]"), (ax2, da, "change of certified rate [1/s]")):
        ok = [0.0 if v is None else v for v in vals]
        ax.barh(y, ok, color=["tab:blue" if i < nvar else "tab:orange" for i in y])
        for i, v in enumerate(vals):
            if v is None:
                ax.text(0, i, " no radius" if what.startswith("change of certified radius") else " not certified",
                        va="center", fontsize=7, color="tab:red")
        ax.axvline(0, color="k", lw=0.8)
        ax.xaxis.set_major_locator(MaxNLocator(nbins=5))
        ax.tick_params(axis="x", labelsize=8)
        ax.set_xlabel(what)
        ax.grid(alpha=0.3, axis="x")
    ax1.set_yticks(y, labels, fontsize=8)
    ax1.set_ylabel("variant [value, unit as labelled]")
    ax2.set_ylabel("variant [as on the left]")
    ax2.legend(handles=[Patch(color="tab:blue", label="design variable,\none step"),
                        Patch(color="tab:orange", label="one plant constant\noff, law nominal")],
               loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8)
    ax1.invert_yaxis()
    ax1.set_title("blue: one step of a design variable; orange: one plant constant off\n"
                  "* the design is a local extremum along it; no radius: e.g. the orbit leaves the patterns",
                  fontsize=8)
    ax2.set_title("change of the certified rate", fontsize=9)
    out = Path(path)
    fig.savefig(out, dpi=120)
    return out

