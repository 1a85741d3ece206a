"""``ebvs-cert paper-check``: every numbered claim of the paper beside what ebvs_cert computes."""

from __future__ import annotations

import argparse
import contextlib
import io

from ..paper import claims as paper_claims
from .common import check_output_dir

__all__ = ["cmd_paper_check"]


def cmd_paper_check(args: argparse.Namespace) -> int:
    """Run the analytic claims (and with ``--simulation`` the simulated experiments).

    Parameters
    ----------
    args : argparse.Namespace
        ``simulation``, ``out`` (figure folder, created up front) and ``json``; optionally
        ``seeds``, ``repeats`` and ``table1_seconds`` (Table 1's camera seeds, motion
        repetitions and run length; the library's defaults when absent or None).

    Returns
    -------
    int
        The claims registry's exit code (0 when every claim matches or its difference is explained).
    """
    claims = paper_claims.all_claims()
    if args.simulation:
        if args.out:
            check_output_dir(args.out, "--out")
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf) if args.json else contextlib.nullcontext():
            opts = {k: getattr(args, k) for k in ("seeds", "repeats", "table1_seconds")
                    if getattr(args, k, None) is not None}
            claims += paper_claims.simulation_claims(out_dir=args.out, **opts)
    return paper_claims.run(claims, as_json=args.json)
