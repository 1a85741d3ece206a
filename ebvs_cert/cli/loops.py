"""``ebvs-cert certify --model plant|sampled``: the certificate of the loop that runs.

Loaded without the SDP stack (cvxpy): the plant and sampled models need neither, so the
default ``certify`` starts in a fraction of the paper model's import time.
"""

from __future__ import annotations

import argparse
from typing import Any

from ..certify.loop_models import LoopCertificate, certify_plant_loop, certify_sampled_loop
from ..certify.loop_plots import plot_phase_rates
from ..certify.phase_scan import phase_grid
from ..exceptions import ConfigError
from ..executor import parse_executor_spec
from ..setup import Setup
from .common import check_figure_path, not_certified, print_json, progress
from .setup_args import load_cli_setup

__all__ = ["cmd_certify_loop", "certify_loop", "loop_report", "print_loop_table"]


def certify_loop(setup: Setup, model: str, iss: bool, phases: int | str, error_bound: str = "setup",
                 executor: str | None = None) -> LoopCertificate:
    """The certificate of one loop model (as :func:`~ebvs_cert.certify.orbit.certify_setup`).

    Parameters
    ----------
    setup : Setup
        The loop.
    model : str
        ``plant`` or ``sampled``.
    iss : bool
        Also the worst-case radii.
    phases : int, "us" or "all"
        Phases of the window grid (``sampled``).
    error_bound : str
        ``setup`` or ``theorem1`` (``sampled``'s radii).
    executor : str, optional
        Where blocks of phases run (``sampled``); None: serial, ``processes`` for ``phases="us"``
        and ``"all"``.

    Returns
    -------
    LoopCertificate
    """
    if model == "plant":
        return certify_plant_loop(setup, iss=iss)
    if executor is None:
        executor = "processes" if phases in ("us", "all") else "serial"
    return certify_sampled_loop(setup, phases=phases, iss=iss, error_bound=error_bound, executor=executor)


def loop_report(setup: Setup, cert: LoopCertificate) -> dict[str, Any]:
    """The JSON report of a loop certificate, with the setup's loop parameters.

    Parameters
    ----------
    setup : Setup
        The loop certified.
    cert : LoopCertificate
        Its certificate.

    Returns
    -------
    dict
    """
    out = cert.to_dict()
    out["setup"] = {"a": setup.orbit.a, "omega": setup.orbit.omega, "K": setup.control.K,
                    "dt": setup.control.dt, "median": setup.control.median, "switch": setup.control.switch}
    return out


def check_phase_options(setup: Setup, args: argparse.Namespace) -> None:
    """Refuse a bad ``--executor`` spec, or ``--phases us`` with a window of no whole microseconds,
    before any work.

    Parameters
    ----------
    setup : Setup
        The setup whose window the phases divide.
    args : argparse.Namespace
        ``phases`` and ``executor``.

    Raises
    ------
    ConfigError
        If either option cannot be used.
    """
    if getattr(args, "executor", None):
        parse_executor_spec(args.executor)
    if getattr(args, "phases", None) in ("us", "all"):
        phase_grid(setup.control.dt, args.phases)


def cmd_certify_loop(args: argparse.Namespace) -> int:
    """Certify the plant or sampled model of the setup's loop.

    Parameters
    ----------
    args : argparse.Namespace
        ``config``, ``model``, ``phases``, ``error_bound``, ``no_iss``, ``law_switch``, ``plot``
        (sampled only) and ``json``.

    Returns
    -------
    int
        0 certified, 1 not certified.
    """
    setup = load_cli_setup(args)
    check_phase_options(setup, args)
    if args.model == "plant" and getattr(args, "error_bound", "setup") != "setup":
        raise ConfigError("--error-bound theorem1 is the sampled model's (per-window bounds); --model plant "
                          "takes the error bound of [iss]")
    # --plot with another model is refused by the dispatcher, and by plot_phase_rates itself
    plot = check_figure_path(args.plot, "--plot") if getattr(args, "plot", None) else None
    steps = f"certify --model {args.model}: orbit, lifted monodromy, certificate" + (
        "" if args.no_iss else ", worst-case radii")
    with progress(steps, enabled=not args.json):
        cert = certify_loop(setup, args.model, not args.no_iss, args.phases, getattr(args, "error_bound", "setup"),
                            getattr(args, "executor", None))
    out = loop_report(setup, cert)
    if plot is not None:
        plot_phase_rates(out, plot)
        out["plot"] = str(plot.absolute())
    if args.json:
        print_json(out)
    else:
        print_loop_table(out)
    return 0 if cert.certified else not_certified(out["status"])


def print_loop_table(out: dict[str, Any]) -> None:
    """Print ``LoopCertificate.to_dict()`` (``certify --model plant|sampled``) as a short report.

    Parameters
    ----------
    out : dict
        What :func:`loop_report` returns.
    """
    if out["model"] == "sampled":
        what = f"window {out['setup']['dt'] * 1e3:g} ms, median {out['setup']['median']}"
    else:  # the continuous loop: no window, no median
        what = "continuous time, exact feedback"
    print(f"model                    {out['model']} (switch {out['setup']['switch']}, {what})")
    print(f"exact rate               {out['floquet_rate']:.6g} /s")
    rate = out["certified_rate"]
    print(f"certified rate           {_g(rate)}"
          + (f"  ({out['certified_fraction_of_floquet']:.4f} of the exact)" if rate else ""))
    print(f"kappa                    {_g(out['kappa'])}")
    if len(out["cases"]) > 1:
        cases = out["cases"]
        run = (out.get("running_phase") or {}).get("phase")
        shown = _shown_cases(cases, run)
        print("rate against the window grid's phase:" + ("" if len(shown) == len(cases) else
              f" {len(shown)} of the {len(cases)} phases (phase 0, the worst, evenly spaced; --json lists "
              "all, --plot draws all)"))
        for c in shown:
            mark = "   <- the simulator's and the runtime's grid" if c["phase"] == run else ""
            print(f"  phase {c['phase'] * 1e3:7.3f} ms   exact {c['rate']:.6g}   certified {_g(c['certified_rate'])}"
                  + mark)
    if out.get("iss"):
        i = out["iss"]
        print(f"worst-case |x|           {i['position_lower']:.4g} .. {i['position_upper']:.4g} m "
              f"(errors |e_q| <= {i['error_bound']['eps_q']:.4g}, |e_l| <= {i['error_bound']['eps_l']:.4g} "
              f"per window, {i['error_bound']['source']}"
              + (f", residuals <= {i['error_bound']['counts_q']:g}, {i['error_bound']['counts_l']:g} counts"
                 if "counts_q" in i["error_bound"] else "") + ")")
    b = out.get("between_instants")
    if b:
        print(f"inside the windows       kappa {_g(b['kappa'])} (every t, not only the window instants)"
              + (f"; |x| <= {b['position_upper']:.4g} m at every instant" if b.get("position_upper") else ""))
    cov = out.get("phase_cover")
    if cov:
        print(f"every phase              {cov['proved_cells']} cells proved, rate >= {_g(cov['claimed_rate'])} /s, "
              f"kappa {_g(cov['kappa'])}" + (f"; {len(cov['unproved'])} cell(s) of {cov['unproved_width'] * 1e9:.3g} "
                                             "ns left out" if cov["unproved"] else ""))
    for n in out["notes"][:5]:
        print(f"note: {n}")
    print(f"covers: {out['covers']}")
    if out.get("plot"):
        print(f"plot                     {out['plot']}")
    print(out["status"])


#: Phases the table lists at most (the JSON lists every phase).
TABLE_PHASES = 12


def _shown_cases(cases: list[dict[str, Any]], running: float | None) -> list[dict[str, Any]]:
    """Every case, or, for many phases, the running phase, the worst and evenly spaced ones, in order."""
    if len(cases) <= TABLE_PHASES:
        return cases
    keep = {round(i * (len(cases) - 1) / (TABLE_PHASES - 3)) for i in range(TABLE_PHASES - 2)}
    keep.add(min(range(len(cases)), key=lambda i: cases[i]["rate"]))
    keep.update(i for i, c in enumerate(cases) if c["phase"] == running)
    keep.update([i for i, c in enumerate(cases) if not c["certified"]][:3])  # what failed, first
    return [cases[i] for i in sorted(keep)]


def _g(v: float | None) -> str:
    return "-" if v is None else f"{v:.6g}"
