"""``ebvs-cert run``, ``calibrate`` and ``sim-in-the-loop``: the robot's loop and its constants."""

from __future__ import annotations

import argparse
import warnings
from typing import Any

import numpy as np

from ..exceptions import ConfigError
from ..runtime.actuators import open_actuator
from ..runtime.loop import RuntimeConfig, run
from ..runtime.simlink import sim_in_the_loop
from ..runtime.sources import open_source
from ..setup import write_setup
from ..sim.study import calibrate_from_recording
from .common import check_output_file, progress, report
from .setup_args import load_cli_setup

__all__ = ["cmd_run", "cmd_calibrate", "cmd_sil", "read_truth"]


def cmd_run(args: argparse.Namespace) -> int:
    """The runtime: events in, duty commands out through the generated controller.

    Parameters
    ----------
    args : argparse.Namespace
        ``config``, ``law_switch``, ``source``, ``actuator``, ``realtime``, ``spin_us``, ``median``,
        ``log`` and ``json``.

    Returns
    -------
    int
        0.
    """
    setup = load_cli_setup(args)
    if args.log:
        check_output_file(args.log, "--log")
    cfg = RuntimeConfig(median=args.median, realtime=args.realtime, spin_us=args.spin_us)
    source = open_source(args.source, setup.camera.width, setup.camera.height)
    act = open_actuator(args.actuator, setup, setup.control.dt)
    try:
        summary = run(source, act, setup, cfg, log_path=args.log)
    finally:
        act.close()
    out = summary.to_dict()
    history = getattr(act, "history", None)
    if history:
        out["final_state"] = {"x": history[-1][2], "v": history[-1][3]}
    report(args, "runtime", out)
    return 0


def read_truth(path: str) -> tuple[np.ndarray, np.ndarray]:
    """Ground truth of ``calibrate``: a CSV file with a header line and columns t_us, x_m.

    Parameters
    ----------
    path : str
        The CSV file.

    Returns
    -------
    t_us, x_m : numpy.ndarray
        Times [us] and positions [m].

    Raises
    ------
    ConfigError
        If the file cannot be read or is not such a CSV (one line names what is wrong).
    """
    what = f"ground truth {path!r} (CSV with a header line and columns t_us,x_m)"
    try:
        with warnings.catch_warnings():  # "input contained no data" is refused below
            warnings.simplefilter("ignore", UserWarning)
            truth = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except OSError as exc:
        raise ConfigError(f"cannot read {what}: {exc.strerror or exc}") from exc
    except (ValueError, UnicodeDecodeError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ConfigError(f"cannot read {what}: {first}") from exc
    if truth.shape[0] < 2 or truth.shape[1] < 2:
        raise ConfigError(f"{what}: got {truth.shape[0]} rows of {truth.shape[1]} columns, "
                          "need at least 2 rows of 2 columns")
    if not np.all(np.isfinite(truth[:, :2])):
        raise ConfigError(f"{what}: holds values that are not finite numbers")
    return truth[:, 0], truth[:, 1]


def cmd_calibrate(args: argparse.Namespace) -> int:
    """Identify alpha_q, alpha_l from a recording with ground truth; optionally write the setup.

    ``--out`` is written by :func:`ebvs_cert.setup.write_setup`: the fields that differ from
    the paper's setup (those of ``--config`` and the two constants); with ``--error-bound``
    also ``[iss] eps_q, eps_l``, the largest per-window errors measured, which
    ``certify`` then uses for the radii.

    Parameters
    ----------
    args : argparse.Namespace
        ``config``, ``events``, ``truth``, ``median``, ``out``, ``error_bound`` and ``json``.

    Returns
    -------
    int
        0.
    """
    setup = load_cli_setup(args)
    t_us, x_m = read_truth(args.truth)
    if args.out:
        check_output_file(args.out, "--out")
    with progress("calibrate: counting the recording and fitting", enabled=not args.json):
        aq, al, stats = calibrate_from_recording(setup, args.events, t_us, x_m, median=args.median)
    out: dict[str, Any] = {"alpha_q": aq, "alpha_l": al, **stats}
    if args.out:
        changes: dict[str, Any] = {"control": {"alpha_q": aq, "alpha_l": al}}
        if args.error_bound:  # the measured per-window errors as the radii's error bound
            changes["iss"] = {"eps_q": stats["max_window_error_q"], "eps_l": stats["max_window_error_l"]}
        write_setup(args.out, setup.replace(**changes), only_changed=True)
        out["written"] = args.out
    report(args, "calibration", out)
    return 0


def cmd_sil(args: argparse.Namespace) -> int:
    """Simulator as a camera process on loopback UDP, and the runtime on its events.

    Parameters
    ----------
    args : argparse.Namespace
        ``config``, ``law_switch``, ``duration``, ``cut_after``, ``log`` and ``json``.

    Returns
    -------
    int
        0.
    """
    setup = load_cli_setup(args)
    if args.log:
        check_output_file(args.log, "--log")
    with progress(f"sim-in-the-loop: {args.duration:g} s in real time", enabled=not args.json):
        r = sim_in_the_loop(setup, duration=args.duration, log_path=args.log, silence_after=args.cut_after)
    report(args, "sim-in-the-loop", r)
    return 0
