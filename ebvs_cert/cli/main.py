"""Command line interface ``ebvs-cert``: the parser, the dispatch and the exit codes.

Every subcommand runs on the paper's setup by default, takes ``--config FILE`` (TOML
overrides) where a setup is involved, and prints a readable table or, with ``--json``, a
JSON object. Exit codes a script can trust:

- 0: success (certified, feasible);
- 1: ran, but not certified / infeasible (the reason on stderr);
- 2: bad input or usage, one line ``ebvs-cert: error: ...`` on stderr;
- 3: an internal error (a bug; rerun with ``EBVS_DEBUG=1`` for the traceback).

A command's module (:mod:`ebvs_cert.cli.certify` and its siblings) is imported only when
the command runs, so ``ebvs-cert --version`` and ``--help`` do not pay for cvxpy or numba.
"""

from __future__ import annotations

import argparse
import importlib
import math
import os
import sys
import traceback
from collections.abc import Sequence
from typing import Any, NoReturn

from ..exceptions import ConfigError, EbvsError
from .design_args import LIMIT_FLAGS, LIMIT_HELP

__all__ = ["main", "build_parser", "EXIT_OK", "EXIT_NOT_CERTIFIED", "EXIT_USAGE", "EXIT_INTERNAL"]

PROG = "ebvs-cert"
EXIT_OK = 0
EXIT_NOT_CERTIFIED = 1
EXIT_USAGE = 2
EXIT_INTERNAL = 3
#: Set (to anything but "" or "0") to see the traceback of an error.
DEBUG_ENV = "EBVS_DEBUG"

_JSON_HELP = "print a JSON object instead of a table"
_CONFIG_HELP = "TOML file overriding the paper's setup"
_SWITCH_HELP = ("what picks law (8)'s forward/backward constants: v_hat (the paper) or the orbit's "
                "reference velocity (default: the setup's [control] switch; reference in the default setup)")


class _UsageError(Exception):
    """A command line argparse refused (exit code 2)."""


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line, raised to :func:`main` instead of exiting."""

    def error(self, message: str) -> NoReturn:
        command = self.prog.removeprefix(PROG).strip()
        raise _UsageError(f"{command + ': ' if command else ''}{message} (see '{self.prog} --help')")


# ---------------------------------------------------------------- argument types
def _int_at_least(lo: int, what: str = "") -> Any:
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if v < lo:
            raise argparse.ArgumentTypeError(f"must be >= {lo}{what}, got {v}")
        return v

    parse.__name__ = f"int>={lo}"
    return parse


def _phases(text: str) -> int | str:
    """``--phases``: a whole number >= 1, ``us`` (every whole microsecond of the window) or ``all``
    (those, and every phase between them, proved by cells)."""
    if text in ("us", "all"):
        return text
    try:
        return _int_at_least(1)(text)
    except argparse.ArgumentTypeError as exc:
        raise argparse.ArgumentTypeError(f"{exc} (or 'us': every whole-microsecond phase; 'all': every "
                                         "phase)") from None


_phases.__name__ = "phases"


def _float(positive: bool = False, nonnegative: bool = False) -> Any:
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"must be finite, got {text}")
        if positive and not v > 0:
            raise argparse.ArgumentTypeError(f"must be positive, got {text}")
        if nonnegative and v < 0:
            raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
        return v

    parse.__name__ = "number"
    return parse


def _range_action(strict: bool = True) -> type[argparse.Action]:
    """An action for ``--opt LO HI`` that refuses a reversed (or, if strict, empty) range."""

    class RangeAction(argparse.Action):
        def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                     values: Any, option_string: str | None = None) -> None:
            lo, hi = values
            if lo > hi or (strict and lo == hi):
                raise argparse.ArgumentError(
                    self, f"LO must be {'below' if strict else 'at most'} HI, got {lo:g} {hi:g}")
            setattr(namespace, self.dest, (lo, hi))

    return RangeAction


def _between_nargs(lo: int, hi: int, shape: str) -> type[argparse.Action]:
    """An action for ``nargs="+"`` that takes ``lo`` to ``hi`` values."""

    class BetweenAction(argparse.Action):
        def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                     values: Any, option_string: str | None = None) -> None:
            if not lo <= len(values) <= hi:
                raise argparse.ArgumentError(
                    self, f"takes {shape} ({lo} to {hi} numbers), got {len(values)}: "
                          + " ".join(f"{v:g}" for v in values))
            setattr(namespace, self.dest, list(values))

    return BetweenAction


def _version() -> str:
    from .. import __version__  # the facade's __init__ only; heavy parts stay unloaded

    return f"{PROG} {__version__}"


# ---------------------------------------------------------------- the parser
def _common(s: argparse.ArgumentParser, config: bool = True, switch: bool = False) -> None:
    if config:
        s.add_argument("--config", metavar="FILE.toml", help=_CONFIG_HELP)
    if switch:
        s.add_argument("--law-switch", choices=("v_hat", "reference"), default=None, help=_SWITCH_HELP)


def _handler(s: argparse.ArgumentParser, module: str, func: str) -> None:
    s.set_defaults(handler=(module, func))


def build_parser() -> argparse.ArgumentParser:
    """The ``ebvs-cert`` argument parser (every command and option, with its help text).

    Returns
    -------
    argparse.ArgumentParser
        Its ``parse_args`` sets ``handler = (module, function)`` of the command's module in
        :mod:`ebvs_cert.cli`; usage errors raise instead of exiting (see :func:`main`).
    """
    p = _Parser(prog=PROG, description="Certify, design and generate event-based visual servoing "
                                       "controllers. Exit codes: 0 success, 1 ran but not certified, "
                                       "2 bad input or usage.")
    p.add_argument("--version", action="version", version=_version(), help="print the version and exit")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    nonneg = _int_at_least(0)
    degree = _int_at_least(0)

    s = sub.add_parser("paper-check", help="reproduce every numbered claim of the paper")
    s.add_argument("--simulation", action="store_true",
                   help="also the simulated experiments (Table 1 study, Fig. 5A, Fig. 5B; about 40 s)")
    s.add_argument("--seeds", type=_int_at_least(1), default=None, metavar="N",
                   help="camera seeds per Table 1 trial (with --simulation; default 2)")
    s.add_argument("--repeats", type=_int_at_least(1), default=None, metavar="N",
                   help="random motions per Table 1 trial and seed (with --simulation; default 2)")
    s.add_argument("--table1-seconds", type=_float(positive=True), default=None, metavar="S",
                   help="length of each Table 1 run [s] (with --simulation; default 10)")
    s.add_argument("--out", default=None, metavar="DIR",
                   help="directory for the figures of --simulation, created if missing: fig5a.png, fig5b.png "
                        "(diagnostics) and fig5a_paper.png, fig5b_paper.png (the paper's form), each also "
                        "with _reference_switch; no figures without it")
    s.add_argument("--json", action="store_true", help=_JSON_HELP)
    _handler(s, "paper", "cmd_paper_check")

    s = sub.add_parser("estimator", help="symbolic Theorem 1 estimator and bounds for a profile")
    s.add_argument("--profile", required=True, help='sympy expression in u, e.g. "-u**2/(2*sigma**2)"')
    s.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="value of a profile parameter (defaults: the setup's sigma and k)")
    s.add_argument("--kernel", nargs="+", type=_float(), metavar="N",
                   action=_between_nargs(2, 4, "NU NV [OFFSET_U [OFFSET_V]]"),
                   help="NU NV [OFFSET_U [OFFSET_V]] in pixels: kernel width and height, both needed, "
                        "then the offsets of its centre (default: the setup's K1)")
    s.add_argument("--u-range", nargs=2, type=_float(), default=(-900.0, 900.0), metavar=("LO", "HI"),
                   action=_range_action(), help="image columns [px] over which the profile is shown")
    _common(s)
    s.add_argument("--json", action="store_true", help=_JSON_HELP)
    _handler(s, "estimator", "cmd_estimator")

    s = sub.add_parser("certify", help="certify the orbit of the setup")
    _common(s, switch=True)
    s.add_argument("--model", choices=("sampled", "plant", "paper", "all"), default="sampled",
                   help="sampled (default): the loop as the simulator and the robot run it (window averages, "
                        "median, held command, over the window grid's phase); plant: the continuous loop on "
                        "the switched plant (saltation at the reversals); paper: the paper's linearisation "
                        "(forward constants, Corollaries 1-2); all: the three side by side")
    s.add_argument("--phases", type=_phases, default=8,
                   help="phases of the window grid computed for --model sampled: N equally spaced (default 8), "
                        "or 'us': every whole microsecond of the window (5000 at 5 ms), the phases a runtime on "
                        "the camera's microsecond time base can run (with --executor processes, the default "
                        "for 'us', about ten seconds on two cores); or 'all': every phase, those and the ones "
                        "between them, proved cell by cell (a few minutes on two cores)")
    s.add_argument("--executor", default=None, metavar="SPEC",
                   help="where blocks of --model sampled's phases run: serial, processes[:N], dask-local[:N] "
                        "or dask:ADDRESS (default: serial, processes for --phases us and all)")
    s.add_argument("--error-bound", choices=("setup", "theorem1"), default="setup",
                   help="per-window error bound of --model sampled's radii: setup ([iss] eps_q, eps_l, e.g. "
                        "measured by calibrate) or theorem1 (Theorem 1 over the orbit's envelope plus the count "
                        "quantisation; slower: derives the bounds)")
    s.add_argument("--degree", type=degree, default=None,
                   help="degree N of the trig polynomial P(t) (--model paper, default 4); refused when the SDP "
                        "would not fit the machine (degree <= 24 for the paper's orbit)")
    s.add_argument("--no-iss", action="store_true", help="skip the ISS radii")
    s.add_argument("--plot", metavar="FILE.png",
                   help="draw --model sampled's exact and certified rate against the window grid's phase")
    s.add_argument("--json", action="store_true", help=_JSON_HELP)
    _handler(s, "certify", "cmd_certify")

    s = sub.add_parser("certify-ltv", help="Floquet analysis and periodic certificate of any xdot = A(t) x")
    s.add_argument("--matrix", required=True, help='sympy matrix in t, e.g. "[[0, 1], [-(2 - 2*cos(2*t)), -0.2]]"')
    s.add_argument("--period", required=True, help="period, a sympy expression (e.g. pi)")
    s.add_argument("--b", help='disturbance input column, e.g. "[[0], [1]]" (default: last unit vector)')
    s.add_argument("--degree", type=degree, default=4,
                   help="degree N of the trig polynomial P(t); refused when the SDP would not fit the machine")
    s.add_argument("--alpha", type=_float(), help="certify this rate (default: search the largest)")
    s.add_argument("--iss", action="store_true", help="also compute the ISS gains for b")
    s.add_argument("--route", choices=("ode", "sdp", "lifted", "both"), default="both",
                   help="ode: periodic solution of the Lyapunov ODE, proved for every t (tight), then the lifted "
                        "route if it proves < 0.95 of the exact rate; lifted: validated transition matrices and a "
                        "periodic Lyapunov sequence; sdp: trigonometric P(t) of degree --degree by SDP; "
                        "both (default): ode (+ lifted) and sdp")
    s.add_argument("--json", action="store_true", help=_JSON_HELP)
    _handler(s, "certify", "cmd_certify_ltv")

    s = sub.add_parser("stability-map", help="Floquet-rate maps over (omega, delta) and (omega, a)")
    s.add_argument("--out", default="stability_map.png", metavar="FILE.png",
                   help="figure to write (default: stability_map.png in the current directory; "
                        "no extension: .png is added); the path written is reported")
    _common(s)
    pos = _float(positive=True)
    s.add_argument("--omega", nargs=2, type=pos, default=(1.0, 12.0), metavar=("LO", "HI"),
                   action=_range_action(), help="orbit frequency range [rad/s]")
    s.add_argument("--delta", nargs=2, type=pos, default=(0.005, 1.5), metavar=("LO", "HI"),
                   action=_range_action(), help="delta = K a^2 range (log-spaced)")
    s.add_argument("--amplitude", nargs=2, type=pos, default=(0.02, 0.5), metavar=("LO", "HI"),
                   action=_range_action(), help="orbit amplitude range a [m] of the second panel")
    s.add_argument("--n", type=_int_at_least(2), default=30, help="grid points per axis (>= 2)")
    s.add_argument("--sdp-n", type=nonneg, default=6, help="SDP-certified markers per axis (0: none)")
    s.add_argument("--executor", default="serial", metavar="SPEC",
                   help="where the map's rows and SDP points run: serial (default), processes[:N], "
                        "dask-local[:N] (a local dask cluster of N worker processes; needs the dask extra) "
                        "or dask:ADDRESS (a running dask scheduler); the map is the same in every mode")
    s.add_argument("--store", default=None, metavar="DIR",
                   help="keep each finished row and point in DIR (created if missing): a rerun, or an "
                        "interrupted run started again, computes only what is missing")
    s.add_argument("--json", action="store_true", help=_JSON_HELP)
    _handler(s, "certify", "cmd_stability_map")

    s = sub.add_parser("robust", help="common P(t) over a parameter box; region of attraction")
    _common(s)
    s.add_argument("--p1", nargs=2, type=pos, metavar=("LO", "HI"), action=_range_action(strict=False),
                   help="p1 range (default: forward to backward identified values)")
    s.add_argument("--K", nargs=2, type=pos, metavar=("LO", "HI"), action=_range_action(strict=False),
                   help="gain range (default: K)")
    s.add_argument("--degree", type=degree, default=4, help="degree N of the common P(t)")
    s.add_argument("--roa", action="store_true", help="also the region of attraction")
    s.add_argument("--samples", type=nonneg, default=0, metavar="N_ANGLES",
                   help="sampled region of attraction on N directions (with --roa; see --executor)")
    s.add_argument("--executor", default="processes", metavar="SPEC",
                   help="where the simulations of --samples run: processes[:N] (default: one per core), "
                        "serial, dask-local[:N] or dask:ADDRESS (dask needs the dask extra)")
    s.add_argument("--store", default=None, metavar="DIR",
                   help="keep each finished simulation of --samples in DIR: a rerun computes only what is "
                        "missing")
    s.add_argument("--json", action="store_true", help=_JSON_HELP)
    _handler(s, "certify", "cmd_robust")

    s = sub.add_parser("design", help="design a, omega, K, dt, median and switch under the [limits] of the setup, "
                       "every candidate certified (sampled model)")
    _common(s)
    s.add_argument("--objective", choices=("radius", "rate", "robust"), default="radius",
                   help="radius (default): smallest certified ISS radius / a with rate >= alpha_min; "
                        "rate: largest certified rate within the limits; robust: smallest largest radius / a "
                        "over the plants at the corners and centre of --plant-box (each checked, rate >= "
                        "alpha_min at each)")
    s.add_argument("--plant-box", type=_float(nonnegative=True), nargs="+", default=None, metavar="E",
                   action=_between_nargs(1, 3, "E or E1 E2 E3"),
                   help="with --objective robust: relative errors on p1, p2, p3 (one for all three, or three; "
                        "forward and backward scaled alike; default 0.1)")
    s.add_argument("--sensitivity", action="store_true",
                   help="also the certified radius / a and rate against each design variable and each plant "
                        "constant (report.json 'sensitivity', sensitivity.png; 22 more certificates: 40 s on the paper's "
                        "loop, 3 min with a 2 ms window)")
    s.add_argument("--plant-error", type=_float(nonnegative=True), default=0.02, metavar="E",
                   help="with --sensitivity: relative error on each plant constant, one at a time (default 0.02)")
    for field, flag in LIMIT_FLAGS.items():
        s.add_argument(flag, dest=field, type=_float(), default=None, metavar="X",
                       help=f"{LIMIT_HELP[field]} (overrides [limits] {field})")
    s.add_argument("--out", default="design_out", metavar="DIR",
                   help="folder for design.toml, report.json and design.png (default: ./design_out)")
    s.add_argument("--codegen", action="store_true", help="also generate the design's C controller in DIR/controller")
    s.add_argument("--executor", default="serial", metavar="SPEC",
                   help="where candidates are certified: serial (default), processes[:N], dask-local[:N] or "
                        "dask:ADDRESS")
    s.add_argument("--store", default=None, metavar="DIR", help="keep finished candidates in DIR; a rerun resumes")
    s.add_argument("--quick", action="store_true",
                   help="a small search: 2 points per axis, 1 refinement round, no window/median/switch stage")
    s.add_argument("--no-validate", action="store_true", help="skip the validation runs with events in the loop")
    s.add_argument("--seeds", type=nonneg, default=3, metavar="N",
                   help="camera seeds of the validation runs (default 3, 30 s each)")
    s.add_argument("--json", action="store_true", help=_JSON_HELP)
    _handler(s, "design", "cmd_design")

    s = sub.add_parser("codegen", help="generate the controller as C code (CasADi)")
    _common(s, switch=True)
    s.add_argument("--out", required=True, metavar="DIR", help="output directory (created if missing)")
    s.add_argument("--parametric", action="store_true", help="parameters as a fourth input")
    s.add_argument("--build", action="store_true", help="also compile the standalone program (cached)")
    s.add_argument("--json", action="store_true", help=_JSON_HELP)
    _handler(s, "sim", "cmd_codegen")

    s = sub.add_parser("simulate", help="closed loop: plant + DVS camera + generated controller")
    _common(s, switch=True)
    s.add_argument("--duration", type=pos, default=30.0,
                   help="simulated time [s]; at least two counting windows (2 dt)")
    s.add_argument("--ideal", action="store_true", help="feed back exact x xdot and xdot (no camera)")
    s.add_argument("--feedback", choices=("events", "window", "instant"), default=None,
                   help="what the law is fed: the camera's counts (events, default), the exact window averages "
                        "(window: the certificate's sampled model) or x xdot, xdot at the window start (instant)")
    s.add_argument("--ideal-camera", action="store_true", help="no mismatch, refractory or noise")
    s.add_argument("--median", type=_int_at_least(1), default=None,
                   help="median filter length in windows (odd; default: [control] median of the setup, 3)")
    s.add_argument("--x0", type=_float(), default=0.0, help="initial position [m]")
    s.add_argument("--v0", type=_float(), default=None, help="initial velocity [m/s] (default a*omega)")
    s.add_argument("--target-switch", action="store_true", help="switch the target +-0.085 m (Fig. 5B)")
    s.add_argument("--switch-period", type=pos, default=10.0, help="seconds between target switches")
    s.add_argument("--seed", type=nonneg, default=0, help="seed of the camera's random non-idealities")
    s.add_argument("--plot", metavar="FILE.png",
                   help="figure of the run (no extension: .png is added; the folder must exist)")
    s.add_argument("--events-out", metavar="FILE.raw", help="write the events as EVT 3.0")
    s.add_argument("--json", action="store_true", help=_JSON_HELP)
    _handler(s, "sim", "cmd_simulate")

    ev = sub.add_parser("events", help="event files: information and kernel counts").add_subparsers(
        dest="events_command", required=True, metavar="SUBCOMMAND")
    s = ev.add_parser("info", help="format, sensor size, event counts and time span")
    s.add_argument("file", help="event file (EVT 3.0 / EVT 2.x RAW, AEDAT4, HDF5, ...)")
    s.add_argument("--json", action="store_true", help=_JSON_HELP)
    _handler(s, "events", "cmd_events_info")
    s = ev.add_parser("count", help="net counts (ON - OFF) per window in pixel kernels")
    s.add_argument("file", help="event file")
    s.add_argument("--kernel", nargs=4, type=nonneg, action="append", metavar=("X0", "Y0", "W", "H"),
                   help="a pixel box: corner X0 Y0, width W, height H (repeat for several)")
    s.add_argument("--window-us", type=_int_at_least(1), required=True, help="window length [us]")
    s.add_argument("--t0-us", type=int, default=None, help="window origin [us] (default: first event)")
    s.add_argument("--method", choices=("fused", "compiled", "numpy"), default="fused",
                   help="counting kernel (default fused: decode and count in one pass)")
    g = s.add_mutually_exclusive_group()
    g.add_argument("--json", action="store_true", help=_JSON_HELP)
    g.add_argument("--csv", metavar="OUT", help="write the counts as CSV to OUT")
    _handler(s, "events", "cmd_events_count")

    s = sub.add_parser("run", help="the runtime: events in, duty commands out (generated controller)")
    _common(s, switch=True)
    s.add_argument("--source", required=True, help="event file, udp://HOST:PORT, evk4 or metavision")
    s.add_argument("--actuator", default="null", help="udp://HOST:PORT, serial:DEV, qcar, sim or null")
    s.add_argument("--realtime", action="store_true", help="pace a replay to the recording's time")
    s.add_argument("--spin-us", type=_float(nonnegative=True), default=500.0,
                   help="pacing spins this long before each read instead of sleeping (0: sleep only)")
    s.add_argument("--median", type=_int_at_least(1), default=None,
                   help="median filter length in windows (odd; default: [control] median of the setup, 3)")
    s.add_argument("--log", metavar="FILE.csv", help="per-window log")
    s.add_argument("--json", action="store_true", help=_JSON_HELP)
    _handler(s, "runtime", "cmd_run")

    s = sub.add_parser("calibrate", help="identify alpha_q, alpha_l from a recording with ground truth")
    _common(s)
    s.add_argument("--events", required=True, help="event recording")
    s.add_argument("--truth", required=True, help="CSV with a header and columns t_us, x_m")
    s.add_argument("--median", type=_int_at_least(1), default=5, help="median filter length in windows (odd)")
    s.add_argument("--out", metavar="SETUP.toml", help="write the setup with the constants")
    s.add_argument("--error-bound", action="store_true",
                   help="with --out: also write the largest per-window estimation errors measured as "
                        "[iss] eps_q, eps_l (the error bound of certify's radii)")
    s.add_argument("--json", action="store_true", help=_JSON_HELP)
    _handler(s, "runtime", "cmd_calibrate")

    s = sub.add_parser("sim-in-the-loop", help="simulator as a camera process on loopback + the runtime")
    _common(s, switch=True)
    s.add_argument("--duration", type=pos, default=20.0, help="real time the camera process runs [s]")
    s.add_argument("--cut-after", type=pos, default=None, help="cut the event stream after S seconds")
    s.add_argument("--log", metavar="FILE.csv", help="the runtime's per-window log")
    s.add_argument("--json", action="store_true", help=_JSON_HELP)
    _handler(s, "runtime", "cmd_sil")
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


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text or type(exc).__name__


def _error(message: str) -> None:
    print(f"{PROG}: error: {message}", file=sys.stderr)


def _debug() -> bool:
    return os.environ.get(DEBUG_ENV, "") not in ("", "0")


#: Degree of P(t) of ``certify --model paper`` when --degree is not given.
DEFAULT_PAPER_DEGREE = 4


def _dispatch(args: argparse.Namespace) -> int:
    module, func = args.handler
    if (module, func) == ("certify", "cmd_certify"):
        if args.model in ("plant", "sampled"):
            if args.degree is not None:
                raise ConfigError(f"--degree is the paper model's (the degree of P(t)); --model {args.model} "
                                  "certifies a lifted discrete system: drop --degree or add --model paper")
            module, func = "loops", "cmd_certify_loop"  # without the SDP stack: a faster start
        if args.plot and args.model != "sampled":
            raise ConfigError(f"--plot draws the rate against the window grid's phase, the sampled model's; "
                              f"--model {args.model} has no window grid: use --model sampled")
        if args.model in ("paper", "all") and args.degree is None:
            args.degree = DEFAULT_PAPER_DEGREE
    handler = getattr(importlib.import_module(f"{__package__}.{module}"), func)
    return int(handler(args) or 0)


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``ebvs-cert`` with ``argv`` (default ``sys.argv[1:]``); return the exit code.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments after the program name.

    Returns
    -------
    int
        0 success, 1 ran but not certified / infeasible, 2 bad input or usage, 3 internal
        error; errors are printed as one line on stderr, never as a traceback (unless the
        environment variable ``EBVS_DEBUG`` is set).
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        args = build_parser().parse_args(_join_expression_values(argv))
    except _UsageError as exc:
        _error(str(exc))
        return EXIT_USAGE
    except SystemExit as exc:  # --help, --version
        return exc.code if isinstance(exc.code, int) else EXIT_OK
    try:
        return _dispatch(args)
    except BrokenPipeError:  # output piped into head & co.
        sys.stderr.close()
        return EXIT_OK
    except (EbvsError, ValueError, OSError, LookupError, TypeError, ArithmeticError) as exc:
        # the project's errors say what failed and what to try; the built-in ones come from
        # input the commands did not foresee (a bad file, a value numpy refuses)
        if _debug():
            traceback.print_exc()
        if isinstance(exc, OSError) and exc.filename is not None:
            _error(f"{exc.strerror or _one_line(exc)}: {exc.filename}")
        elif isinstance(exc, EbvsError):
            _error(_one_line(exc))
        else:
            _error(f"{type(exc).__name__}: {_one_line(exc)}")
        return EXIT_USAGE
    except KeyboardInterrupt:
        _error("interrupted")
        return 130
    except MemoryError:
        _error("out of memory: try a smaller problem (e.g. a lower --degree or --n)")
        return EXIT_USAGE
    except Exception as exc:  # noqa: BLE001 - the last line of defence: one line, never a traceback
        if _debug():
            traceback.print_exc()
        _error(f"internal error ({type(exc).__name__}: {_one_line(exc)}); please report it, and rerun "
               f"with {DEBUG_ENV}=1 to see the traceback")
        return EXIT_INTERNAL


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
