"""Command line interface ``ebvs-cert``.

Every subcommand runs on the paper's setup by default, takes ``--config FILE``
(TOML overrides) where a setup is involved, and prints a readable table or,
with ``--json``, a JSON object. Errors of the project exit with status 2 and a
one-line message that says what to try.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import sympy as sp

from ..exceptions import EbvsError
from ..setup import Kernel, Pattern, load_setup

__all__ = ["main", "build_parser"]


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, sp.Basic):
        return str(obj)
    return obj


def _print_json(obj: Any) -> None:
    print(json.dumps(_jsonable(obj), indent=2))


def _report(args: argparse.Namespace, title: str, out: dict) -> None:
    """``out`` as JSON with ``--json``, else as a table."""
    if args.json:
        _print_json(out)
    else:
        _print_table(title, out)


def _print_table(title: str, rows: dict[str, Any], indent: int = 0) -> None:
    if title:
        print(" " * indent + title)
    width = max((len(k) for k in rows), default=0)
    for k, v in rows.items():
        if isinstance(v, dict):
            _print_table(f"{k}:", v, indent + 2)
            continue
        if isinstance(v, float):
            v = f"{v:.6g}"
        print(" " * (indent + 2) + f"{k:<{width}}  {v}")


# ---------------------------------------------------------------- paper-check
def _cmd_paper_check(args: argparse.Namespace) -> int:
    import contextlib
    import io

    from ..paper.claims import all_claims, run, simulation_claims

    claims = all_claims()
    if args.simulation:
        if args.out:
            Path(args.out).mkdir(parents=True, exist_ok=True)
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf) if args.json else contextlib.nullcontext():
            claims += simulation_claims(out_dir=args.out)
    return run(claims, as_json=args.json)


# ---------------------------------------------------------------- estimator
def _parse_params(items: Sequence[str]) -> dict[str, float]:
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep:
            raise EbvsError(f"--param takes NAME=VALUE, got {item!r}")
        try:
            out[name.strip()] = float(value)
        except ValueError as exc:
            raise EbvsError(f"--param {name}: {value!r} is not a number") from exc
    return out


def _cmd_estimator(args: argparse.Namespace) -> int:
    from ..exceptions import ProfileError
    from ..model.estimator import RESERVED_NAMES, MotionEnvelope, derive_estimator, estimator_bounds
    from ..setup import U

    setup = load_setup(args.config)
    try:
        expr = sp.sympify(args.profile, locals={"u": U})
    except (sp.SympifyError, SyntaxError, TypeError) as exc:
        raise ProfileError(f"cannot parse --profile {args.profile!r}: {exc}") from exc
    names = {s.name for s in getattr(expr, "free_symbols", set())} - {"u"}
    reserved = names & RESERVED_NAMES
    if reserved:
        raise ProfileError(
            f"profile {args.profile!r} must be a function of u alone; it uses {sorted(reserved)}"
        )
    given = _parse_params(args.param)
    defaults = {**setup.pattern_q.param_dict, **setup.pattern_l.param_dict}
    params = {n: given.get(n, defaults.get(n)) for n in names}
    pattern = Pattern(args.profile, params, u_range=tuple(args.u_range))
    deriv = derive_estimator(pattern)
    out: dict[str, Any] = deriv.to_dict()
    out["params"] = params
    if args.kernel:
        nu, nv, *off = args.kernel
        kernel = Kernel(nu=int(nu), nv=int(nv), offset_u=float(off[0]) if off else 0.0,
                        offset_v=float(off[1]) if len(off) > 1 else 0.0)
    else:
        kernel = setup.kernel_q
    if all(v is not None for v in params.values()):
        env = MotionEnvelope.from_orbit(setup.orbit.a, setup.orbit.omega)
        b = estimator_bounds(pattern, kernel, setup.camera, env, setup.control.dt)
        out["bounds"] = b.to_dict()
        out["envelope"] = vars(env)
        out["kernel"] = {"nu": kernel.nu, "nv": kernel.nv, "offset_u": kernel.offset_u,
                         "offset_v": kernel.offset_v}
    else:
        missing = sorted(n for n, v in params.items() if v is None)
        out["bounds"] = None
        out["note"] = f"numeric bounds need values: give --param {missing[0]}=VALUE"
    if args.json:
        _print_json(out)
    else:
        print(f"profile f(u) = {deriv.profile}")
        print(f"M        = {deriv.M}")
        print(f"         = ({deriv.constant}) * {deriv.isolates}")
        print(f"isolates : {deriv.isolates}")
        print(f"asymmetric kernel adds: {deriv.asymmetric_term}   (S_u = sum of w*u)")
        print(f"L_time   = {deriv.L_time}")
        print(f"L_space  = {deriv.L_space}")
        if deriv.eps_paper is not None:
            print(f"eps (paper form) = {deriv.eps_paper}")
        if out["bounds"] is not None:
            _print_table("numeric bounds (setup envelope):", out["bounds"])
        else:
            print(out["note"])
    return 0


# ---------------------------------------------------------------- certify
def _cmd_certify(args: argparse.Namespace) -> int:
    from ..certify.orbit import certify_setup

    setup = load_setup(args.config)
    res = certify_setup(setup, degree=args.degree, iss=not args.no_iss)
    out = res.to_dict()
    out["setup"] = {"p1": setup.plant.p1_fwd, "a": setup.orbit.a, "omega": setup.orbit.omega,
                    "K": setup.control.K, "delta": setup.delta, "degree": args.degree}
    if args.json:
        _print_json(out)
    else:
        _print_certificate_table(out)
    return 0


def _print_certificate_table(out: dict[str, Any]) -> None:
    mult = ", ".join(f"{re:.6g}" + (f"{im:+.3g}j" if im else "") for re, im in out["floquet_multipliers"])
    print(f"Floquet multipliers      {mult}")
    print(f"Floquet rate alpha*      {out['floquet_rate']:.6g}")
    rate = out["certified_rate"]
    print(f"certified rate           {'-' if rate is None else f'{rate:.6g}'}"
          + (f"  ({out['certified_fraction_of_floquet']:.4f} of alpha*)" if rate else ""))
    print(f"status                   {out['status']}")
    k = out["kappa"]
    kv = "-" if k["value"] is None else f"{k['value']:.6g}"
    print(f"kappa at alpha={k['alpha']:.6g}  periodic P: {kv}   exact kappa*: {k['kappa_star']:.6g}"
          f"   Corollary 1: {k['paper_kappa']:.6g}")
    c = out["constant_P"]
    print(f"Corollary 1 (constant P) alpha = {c['alpha']:.6g}, kappa = {c['kappa']:.6g}, "
          f"mu = {c['mu']:.6g}, delta = {c['delta']:.4g} <= delta_dagger = {c['delta_dagger']:.4g}")
    iss = out["iss"]
    if iss:
        def f(v):
            return "-" if v is None else f"{v:.6g}"

        print(f"ISS radius (|d| <= {iss['disturbance_bound']:.4g}):  paper {f(iss['paper_bound'])}   "
              f"certified {f(iss['certified_radius'])}   exact gain {f(iss['exact_gain_radius'])}   "
              f"simulated worst case {f(iss['worst_case_lower'])}")
    print("time [s]                 " + ", ".join(f"{k} {v:.2f}" for k, v in out["seconds"].items()))


# ---------------------------------------------------------------- certify-ltv
def _cmd_certify_ltv(args: argparse.Namespace) -> int:
    import time

    from ..certify.iss import iss_radius
    from ..certify.ltv import PeriodicSystem, floquet, kappa_star
    from ..certify.lyapunov import PeriodicLyapunovProblem, max_certified_rate

    sys_ = PeriodicSystem.from_sympy(args.matrix, args.period, B=args.b)
    fl = floquet(sys_)
    out: dict[str, Any] = fl.to_dict()
    t0 = time.perf_counter()
    if sys_.trig is None:
        out.update(certified=False, certified_rate=None, kappa=None, solve_seconds=0.0,
                   status=f"{fl.status}; A(t) is not a trigonometric polynomial in t, so only "
                          "Floquet analysis is available")
    elif args.alpha is not None:
        cert = PeriodicLyapunovProblem(sys_, args.degree).solve(args.alpha) if fl.stable else None
        ok = cert is not None and cert.certified
        out.update(certified=ok, certified_rate=args.alpha if ok else None,
                   kappa=cert.kappa if ok else None, kappa_alpha=args.alpha,
                   status=cert.status if cert else f"not certified: {fl.status}",
                   certificate=cert.to_dict() if cert else None)
    else:
        rs = max_certified_rate(sys_, degree=args.degree, fl=fl)
        out.update(certified=rs.certified, certified_rate=rs.rate,
                   kappa=rs.best.kappa if rs.certified else None,
                   kappa_alpha=rs.rate, status=rs.status,
                   certificate=rs.best.to_dict() if rs.best else None,
                   tried=[list(x) for x in rs.tried])
    out["solve_seconds"] = time.perf_counter() - t0
    if out.get("kappa_alpha") is not None and fl.stable:
        out["kappa_star"] = kappa_star(sys_, out["kappa_alpha"])
    if args.iss and fl.stable and sys_.trig is not None:
        r = iss_radius(sys_, 1.0, degree=args.degree)
        out["iss_per_unit"] = {"certified_radius": r.certified_radius, "exact_gain": r.gamma_pp,
                               "worst_case_lower": r.worst_case_lower, "status": r.status}
    if args.json:
        _print_json(out)
    else:
        _print_table("periodic system", {k: v for k, v in out.items()
                                         if k not in ("certificate", "tried", "floquet_exponents")})
    return 0


# ---------------------------------------------------------------- stability-map
def _cmd_stability_map(args: argparse.Namespace) -> int:
    from ..certify.maps import plot_stability_map, stability_map

    setup = load_setup(args.config)
    m = stability_map(setup, omega=tuple(args.omega), delta=tuple(args.delta),
                      amplitude=tuple(args.amplitude), n=args.n, sdp_n=args.sdp_n,
                      progress=not args.json)
    plot_stability_map(m, args.out, setup)
    summary = {"out": args.out, "grid": args.n, "seconds": m.seconds,
               "floquet_rate_range": [float(m.rate.min()), float(m.rate.max())],
               "stable_fraction": float((m.rate > 0).mean()),
               "corollary1_fraction": float(m.corollary1.mean()),
               "sdp_certified": int(np.isfinite(m.sdp_points[:, 2]).sum()) if len(m.sdp_points) else 0,
               "sdp_points": int(len(m.sdp_points))}
    if args.json:
        _print_json({**summary, "map": m.to_dict()})
    else:
        _print_table("stability map", summary)
    return 0


# ---------------------------------------------------------------- robust
def _cmd_robust(args: argparse.Namespace) -> int:
    from ..certify.robust import box_certificate, certified_region_of_attraction, sampled_region_of_attraction

    setup = load_setup(args.config)
    box = box_certificate(setup, p1_range=tuple(args.p1) if args.p1 else None,
                          K_range=tuple(args.K) if args.K else None, degree=args.degree)
    out: dict[str, Any] = {"box": box.to_dict()}
    if args.roa:
        out["roa_certified"] = certified_region_of_attraction(setup, degree=args.degree).to_dict()
        if args.samples:
            sr = sampled_region_of_attraction(setup, n_angles=args.samples, progress=not args.json)
            out["roa_sampled"] = sr.to_dict()
    if args.json:
        _print_json(out)
    else:
        for k, v in out.items():
            _print_table(k, {kk: vv for kk, vv in v.items() if kk not in ("angles", "radius_per_direction")})
    return 0


def _law_setup(args: argparse.Namespace):
    """The setup of ``--config``, with ``--law-switch`` applied where given."""
    import dataclasses

    setup = load_setup(args.config)
    if getattr(args, "law_switch", None):
        setup = dataclasses.replace(setup, control=dataclasses.replace(setup.control, switch=args.law_switch))
    return setup


# ---------------------------------------------------------------- codegen
def _cmd_codegen(args: argparse.Namespace) -> int:
    from ..codegen import compile_program, find_compiler, generate

    setup = _law_setup(args)
    gen = generate(args.out, setup, parametric=args.parametric)
    out = gen.to_dict()
    if args.build:
        find_compiler()
        if not args.parametric:
            out["program"] = str(compile_program(gen))
    if args.json:
        _print_json(out)
    else:
        _print_table("generated controller", {k: v for k, v in out.items() if k != "parameters"})
        _print_table("baked parameters", out["parameters"])
    return 0


# ---------------------------------------------------------------- simulate
def _cmd_simulate(args: argparse.Namespace) -> int:
    from ..events.io import write_evt3
    from ..sim.closed_loop import SimConfig, plot_simulation, simulate
    from ..sim.dvs import DvsParams

    setup = _law_setup(args)
    dvs = DvsParams.ideal() if args.ideal_camera else DvsParams(seed=args.seed)
    cfg = SimConfig(duration=args.duration, ideal=args.ideal, dvs=dvs, median=args.median,
                    x0=args.x0, v0=args.v0, target_switch=args.switch_period if args.target_switch else None,
                    store_events=bool(args.events_out), progress=not args.json)
    res = simulate(setup, cfg)
    out = res.to_dict()
    if args.plot:
        plot_simulation(res, args.plot, setup.orbit.a, setup.orbit.omega)
        out["plot"] = args.plot
    if args.events_out:
        if res.events is None:
            raise EbvsError("--events-out needs events in the loop (drop --ideal)")
        out["events_out"] = args.events_out
        out["events_out_bytes"] = write_evt3(args.events_out, res.events, setup.camera.width,
                                             setup.camera.height)
    _report(args, "closed-loop simulation", out)
    return 0


# ---------------------------------------------------------------- events
def _cmd_events_info(args: argparse.Namespace) -> int:
    from ..events.io import event_info

    info = event_info(args.file)
    _report(args, args.file, info)
    return 0


def _cmd_events_count(args: argparse.Namespace) -> int:
    from ..events.counting import count_file
    from ..events.types import KernelBox
    from ..exceptions import EventFormatError

    if not args.kernel:
        raise EventFormatError("give at least one --kernel X0 Y0 W H")
    kernels = [KernelBox(*k) for k in args.kernel]
    res = count_file(args.file, kernels, args.window_us, t0_us=args.t0_us, method=args.method)
    if args.csv:
        res.write_csv(args.csv)
    out = res.to_dict()
    if args.json:
        _print_json(out)
    elif not args.csv:
        print(f"window {res.window_us} us from t0 = {res.t0_us} us, {len(res.net)} windows, "
              f"{res.events} events ({res.in_kernels} in kernels, {res.corrupt} corrupt words)")
        for i, row in enumerate(res.net):
            print(f"{i:6d} " + " ".join(f"{v:8d}" for v in row))
    return 0


# ---------------------------------------------------------------- run, calibrate, sim-in-the-loop
def _cmd_run(args: argparse.Namespace) -> int:
    from ..runtime.actuators import open_actuator
    from ..runtime.loop import RuntimeConfig, run
    from ..runtime.sources import open_source

    setup = _law_setup(args)
    cfg = RuntimeConfig(median=args.median, realtime=args.realtime, spin_us=args.spin_us)
    source = open_source(args.source, setup.camera.width, setup.camera.height)
    act = open_actuator(args.actuator, setup, setup.control.dt)
    try:
        summary = run(source, act, setup, cfg, log_path=args.log)
    finally:
        act.close()
    out = summary.to_dict()
    if hasattr(act, "history") and act.history:
        out["final_state"] = {"x": act.history[-1][2], "v": act.history[-1][3]}
    _report(args, "runtime", out)
    return 0


def _cmd_calibrate(args: argparse.Namespace) -> int:
    from ..sim.study import calibrate_from_recording

    setup = load_setup(args.config)
    try:
        truth = np.loadtxt(args.truth, delimiter=",", skiprows=1, ndmin=2)
    except (OSError, ValueError) as exc:
        raise EbvsError(f"cannot read ground truth {args.truth!r} (CSV with header, columns t_us,x_m): {exc}") from exc
    aq, al, stats = calibrate_from_recording(setup, args.events, truth[:, 0], truth[:, 1], median=args.median)
    out = {"alpha_q": aq, "alpha_l": al, **stats}
    if args.out:
        from pathlib import Path

        base = Path(args.config).read_text() if args.config else ""
        text = base.rstrip() + ("\n\n" if base.strip() else "")
        if "[control]" in base:
            raise EbvsError("the config already has a [control] section: add alpha_q, alpha_l to it by hand")
        text += f"[control]\nalpha_q = {aq!r}\nalpha_l = {al!r}\n"
        Path(args.out).write_text(text)
        out["written"] = args.out
    _report(args, "calibration", out)
    return 0


def _cmd_sil(args: argparse.Namespace) -> int:
    from ..runtime.simlink import sim_in_the_loop

    setup = _law_setup(args)
    r = sim_in_the_loop(setup, duration=args.duration, log_path=args.log,
                        silence_after=args.cut_after)
    _report(args, "sim-in-the-loop", r)
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="ebvs-cert",
        description="Certify, design and generate event-based visual servoing controllers.",
    )
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("paper-check", help="reproduce every numbered claim of the paper")
    s.add_argument("--simulation", action="store_true",
                   help="also the simulated experiments (Table 1 study, Fig. 5A, Fig. 5B; about 20 s)")
    s.add_argument("--out", default=None, help="directory for the figures of --simulation")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=_cmd_paper_check)

    s = sub.add_parser("estimator", help="symbolic Theorem 1 estimator and bounds for a profile")
    s.add_argument("--profile", required=True, help='sympy expression in u, e.g. "-u**2/(2*sigma**2)"')
    s.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="value of a profile parameter (defaults: the setup's sigma and k)")
    s.add_argument("--kernel", nargs="+", type=float, metavar="N",
                   help="NU NV [OFFSET_U [OFFSET_V]] in pixels (default: the setup's K1)")
    s.add_argument("--u-range", nargs=2, type=float, default=(-900.0, 900.0), metavar=("LO", "HI"))
    s.add_argument("--config", help="TOML file overriding the paper's setup")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=_cmd_estimator)

    s = sub.add_parser("certify", help="certify the orbit of the setup")
    s.add_argument("--config", help="TOML file overriding the paper's setup")
    s.add_argument("--degree", type=int, default=4, help="degree N of the trig polynomial P(t)")
    s.add_argument("--no-iss", action="store_true", help="skip the ISS radii")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=_cmd_certify)

    s = sub.add_parser("certify-ltv", help="Floquet analysis and periodic certificate of any xdot = A(t) x")
    s.add_argument("--matrix", required=True, help='sympy matrix in t, e.g. "[[0, 1], [-(2 - 2*cos(2*t)), -0.2]]"')
    s.add_argument("--period", required=True, help="period, a sympy expression (e.g. pi)")
    s.add_argument("--b", help='disturbance input column, e.g. "[[0], [1]]" (default: last unit vector)')
    s.add_argument("--degree", type=int, default=4, help="degree N of the trig polynomial P(t)")
    s.add_argument("--alpha", type=float, help="certify this rate (default: search the largest)")
    s.add_argument("--iss", action="store_true", help="also compute the ISS gains for b")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=_cmd_certify_ltv)

    s = sub.add_parser("stability-map", help="Floquet-rate maps over (omega, delta) and (omega, a)")
    s.add_argument("--out", default="stability_map.png", help="PNG file to write")
    s.add_argument("--config", help="TOML file overriding the paper's setup")
    s.add_argument("--omega", nargs=2, type=float, default=(1.0, 12.0), metavar=("LO", "HI"))
    s.add_argument("--delta", nargs=2, type=float, default=(0.005, 1.5), metavar=("LO", "HI"))
    s.add_argument("--amplitude", nargs=2, type=float, default=(0.02, 0.5), metavar=("LO", "HI"))
    s.add_argument("--n", type=int, default=30, help="grid points per axis")
    s.add_argument("--sdp-n", type=int, default=6, help="SDP-certified markers per axis (0: none)")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=_cmd_stability_map)

    s = sub.add_parser("robust", help="common P(t) over a parameter box; region of attraction")
    s.add_argument("--config", help="TOML file overriding the paper's setup")
    s.add_argument("--p1", nargs=2, type=float, metavar=("LO", "HI"),
                   help="p1 range (default: forward to backward identified values)")
    s.add_argument("--K", nargs=2, type=float, metavar=("LO", "HI"), help="gain range (default: K)")
    s.add_argument("--degree", type=int, default=4)
    s.add_argument("--roa", action="store_true", help="also the region of attraction")
    s.add_argument("--samples", type=int, default=0, metavar="N_ANGLES",
                   help="sampled region of attraction on N directions (local processes)")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=_cmd_robust)

    s = sub.add_parser("codegen", help="generate the controller as C code (CasADi)")
    s.add_argument("--config", help="TOML file overriding the paper's setup")
    s.add_argument("--law-switch", choices=("v_hat", "reference"), default=None,
                   help="what picks law (8)'s forward/backward constants: v_hat (the paper) or the "
                        "orbit's reference velocity (default: the setup's, v_hat)")
    s.add_argument("--out", required=True, help="output directory")
    s.add_argument("--parametric", action="store_true", help="parameters as a fourth input")
    s.add_argument("--build", action="store_true", help="also compile the standalone program (cached)")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=_cmd_codegen)

    s = sub.add_parser("simulate", help="closed loop: plant + DVS camera + generated controller")
    s.add_argument("--config", help="TOML file overriding the paper's setup")
    s.add_argument("--law-switch", choices=("v_hat", "reference"), default=None,
                   help="what picks law (8)'s forward/backward constants: v_hat (the paper) or the "
                        "orbit's reference velocity (default: the setup's, v_hat)")
    s.add_argument("--duration", type=float, default=30.0, help="simulated time [s]")
    s.add_argument("--ideal", action="store_true", help="feed back exact x xdot and xdot (no camera)")
    s.add_argument("--ideal-camera", action="store_true", help="no mismatch, refractory or noise")
    s.add_argument("--median", type=int, default=3, help="median filter length in windows (odd)")
    s.add_argument("--x0", type=float, default=0.0)
    s.add_argument("--v0", type=float, default=None, help="initial velocity (default a*omega)")
    s.add_argument("--target-switch", action="store_true", help="switch the target +-0.085 m (Fig. 5B)")
    s.add_argument("--switch-period", type=float, default=10.0, help="seconds between target switches")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--plot", metavar="FILE.png")
    s.add_argument("--events-out", metavar="FILE.raw", help="write the events as EVT 3.0")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=_cmd_simulate)

    ev = sub.add_parser("events", help="event files: information and kernel counts").add_subparsers(
        dest="events_command", required=True)
    s = ev.add_parser("info", help="format, sensor size, event counts and time span")
    s.add_argument("file")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=_cmd_events_info)
    s = ev.add_parser("count", help="net counts (ON - OFF) per window in pixel kernels")
    s.add_argument("file")
    s.add_argument("--kernel", nargs=4, type=int, action="append", metavar=("X0", "Y0", "W", "H"))
    s.add_argument("--window-us", type=int, required=True)
    s.add_argument("--t0-us", type=int, default=None, help="window origin (default: first event)")
    s.add_argument("--method", choices=("fused", "compiled", "numpy"), default="fused")
    g = s.add_mutually_exclusive_group()
    g.add_argument("--json", action="store_true")
    g.add_argument("--csv", metavar="OUT")
    s.set_defaults(func=_cmd_events_count)

    s = sub.add_parser("run", help="the runtime: events in, duty commands out (generated controller)")
    s.add_argument("--config", help="TOML file overriding the paper's setup")
    s.add_argument("--law-switch", choices=("v_hat", "reference"), default=None,
                   help="what picks law (8)'s forward/backward constants: v_hat (the paper) or the "
                        "orbit's reference velocity (default: the setup's, v_hat)")
    s.add_argument("--source", required=True, help="event file, udp://HOST:PORT, evk4 or metavision")
    s.add_argument("--actuator", default="null", help="udp://HOST:PORT, serial:DEV, qcar, sim or null")
    s.add_argument("--realtime", action="store_true", help="pace a replay to the recording's time")
    s.add_argument("--spin-us", type=float, default=500.0,
                   help="pacing spins this long before each read instead of sleeping (0: sleep only)")
    s.add_argument("--median", type=int, default=3)
    s.add_argument("--log", metavar="FILE.csv", help="per-window log")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=_cmd_run)

    s = sub.add_parser("calibrate", help="identify alpha_q, alpha_l from a recording with ground truth")
    s.add_argument("--config", help="TOML file overriding the paper's setup")
    s.add_argument("--events", required=True, help="event recording")
    s.add_argument("--truth", required=True, help="CSV with a header and columns t_us, x_m")
    s.add_argument("--median", type=int, default=5)
    s.add_argument("--out", metavar="SETUP.toml", help="write the setup with the constants")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=_cmd_calibrate)

    s = sub.add_parser("sim-in-the-loop", help="simulator as a camera process on loopback + the runtime")
    s.add_argument("--config", help="TOML file overriding the paper's setup")
    s.add_argument("--law-switch", choices=("v_hat", "reference"), default=None,
                   help="what picks law (8)'s forward/backward constants: v_hat (the paper) or the "
                        "orbit's reference velocity (default: the setup's, v_hat)")
    s.add_argument("--duration", type=float, default=20.0)
    s.add_argument("--cut-after", type=float, default=None, help="cut the event stream after S seconds")
    s.add_argument("--log", metavar="FILE.csv")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=_cmd_sil)
    return p


#: Options whose value is an expression that may start with "-" (e.g. "-u**2/2").
_EXPRESSION_OPTIONS = ("--profile", "--matrix", "--period", "--b")


def _join_expression_values(argv: Sequence[str]) -> list[str]:
    """Turn ``--profile -u**2`` into ``--profile=-u**2`` so argparse takes it as a value."""
    out: list[str] = []
    it = iter(range(len(argv)))
    for i in it:
        a = argv[i]
        if a in _EXPRESSION_OPTIONS and i + 1 < len(argv) and argv[i + 1].startswith("-"):
            out.append(f"{a}={argv[i + 1]}")
            next(it, None)
        else:
            out.append(a)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser.parse_args(_join_expression_values(argv))
    try:
        return int(args.func(args) or 0)
    except EbvsError as exc:
        print(f"ebvs-cert {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into head & co.
        sys.stderr.close()
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
