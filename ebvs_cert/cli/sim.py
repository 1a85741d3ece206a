"""``ebvs-cert codegen`` and ``simulate``: the generated C controller, and the closed loop around it."""

from __future__ import annotations

import argparse

from .. import events
from ..codegen import compile_program, find_compiler, generate
from ..exceptions import ConfigError
from ..sim.closed_loop import SimConfig, plot_simulation, simulate
from ..sim.dvs import DvsParams
from .common import check_figure_path, check_output_file, print_json, print_table, report
from .setup_args import load_cli_setup

__all__ = ["cmd_codegen", "cmd_simulate", "MIN_WINDOWS"]

#: Fewest counting windows a simulation must span: the orbit metrics and the real-time
#: factor need two samples.
MIN_WINDOWS = 2


def cmd_codegen(args: argparse.Namespace) -> int:
    """Generate law (8) of the setup as C code (CasADi); with ``--build`` compile the program.

    Parameters
    ----------
    args : argparse.Namespace
        ``config``, ``law_switch``, ``out``, ``parametric``, ``build`` and ``json``.

    Returns
    -------
    int
        0.
    """
    setup = load_cli_setup(args)
    if args.build:
        find_compiler()  # before writing anything
    gen = generate(args.out, setup, parametric=args.parametric)
    out = gen.to_dict()
    if args.build and not args.parametric:
        out["program"] = str(compile_program(gen))
    if args.json:
        print_json(out)
    else:
        print_table("generated controller", {k: v for k, v in out.items() if k != "parameters"})
        print_table("baked parameters", out["parameters"])
    return 0


def cmd_simulate(args: argparse.Namespace) -> int:
    """Run the closed loop (plant + DVS camera + generated controller) and report the orbit.

    Output paths and the duration are checked before the run starts.

    Parameters
    ----------
    args : argparse.Namespace
        ``config``, ``law_switch``, ``duration``, ``ideal``, ``feedback``, ``ideal_camera``, ``median``, ``x0``,
        ``v0``, ``target_switch``, ``switch_period``, ``seed``, ``plot``, ``events_out`` and ``json``.

    Returns
    -------
    int
        0.
    """
    setup = load_cli_setup(args)
    dt = setup.control.dt
    if int(round(args.duration / dt)) < MIN_WINDOWS:
        raise ConfigError(
            f"--duration {args.duration:g} s is shorter than {MIN_WINDOWS} counting windows of "
            f"dt = {dt:g} s (the orbit metrics need at least {MIN_WINDOWS}); give --duration >= "
            f"{MIN_WINDOWS * dt:g}")
    if args.events_out and args.ideal:
        raise ConfigError("--events-out needs events in the loop (drop --ideal)")
    plot = check_figure_path(args.plot, "--plot") if args.plot else None
    if args.events_out:
        check_output_file(args.events_out, "--events-out")
    dvs = DvsParams.ideal() if args.ideal_camera else DvsParams(seed=args.seed)
    feedback = args.feedback or ("instant" if args.ideal else "events")
    if args.ideal and feedback != "instant":
        raise ConfigError(f"--ideal means --feedback instant, not {feedback}")
    cfg = SimConfig(duration=args.duration, feedback=feedback, dvs=dvs, median=args.median,
                    x0=args.x0, v0=args.v0, target_switch=args.switch_period if args.target_switch else None,
                    store_events=bool(args.events_out), progress=not args.json)
    res = simulate(setup, cfg)
    out = res.to_dict()
    if plot is not None:
        plot_simulation(res, str(plot), setup.orbit.a, setup.orbit.omega)
        out["plot"] = str(plot.absolute())  # FILE without an extension: FILE.png, the file written
    if args.events_out:
        if res.events is None:
            raise ConfigError("--events-out needs events in the loop (drop --ideal)")
        out["events_out"] = args.events_out
        out["events_out_bytes"] = events.write_evt3(args.events_out, res.events, setup.camera.width,
                                             setup.camera.height)
    report(args, "closed-loop simulation" + (f", figure written to {out['plot']}" if plot is not None else ""), out)
    return 0
