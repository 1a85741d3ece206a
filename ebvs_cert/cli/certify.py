"""``ebvs-cert certify``, ``certify-ltv``, ``stability-map`` and ``robust``: the certificates.

Each ends in exit code 0 when it certified and 1 (the reason on stderr) when it ran but
did not; a degree whose SDP cannot fit the machine is refused before anything runs.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from typing import Any

import numpy as np

from ..certify.ltv import PeriodicSystem
from ..certify.maps import plot_stability_map, stability_map
from ..certify.orbit import certify_setup, orbit_system
from ..certify.pipeline import BOTH_SDP_MAX_STATES, certify_ltv, check_sdp_degree
from ..certify.roa import certify_region
from ..certify.robust import box_certificate, sampled_region_of_attraction
from ..exceptions import CertificationError
from ..executor import ProgressCallback, resolve_executor
from .common import PROG, check_figure_path, not_certified, print_json, print_table, progress
from .loops import certify_loop, check_phase_options, cmd_certify_loop, loop_report
from .setup_args import load_cli_setup

__all__ = ["cmd_certify", "cmd_certify_ltv", "cmd_stability_map", "cmd_robust", "print_certificate_table",
           "progress_line"]


def cmd_certify(args: argparse.Namespace) -> int:
    """Certify the orbit of the setup: Floquet, the largest certified rate, kappa, ISS radii.

    Parameters
    ----------
    args : argparse.Namespace
        ``config``, ``degree``, ``no_iss`` and ``json``.

    Returns
    -------
    int
        0 certified, 1 not certified.
    """
    setup = load_cli_setup(args)
    model = getattr(args, "model", "paper")
    if model in ("plant", "sampled"):
        return cmd_certify_loop(args)
    check_phase_options(setup, args)  # as cmd_certify_loop does: fails before any work
    if model == "all":
        return _certify_all(setup, args)
    check_sdp_degree(orbit_system(setup, fast=True), args.degree)
    steps = f"certify: Floquet, SDP of degree {args.degree}" + ("" if args.no_iss else ", ISS radii")
    with progress(steps, enabled=not args.json):
        res = certify_setup(setup, degree=args.degree, iss=not args.no_iss, model="paper")
    out = res.to_dict()
    out["setup"] = {"p1": setup.plant.p1_fwd, "a": setup.orbit.a, "omega": setup.orbit.omega,
                    "K": setup.control.K, "delta": setup.delta, "degree": args.degree}
    if args.json:
        print_json(out)
    else:
        print_certificate_table(out)
    return 0 if res.certified else not_certified(out["status"])


def _certify_all(setup: Any, args: argparse.Namespace) -> int:
    """``certify --model all``: the three models side by side (exit 0 only if all three certify)."""
    with progress("certify --model all: paper, plant, sampled", enabled=not args.json):
        paper = certify_setup(setup, degree=args.degree, iss=not args.no_iss, model="paper").to_dict()
        loops = {m: loop_report(setup, certify_loop(setup, m, not args.no_iss, args.phases, executor=args.executor))
                 for m in ("plant", "sampled")}
    models: dict[str, dict[str, Any]] = {"paper": paper, **loops}
    certified = all(bool(v["certified"]) for v in models.values())
    if args.json:
        print_json({"model": "all", "models": models, "certified": certified})
    else:
        print_models_table(models)
    if certified:
        return 0
    bad = [m for m, v in models.items() if not v["certified"]]
    return not_certified(f"not certified: model(s) {', '.join(bad)}: " + str(models[bad[0]]["status"]))


def print_models_table(models: dict[str, dict[str, Any]]) -> None:
    """Print the paper, plant and sampled certificates side by side.

    Parameters
    ----------
    models : dict
        ``{"paper": SetupCertificate.to_dict(), "plant": ..., "sampled": ...}``.
    """
    def radius(m: str, v: dict[str, Any]) -> str:
        iss = v.get("iss")
        if not iss:
            return "-"
        if m == "paper":
            return f"{_g(iss.get('exact_gain_radius'))} (|d| <= {iss['disturbance_bound']:.3g} m/s^2)"
        return f"{iss['position_lower']:.4g}..{iss['position_upper']:.4g} (per-window errors)"

    rows = [("exact rate [1/s]", lambda m, v: _g(v["floquet_rate"])),
            ("certified rate [1/s]", lambda m, v: _g(v["certified_rate"])),
            ("certified / exact", lambda m, v: _g(v.get("certified_fraction_of_floquet"))),
            ("kappa", lambda m, v: _g(v["kappa"]["value"] if m == "paper" else v["kappa"])),
            ("worst-case |x| [m]", radius)]
    names = list(models)
    cells = [[f(n, models[n]) for n in names] for _, f in rows]
    # each column as wide as its widest cell (a radius with its error bound is wider than a rate)
    width = [max(len(n), *(len(r[j]) for r in cells)) + 2 for j, n in enumerate(names)]
    print(f"{'':24}" + "".join(f"{n:>{w}}" for n, w in zip(names, width)))
    for (label, _), row in zip(rows, cells):
        print(f"{label:24}" + "".join(f"{c:>{w}}" for c, w in zip(row, width)))
    print("paper: the paper's linearisation A(t), forward constants, exact feedback; plant: the continuous "
          "loop on the switched plant; sampled: the loop as the simulator and the robot run it "
          "(window averages, median, held command; the worst phase of the window grid)")


def _g(v: float | None) -> str:
    return "-" if v is None else f"{v:.6g}"


def print_certificate_table(out: dict[str, Any]) -> None:
    """Print ``SetupCertificate.to_dict()`` as the readable ``certify`` report.

    Parameters
    ----------
    out : dict
        What :meth:`~ebvs_cert.certify.orbit.SetupCertificate.to_dict` returns.
    """
    mult = ", ".join(f"{re:.6g}" + (f"{im:+.3g}j" if im else "") for re, im in out["floquet_multipliers"])
    print(f"Floquet multipliers      {mult}")
    print(f"Floquet rate alpha*      {out['floquet_rate']:.6g}")
    rate = out["certified_rate"]
    print(f"certified rate           {_g(rate)}"
          + (f"  ({out['certified_fraction_of_floquet']:.4f} of alpha*)" if rate else ""))
    print(f"status                   {out['status']}")
    ode = out.get("ode_route")
    if ode:
        print(f"Lyapunov-ODE route       {ode['status']}")
    k = out["kappa"]
    print(f"kappa at alpha={k['alpha']:.6g}  periodic P: {_g(k['value'])}   exact kappa*: {k['kappa_star']:.6g}"
          f"   Corollary 1: {k['paper_kappa']:.6g}")
    c = out["constant_P"]
    print(f"Corollary 1 (constant P) alpha = {c['alpha']:.6g}, kappa = {c['kappa']:.6g}, "
          f"mu = {c['mu']:.6g}, delta = {c['delta']:.4g} <= delta_dagger = {c['delta_dagger']:.4g}")
    iss = out["iss"]
    if iss:
        print(f"ISS radius (|d| <= {iss['disturbance_bound']:.4g}):  paper {_g(iss['paper_bound'])}   "
              f"certified {_g(iss['certified_radius'])}   exact gain {_g(iss['exact_gain_radius'])}   "
              f"simulated worst case {_g(iss['worst_case_lower'])}")
    print("time [s]                 " + ", ".join(f"{k} {v:.2f}" for k, v in out["seconds"].items()))


def cmd_certify_ltv(args: argparse.Namespace) -> int:
    """Floquet analysis and a periodic certificate of any xdot = A(t) x (:func:`certify_ltv`).

    Parameters
    ----------
    args : argparse.Namespace
        ``matrix``, ``period``, ``b``, ``degree``, ``alpha``, ``iss``, ``route`` and ``json``.

    Returns
    -------
    int
        0 certified, 1 not certified (unstable, failed SDP, or Floquet only).
    """
    system = PeriodicSystem.from_sympy(args.matrix, args.period, B=args.b)
    route = getattr(args, "route", "both")
    if system.trig is not None and (route == "sdp" or (route == "both" and system.n <= BOTH_SDP_MAX_STATES)):
        check_sdp_degree(system, args.degree)  # before anything runs
    sdp = f", SDP of degree {args.degree}" if system.n <= BOTH_SDP_MAX_STATES else ""
    steps = {"ode": "lifted system, Lyapunov ODE", "sdp": f"SDP of degree {args.degree}", "lifted": "lifted system",
             "both": f"lifted system, Lyapunov ODE{sdp}"}[route]
    with progress(f"certify-ltv: Floquet, {steps}" + (", ISS gains" if args.iss else ""), enabled=not args.json):
        res = certify_ltv(system, degree=args.degree, alpha=args.alpha, iss=args.iss, route=route)
    out = res.to_dict()
    if args.json:
        print_json(out)
    else:
        print_table("periodic system", {k: v for k, v in out.items()
                                         if k not in ("certificate", "tried", "floquet_exponents", "ode", "lifted")})
    return 0 if res.certified else not_certified(res.status)


def cmd_stability_map(args: argparse.Namespace) -> int:
    """Floquet-rate maps over (omega, delta) and (omega, a), written as a figure.

    Parameters
    ----------
    args : argparse.Namespace
        ``out``, ``config``, ``omega``, ``delta``, ``amplitude``, ``n``, ``sdp_n``, ``executor``,
        ``store`` and ``json``.

    Returns
    -------
    int
        0.
    """
    executor = resolve_executor(getattr(args, "executor", None))  # a bad spec: exit 2 before any work
    setup = load_cli_setup(args)
    path = check_figure_path(args.out, "--out")
    with executor:  # started at the first task, stopped here
        m = stability_map(setup, omega=tuple(args.omega), delta=tuple(args.delta),
                          amplitude=tuple(args.amplitude), n=args.n, sdp_n=args.sdp_n,
                          progress=progress_line(f"stability map ({executor.name})", enabled=not args.json),
                          executor=executor, store=getattr(args, "store", None))
    plot_stability_map(m, str(path), setup)
    summary = {"out": str(path.resolve()), "grid": args.n, "seconds": m.seconds,
               "floquet_rate_range": [float(m.rate.min()), float(m.rate.max())],
               "stable_fraction": float((m.rate > 0).mean()),
               "corollary1_fraction": float(m.corollary1.mean()),
               "sdp_certified": int(np.isfinite(m.sdp_points[:, 2]).sum()) if len(m.sdp_points) else 0,
               "sdp_points": int(len(m.sdp_points))}
    if args.json:
        print_json({**summary, "map": m.to_dict()})
    else:
        print_table(f"stability map, written to {summary['out']}", summary)
    return 0


def cmd_robust(args: argparse.Namespace) -> int:
    """One P(t) for a (p1, K) box; with ``--roa`` the certified (and sampled) region of attraction.

    Parameters
    ----------
    args : argparse.Namespace
        ``config``, ``p1``, ``K``, ``degree``, ``roa``, ``samples``, ``executor``, ``store`` and ``json``.

    Returns
    -------
    int
        0 certified, 1 the box (or the region of attraction) not certified.
    """
    executor = resolve_executor(getattr(args, "executor", None) or "processes")  # a bad spec: exit 2 now
    setup = load_cli_setup(args)
    check_sdp_degree(orbit_system(setup, fast=True), args.degree)
    with progress(f"robust: common P(t) of degree {args.degree} over the box", enabled=not args.json):
        box = box_certificate(setup, p1_range=tuple(args.p1) if args.p1 else None,
                              K_range=tuple(args.K) if args.K else None, degree=args.degree)
    out: dict[str, Any] = {"box": box.to_dict()}
    reasons = [] if box.certified else [f"box: {box.status}"]
    if args.roa:
        try:
            with progress("robust: certified region of attraction (proved) and the simulated one",
                          enabled=not args.json):
                roa = certify_region(setup)  # its own P(t), of the degree it searches best
            out["roa_certified"] = roa.to_dict()
            if not roa.certified:  # the orbit is unstable or no level was proved
                reasons.append(f"region of attraction: {roa.status}")
        except CertificationError as exc:  # no SDP could be set up
            out["roa_certified"] = {"certified": False, "status": str(exc)}
            reasons.append(f"region of attraction: {exc}")
        if args.samples:
            with executor:
                sr = sampled_region_of_attraction(
                    setup, n_angles=args.samples, executor=executor, store=getattr(args, "store", None),
                    progress=progress_line(f"robust: sampled region of attraction ({executor.name})",
                                           enabled=not args.json))
            out["roa_sampled"] = sr.to_dict()
    if args.json:
        print_json(out)
    else:
        roa_lines = ("certified", "ball_radius", "simulated_radius", "ratio_simulated_over_certified", "status")
        for k, v in out.items():
            print_table(k, {kk: vv for kk, vv in v.items() if kk not in ("angles", "radius_per_direction")
                            and (k != "roa_certified" or kk in roa_lines)})
    return not_certified("; ".join(reasons)) if reasons else 0


def progress_line(label: str, enabled: bool = True, every: float = 0.2,
                  every_log: float = 5.0) -> ProgressCallback | None:
    """``progress(done, total)`` of a sweep as one line on stderr that updates in place.

    On a terminal the line is rewritten at most every ``every`` seconds; in a log or a pipe
    a new line is written at most every ``every_log`` seconds. The last update ends the line.

    Parameters
    ----------
    label : str
        What runs, after the program's name, e.g. ``"stability map (processes:2)"``.
    enabled : bool
        False gives None: nothing printed (``--json`` runs).
    every : float
        Seconds between two updates on a terminal.
    every_log : float
        Seconds between two lines elsewhere.

    Returns
    -------
    callable or None
        The callback for :func:`ebvs_cert.executor.map_tasks` and the sweeps.
    """
    if not enabled:
        return None
    t0 = time.perf_counter()
    last = [-math.inf]

    def show(done: int, total: int) -> None:
        now = time.perf_counter()
        out = sys.stderr
        tty = out.isatty()
        end = done >= total
        if not end and now - last[0] < (every if tty else every_log):
            return
        last[0] = now
        pct = 100.0 * done / total if total else 100.0
        text = f"{PROG}: {label}: {done}/{total} ({pct:.0f} %), {now - t0:.1f} s"
        out.write(("\r" + text + "\x1b[K" + ("\n" if end else "")) if tty else text + "\n")
        out.flush()

    return show
