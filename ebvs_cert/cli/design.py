"""``ebvs-cert design``: gains, orbit, window, median and switch under limits, with the certificate attached."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from ..design import DesignSpace, design
from ..design.report import comparison_rows, validate_design, write_design
from ..design.sensitivity import PlantBox, sensitivity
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
        ``config``, ``objective``, ``plant_box``, the limit flags of :data:`LIMIT_FLAGS`, ``out``,
        ``codegen``, ``executor``, ``store``, ``quick``, ``no_validate``, ``seeds``, ``sensitivity``,
        ``plant_error`` and ``json``.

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
    box = _box(args)
    out = check_output_dir(args.out, "--out")
    space = DesignSpace(grid=2, rounds=1, discrete=False) if args.quick else DesignSpace()
    quiet = args.json

    def say(msg: str) -> None:
        if not quiet:
            print(f"\r{msg:<70}", end="", file=sys.stderr, flush=True)

    result = design(setup, objective=args.objective, space=space, executor=args.executor,
                    progress=say, store=args.store, box=box)
    sens = None
    if args.sensitivity and result.feasible and result.setup is not None:
        sens = sensitivity(result.setup, plant_error=args.plant_error, executor=args.executor, store=args.store,
                           progress=say, nominal=result.best)
    if not quiet:
        print(file=sys.stderr)
    validation = None
    if result.feasible and not args.no_validate and args.seeds > 0:
        validation = validate_design(result, seeds=tuple(range(args.seeds)))
    files = write_design(result, out, codegen=args.codegen and result.feasible, validation=validation,
                         sensitivity=sens)
    if args.json:
        print_json({**result.to_dict(), "comparison": comparison_rows(result), "validation": validation,
                    "sensitivity": None if sens is None else sens.to_dict(), "files": files})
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
        if sens is not None:
            _print_sensitivity(sens)
        for k, v in files.items():
            print(f"  {k}: {v}")
    if not result.feasible:
        return not_certified(f"infeasible: {result.reason}")
    if validation is not None and not validation["holds"]:
        return not_certified("the design is certified but its simulation with events in the loop left the "
                             "certified tube (see report.json, validation)")
    return 0


def _box(args: argparse.Namespace) -> PlantBox | None:
    """The plant box of ``--plant-box`` (None: the default), refused without ``--objective robust``."""
    e = getattr(args, "plant_box", None)
    if e is None:
        return None
    if args.objective != "robust":
        raise ConfigError("--plant-box needs --objective robust")
    if len(e) == 2:
        raise ConfigError(f"--plant-box takes one error for p1, p2, p3 or three, got 2: {e[0]:g} {e[1]:g}")
    return PlantBox(*(e * 3 if len(e) == 1 else e))


def _print_sensitivity(sens: Any) -> None:
    print(f"  sensitivity (each variant certified like the design; plant errors +-{sens.plant_error:.0%}, "
          "the law's constants nominal):")
    print(f"    {'variable':<10} {'step':<52} {'d(radius/a)/dvar':>17} {'d(rate)/dvar':>13}")
    for v in sens.variables:
        print(f"    {v['variable']:<10} {v['step']:<52} {_fmt(v['d_radius_rel']):>17} {_fmt(v['d_rate']):>13}  "
              f"[{v['d_radius_rel_unit']}, {v['d_rate_unit']}]")
    print(f"    {'plant':<10} {'scale':>6} {'radius/a':>10} {'rate [1/s]':>11} {'orbit amp':>10} {'centre':>9}")
    for p in sens.plant:
        print(f"    {p['constant']:<10} {p['scale']:>6.3g} {_fmt(p['radius_rel']):>10} {_fmt(p['certified_rate']):>11} "
              f"{_fmt(p['orbit_amplitude']):>10} {_fmt(p['orbit_center']):>9}")


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.5g}"
    return str(v)
