"""``ebvs-cert events info`` and ``events count``: event files and net counts in pixel kernels.

A result's ``warnings`` (truncated recording, trailing bytes, corrupt words) are printed on
stderr as ``warning: ...``.
"""

from __future__ import annotations

import argparse
from dataclasses import replace

from ..events import KernelBox, count_file, event_info
from ..exceptions import EventFormatError
from .common import check_output_file, paused_gc, print_json, print_warnings, report

__all__ = ["cmd_events_info", "cmd_events_count"]


def cmd_events_info(args: argparse.Namespace) -> int:
    """Format, sensor size, event counts and time span of an event file.

    Parameters
    ----------
    args : argparse.Namespace
        ``file`` and ``json``.

    Returns
    -------
    int
        0.
    """
    info = event_info(args.file)
    report(args, args.file, dict(info))
    return 0


def cmd_events_count(args: argparse.Namespace) -> int:
    """Net counts (ON - OFF) per window in the ``--kernel`` boxes of an event file.

    Parameters
    ----------
    args : argparse.Namespace
        ``file``, ``kernel``, ``window_us``, ``t0_us``, ``method``, ``json`` and ``csv``.

    Returns
    -------
    int
        0.
    """
    if not args.kernel:
        raise EventFormatError("give at least one --kernel X0 Y0 W H")
    if args.csv:
        check_output_file(args.csv, "--csv")
    kernels = [KernelBox(*k) for k in args.kernel]
    res = count_file(args.file, kernels, args.window_us, t0_us=args.t0_us, method=args.method)
    print_warnings(getattr(res, "warnings", ()))
    if args.csv:
        res.write_csv(args.csv)
    if args.json:
        # the counts go in as the array (turned into lists once, not walked as lists of ints)
        with paused_gc():
            print_json({**replace(res, net=res.net[:0]).to_dict(), "net": res.net})
    elif not args.csv:
        print(f"window {res.window_us} us from t0 = {res.t0_us} us, {len(res.net)} windows, "
              f"{res.events} events ({res.in_kernels} in kernels, {res.corrupt} corrupt words)")
        for i, row in enumerate(res.net):
            print(f"{i:6d} " + " ".join(f"{v:8d}" for v in row))
    return 0
