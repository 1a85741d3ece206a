"""A design's outputs: the setup every command reads, the report, figures, validation in simulation.

:func:`validate_design` simulates the designed loop with events in the loop for several
camera seeds and checks that it holds its orbit inside the certified tube;
:func:`write_design` writes ``design.toml``, ``report.json``, the figures and, on request,
the generated controller.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..codegen import generate
from ..exceptions import ConfigError, EbvsError
from ..setup import write_setup
from ..sim import SimConfig, simulate
from ..sim.dvs import DvsParams
from .evaluate import Evaluation
from .search import DesignResult
from .sensitivity import Sensitivity, plot_sensitivity

__all__ = ["validate_design", "write_design", "comparison_rows", "plot_design", "VALIDATION_SEEDS"]

#: Camera seeds of the validation runs.
VALIDATION_SEEDS = (0, 1, 2)
#: Seconds at the end of each validation run over which the orbit is measured.
VALIDATION_TAIL = 10.0


def validate_design(result: DesignResult, seeds: tuple[int, ...] = VALIDATION_SEEDS, duration: float = 30.0,
                    progress: Any = None) -> dict[str, Any]:
    """Simulate the design with events in the loop and compare the orbit with the certified tube.

    Parameters
    ----------
    result : DesignResult
        A feasible design.
    seeds : tuple of int
        Camera seeds (one run each).
    duration : float
        Length of each run [s]; the orbit is measured over its last 10 s.
    progress : callable, optional
        Called with one line after each run.

    Returns
    -------
    dict
        Per seed: amplitude, centre, RMS error against a sin(omega t); ``holds``: every run's amplitude
        and centre within the certified position radius of the sampled loop's periodic orbit.

    Raises
    ------
    ConfigError
        If the design is not feasible.
    """
    if not result.feasible or result.setup is None or result.best is None:
        raise ConfigError("no design to validate: the design is infeasible")
    best: Evaluation = result.best
    r = float(best.radius_position or 0.0)
    runs: list[dict[str, Any]] = []
    for seed in seeds:
        try:
            sim = simulate(result.setup, SimConfig(duration=duration, dvs=DvsParams(seed=seed)))
            m = sim.metrics
            amp_err = abs(m["amplitude"] - best.orbit_amplitude)
            ctr_err = abs(m["center"] - best.orbit_center)
            runs.append({"seed": seed, "amplitude": m["amplitude"], "center": m["center"],
                         "orbit_error_rms": m["orbit_error_rms"], "amplitude_error": amp_err,
                         "center_error": ctr_err, "holds": bool(amp_err <= r and ctr_err <= r)})
        except EbvsError as exc:  # the loop left the pattern or diverged: the design does not hold
            runs.append({"seed": seed, "holds": False, "error": str(exc)})
        if progress:
            progress(f"validation seed {seed}: {'holds' if runs[-1]['holds'] else 'does not hold'}")
    return {"seeds": list(seeds), "duration": duration, "certified_position_radius": r,
            "orbit_amplitude": best.orbit_amplitude, "orbit_center": best.orbit_center,
            "runs": runs, "holds": all(x["holds"] for x in runs),
            "rule": "|amplitude - periodic orbit's amplitude| and |centre - its centre| <= the certified position "
                    f"radius, over the last {VALIDATION_TAIL:g} s of each run (events in the loop)"}


def comparison_rows(result: DesignResult) -> list[dict[str, Any]]:
    """The design beside the base setup's (the paper's hand-picked one), same model and error bound.

    Parameters
    ----------
    result : DesignResult
        The design.

    Returns
    -------
    list of dict
        One row per quantity: ``quantity``, ``design``, ``baseline``.
    """
    def row(ev: Evaluation | None) -> dict[str, Any]:
        if ev is None:
            return {}
        c = ev.candidate
        return {"a [m]": c.a, "omega [rad/s]": c.omega, "period [s]": 2 * math.pi / c.omega, "K": c.K,
                "dt [s]": c.dt, "median": c.median, "switch": c.switch, "certified": ev.certified,
                "certified rate [1/s]": ev.certified_rate, "radius / a": None if ev.radius is None else ev.radius_rel,
                "radius [m, (x, v)]": ev.radius, "peak duty (with feedback)": ev.peak_duty,
                "peak duty (orbit)": ev.peak_duty_orbit, "max |x| with tube [m]": ev.x_extent,
                "peak speed [m/s]": ev.v_peak, "peak acceleration [m/s^2]": ev.a_peak,
                "event rate K1 [ev/s]": ev.event_rate_q, "event rate K2 [ev/s]": ev.event_rate_l,
                "dead zone / a": ev.dead_zone_fraction,
                "limits broken": ", ".join(v[0] for v in ev.violations) or "none"}
    d, b = row(result.best), row(result.baseline)
    rows = [{"quantity": k, "design": d.get(k), "baseline": b.get(k)} for k in b]
    if result.robust is not None or result.baseline_robust is not None:
        rc, bc = result.robust, result.baseline_robust
        rows += [{"quantity": "plant box: largest radius / a", "design": None if rc is None else rc.worst_radius_rel,
                  "baseline": None if bc is None else bc.worst_radius_rel},
                 {"quantity": "plant box: smallest rate [1/s]", "design": None if rc is None else rc.worst_rate,
                  "baseline": None if bc is None else bc.worst_rate},
                 {"quantity": "plant box: holds (corners, centre)", "design": None if rc is None else rc.holds,
                  "baseline": None if bc is None else bc.holds}]
    return rows


def plot_design(result: DesignResult, path: str | Path) -> Path:
    """Two panels: radius against rate over the candidates, and the certified region in (K, omega).

    Parameters
    ----------
    result : DesignResult
        The design and its candidates.
    path : str or Path
        PNG file to write.

    Returns
    -------
    Path
        The file written.
    """
    # a bare Figure draws with Agg whatever pyplot's backend is, and leaves that backend alone
    # (switching it to Agg here would stop a notebook's inline figures)
    from matplotlib.figure import Figure

    ev = result.evaluations
    fig = Figure(figsize=(11.5, 4.8), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    fig.suptitle(f"Gain design under limits (objective: {result.objective}): {len(ev)} candidates evaluated, "
                 + ("feasible" if result.feasible else "no feasible candidate"))
    ok = [e for e in ev if e.feasible]
    cert = [e for e in ev if e.certified and not e.feasible and e.radius is not None]
    if ok:
        ax1.scatter([e.certified_rate for e in ok], [e.radius_rel for e in ok], s=18, c="tab:blue",
                    label="feasible candidates")
    if cert:
        ax1.scatter([e.certified_rate for e in cert], [e.radius_rel for e in cert], s=18, marker="x", c="0.6",
                    label="certified, a limit broken")
    for e, mk, col, lab in ((result.best, "*", "tab:red", "design"), (result.baseline, "s", "k", "baseline (paper)")):
        if e is not None and e.radius is not None and e.certified_rate is not None:
            ax1.scatter([e.certified_rate], [e.radius_rel], s=120, marker=mk, c=col, label=lab, zorder=5)
    if result.setup is not None:
        ax1.axvline(result.setup.limits.alpha_min, color="0.3", ls="--", lw=1,
                    label=f"alpha_min = {result.setup.limits.alpha_min:g} 1/s (limit)")
    ax1.set_xlabel("certified decay rate [1/s]")
    ax1.set_ylabel("certified ISS radius / a [-]")
    ax1.set_title("trade-off: certified radius against rate (sampled loop)")
    ax1.grid(alpha=0.3)
    ax1.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8)
    for group, mk, col, lab in ((ok, "o", "tab:blue", "feasible"),
                                ([e for e in ev if e.certified and not e.feasible], "x", "0.5", "certified, limit broken"),
                                ([e for e in ev if not e.certified], ".", "tab:orange", "not certified")):
        if group:
            ax2.scatter([e.candidate.K for e in group], [e.candidate.omega for e in group], marker=mk, c=col,
                        s=22, label=lab)
    for e, mk, col, lab in ((result.best, "*", "tab:red", "design"), (result.baseline, "s", "k", "paper")):
        if e is not None:
            style = {"facecolors": "none", "edgecolors": col} if mk == "s" else {"c": col}
            ax2.scatter([e.candidate.K], [e.candidate.omega], s=140, marker=mk, label=lab, zorder=5, **style)
    ax2.set_xscale("log")
    ax2.set_xlabel("gain K [-]")
    ax2.set_ylabel("orbit frequency omega [rad/s]")
    ax2.set_title("candidates in the (K, omega) plane")
    ax2.grid(alpha=0.3, which="both")
    ax2.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8)
    p = Path(path)
    fig.savefig(p, dpi=120)
    return p


def _json_default(o: Any) -> Any:
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON: {type(o).__name__}")


def write_design(result: DesignResult, out_dir: str | Path, codegen: bool = False,
                 validation: dict[str, Any] | None = None, sensitivity: Sensitivity | None = None) -> dict[str, str]:
    """Write ``design.toml``, ``report.json``, ``design.png`` and, with ``codegen``, the C controller.

    Parameters
    ----------
    result : DesignResult
        The design (an infeasible one writes the report only).
    out_dir : str or Path
        Folder (created if missing).
    codegen : bool
        Also generate the controller of the design (``DIR/controller/``).
    validation : dict, optional
        :func:`validate_design`'s result, stored in the report.
    sensitivity : Sensitivity, optional
        :func:`~ebvs_cert.design.sensitivity.sensitivity` of the design: stored in the report
        (``sensitivity``) and drawn in ``sensitivity.png``.

    Returns
    -------
    dict of str to str
        What was written: ``report``, ``setup``, ``figure``, ``controller``, ``sensitivity_figure``.

    Raises
    ------
    ConfigError
        If the folder cannot be created.
    """
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"cannot create the output folder {str(out)!r}: {exc.strerror}") from exc
    files: dict[str, str] = {}
    if result.setup is not None:
        files["setup"] = str(write_setup(out / "design.toml", result.setup))
        if codegen:
            files["controller"] = str(generate(out / "controller", result.setup).c_file)
    files["figure"] = str(plot_design(result, out / "design.png"))
    if sensitivity is not None:
        files["sensitivity_figure"] = str(plot_sensitivity(sensitivity, out / "sensitivity.png"))
    report = {**result.to_dict(), "comparison": comparison_rows(result), "validation": validation,
              "sensitivity": None if sensitivity is None else sensitivity.to_dict(),
              "readback": (f"ebvs-cert certify --config {out / 'design.toml'} --error-bound theorem1"
                           if result.setup is not None else None)}
    (out / "report.json").write_text(json.dumps(report, indent=2, default=_json_default))
    files["report"] = str(out / "report.json")
    return files
