"""``ebvs-cert design``: gains, orbit, window, median and switch under limits, with the certificate attached."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from ..design import DesignSpace, design
from ..design.report import comparison_rows, validate_design, write_design
from ..exceptions import ConfigError
from .common import check_output_dir, not_certified, print_json
from .design_args import LIMIT_FLAGS
from .setup_args import load_cli_setup

__all__ = ["cmd_design"]



def cmd_design(args: argparse.Namespace) -> int:
    """Run the design search, write its outputs, validate it in simulation.

    Parameters
    ----------
    args : argparse.Namespace
        ``config``, ``objective``, the limit flags of :data:`LIMIT_FLAGS`, ``out``, ``codegen``,
        ``executor``, ``store``, ``quick``, ``no_validate``, ``seeds`` and ``json``.

    Returns
    -------
    int
        0 with a design, 1 when the limits are infeasible (the binding limit named).
    """
    setup = load_cli_setup(args)
    overrides = {k: getattr(args, k) for k in LIMIT_FLAGS if getattr(args, k) is not None}
    if overrides:
        setup = setup.replace(limits=overrides)
    if args.seeds < 0:
        raise ConfigError("--seeds must be >= 0")
    out = check_output_dir(args.out, "--out")
    space = DesignSpace(grid=2, rounds=1, discrete=False) if args.quick else DesignSpace()
    quiet = args.json

    def say(msg: str) -> None:
        if not quiet:
            print(f"\r{msg:<70}", end="", file=sys.stderr, flush=True)

    result = design(setup, objective=args.objective, space=space, executor=args.executor,
                    progress=say, store=args.store)
    if not quiet:
        print(file=sys.stderr)
    validation = None
    if result.feasible and not args.no_validate and args.seeds > 0:
        validation = validate_design(result, seeds=tuple(range(args.seeds)))
    files = write_design(result, out, codegen=args.codegen and result.feasible, validation=validation)
    if args.json:
        print_json({**result.to_dict(), "comparison": comparison_rows(result), "validation": validation,
                    "files": files})
    else:
        print(f"design ({result.objective}): {result.reason}")
        rows = comparison_rows(result)
        w = max(len(r["quantity"]) for r in rows)
        print(f"  {'':<{w}}  {'design':>14}  {'baseline':>14}")
        for r in rows:
            print(f"  {r['quantity']:<{w}}  {_fmt(r['design']):>14}  {_fmt(r['baseline']):>14}")
        if validation is not None:
            print(f"  validation ({len(validation['runs'])} camera seeds, events in the loop): "
                  f"{'holds its orbit within the certified radius' if validation['holds'] else 'DOES NOT hold'}")
        for k, v in files.items():
            print(f"  {k}: {v}")
    if not result.feasible:
        return not_certified(f"infeasible: {result.reason}")
    if validation is not None and not validation["holds"]:
        return not_certified("the design is certified but its simulation with events in the loop left the "
                             "certified tube (see report.json, validation)")
    return 0


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.5g}"
    return str(v)
