"""What every command shares: JSON and table printing, output-path checks, warnings, progress.

A command module's ``cmd_*`` function takes the parsed arguments and returns the exit
code: 0 success, 1 ran but not certified / infeasible (:func:`not_certified` prints the
reason), 2 bad input (raise an :class:`~ebvs_cert.exceptions.EbvsError`, or a built-in
``ValueError`` / ``OSError``; :func:`ebvs_cert.cli.main.main` prints it as one line).
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import os
import sys
import threading
import time
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import ConfigError

__all__ = ["PROG", "jsonable", "print_json", "print_table", "report", "warn", "print_warnings",
           "not_certified", "check_output_file", "check_figure_path", "check_output_dir",
           "progress"]

#: The program's name, the prefix of every message on stderr.
PROG = "ebvs-cert"

#: Seconds between two progress lines of :func:`progress`.
PROGRESS_EVERY = 5.0


def jsonable(obj: Any) -> Any:
    """``obj`` with numpy and sympy values turned into JSON types (non-finite floats: None).

    Parameters
    ----------
    obj : object
        A nest of dicts, lists, tuples, numbers, arrays and sympy expressions.

    Returns
    -------
    object
        The same nest, made of dict, list, float, int, bool, str and None.

    Examples
    --------
    >>> jsonable({"a": np.float64(1.5), "b": [np.int64(2), float("inf")]})
    {'a': 1.5, 'b': [2, None]}
    """
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        if _plain_ints(obj):  # counts per window: already JSON, skip the walk
            return obj if isinstance(obj, list) else list(obj)
        return [jsonable(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind in "iub":
            return obj.tolist()
        return jsonable(obj.tolist())
    sp = sys.modules.get("sympy")  # no sympy object can exist unless sympy was imported
    if sp is not None and isinstance(obj, sp.Basic):
        return str(obj)
    if isinstance(obj, Path):
        return str(obj)
    return obj


#: Lists longer than this are printed on one line (the C encoder; indenting them element by
#: element goes through Python's encoder, 20x slower on a long recording's counts).
COMPACT_LIST = 16


def _plain_ints(seq: Any) -> bool:
    """True for a list of ints or of lists of ints (window counts)."""
    if not seq:
        return False
    first = seq[0]
    if type(first) is int:
        return all(type(v) is int for v in seq)
    if type(first) is list and first and type(first[0]) is int:
        return all(type(r) is list and all(type(v) is int for v in r) for r in seq)
    return False


def _dumps(obj: Any, level: int) -> str:
    pad, inner = "  " * level, "  " * (level + 1)
    if isinstance(obj, dict) and obj:
        items = [f"{inner}{json.dumps(k)}: {_dumps(v, level + 1)}" for k, v in obj.items()]
        return "{\n" + ",\n".join(items) + "\n" + pad + "}"
    if isinstance(obj, list) and obj and len(obj) <= COMPACT_LIST and any(isinstance(v, (dict, list)) for v in obj):
        return "[\n" + ",\n".join(inner + _dumps(v, level + 1) for v in obj) + "\n" + pad + "]"
    return json.dumps(obj, separators=(", ", ": "))


def print_json(obj: Any) -> None:
    """Print ``obj`` as indented JSON on stdout (long lists on one line).

    Parameters
    ----------
    obj : object
        Anything :func:`jsonable` accepts.
    """
    with paused_gc():
        print(_dumps(jsonable(obj), 0))


@contextmanager
def paused_gc() -> Iterator[None]:
    """Pause the cyclic garbage collector while a block builds many small objects (lists of
    window counts: no cycles, and each collection pass only costs time).

    Yields
    ------
    None
    """
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def print_table(title: str, rows: dict[str, Any], indent: int = 0) -> None:
    """Print ``rows`` as an aligned two-column table (nested dicts indented).

    Parameters
    ----------
    title : str
        Heading line (empty: none).
    rows : dict
        Name -> value; floats are printed with 6 significant digits.
    indent : int
        Spaces before the heading.
    """
    if title:
        print(" " * indent + title)
    width = max((len(k) for k in rows), default=0)
    for k, v in rows.items():
        if isinstance(v, dict):
            print_table(f"{k}:", v, indent + 2)
            continue
        if isinstance(v, float):
            v = f"{v:.6g}"
        print(" " * (indent + 2) + f"{k:<{width}}  {v}")


def report(args: argparse.Namespace, title: str, out: dict[str, Any]) -> None:
    """``out`` as JSON with ``--json``, else as a table; its ``warnings`` go to stderr.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments (``args.json`` selects the format).
    title : str
        The table's heading.
    out : dict
        What to print.
    """
    print_warnings(out.get("warnings") or ())
    if args.json:
        print_json(out)
    else:
        print_table(title, out)


def warn(message: str) -> None:
    """Print ``warning: message`` on stderr.

    Parameters
    ----------
    message : str
        The warning, one line.
    """
    print(f"warning: {message}", file=sys.stderr)


def print_warnings(warnings: Iterable[str]) -> None:
    """Print each entry of a result's ``warnings`` with :func:`warn`.

    Parameters
    ----------
    warnings : iterable of str
        E.g. ``CountResult.warnings`` (truncated file, trailing bytes, corrupt words).
    """
    for w in warnings:
        warn(str(w))


def not_certified(reason: str) -> int:
    """Print why a run did not certify (or was infeasible) on stderr; the exit code 1.

    Parameters
    ----------
    reason : str
        The result's status text.

    Returns
    -------
    int
        1, the exit code of "ran, not certified / infeasible".
    """
    text = " ".join(reason.split())
    if not text.lower().startswith("not certified"):
        text = f"not certified: {text}"
    print(f"{PROG}: {text}", file=sys.stderr)
    return 1


def check_output_file(path: str | os.PathLike[str], option: str) -> Path:
    """Refuse an output file that cannot be written, before any long work starts.

    Parameters
    ----------
    path : str or PathLike
        The file a command will write.
    option : str
        The option that named it (for the message), e.g. ``"--plot"``.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ConfigError
        If its folder does not exist or is not writable, or ``path`` is a folder.
    """
    p = Path(path)
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise ConfigError(f"{option} {p}: the folder {parent} does not exist; create it first")
    if p.is_dir():
        raise ConfigError(f"{option} {p} is a folder; give a file name")
    if not os.access(parent, os.W_OK) or (p.exists() and not os.access(p, os.W_OK)):
        raise ConfigError(f"{option} {p}: not writable")
    return p


def check_figure_path(path: str | os.PathLike[str], option: str) -> Path:
    """The file a figure will be written to: checked, ``.png`` added when there is no extension.

    Parameters
    ----------
    path : str or PathLike
        What the user gave.
    option : str
        The option that named it, e.g. ``"--out"``.

    Returns
    -------
    Path
        The file that will be written (``FILE`` becomes ``FILE.png``, as matplotlib does).

    Raises
    ------
    ConfigError
        If ``path`` is a folder, its folder is missing or not writable, or matplotlib cannot
        write that format.
    """
    from matplotlib.backend_bases import FigureCanvasBase

    p = Path(path)
    if p.is_dir():
        raise ConfigError(f"{option} {p} is a folder; give a file name, e.g. {p / 'figure.png'}")
    if not p.suffix:
        p = p.with_name(p.name + ".png")
    formats = FigureCanvasBase.get_supported_filetypes()
    if p.suffix[1:].lower() not in formats:
        raise ConfigError(f"{option} {p}: cannot write {p.suffix!r} figures; use one of "
                          + ", ".join("." + f for f in sorted(formats)))
    return check_output_file(p, option)


def check_output_dir(path: str | os.PathLike[str], option: str) -> Path:
    """Create an output folder (and its parents) up front, refusing a file in the way.

    Parameters
    ----------
    path : str or PathLike
        The folder.
    option : str
        The option that named it, e.g. ``"--out"``.

    Returns
    -------
    Path
        The folder, which exists afterwards.

    Raises
    ------
    ConfigError
        If it cannot be created or written.
    """
    p = Path(path)
    try:
        p.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError) as exc:
        raise ConfigError(f"{option} {p}: a file is in the way of the folder") from exc
    except OSError as exc:
        raise ConfigError(f"{option} {p}: cannot create the folder ({exc.strerror})") from exc
    if not os.access(p, os.W_OK):
        raise ConfigError(f"{option} {p}: folder not writable")
    return p


@contextmanager
def progress(label: str, enabled: bool = True, every: float = PROGRESS_EVERY) -> Iterator[None]:
    """A line on stderr when a step starts, then one every ``every`` seconds until it ends.

    For library calls that run for seconds to minutes and report nothing themselves.

    Parameters
    ----------
    label : str
        What runs, e.g. ``"certify: Floquet, SDP of degree 4, ISS radii"``.
    enabled : bool
        False prints nothing (``--json`` runs).
    every : float
        Seconds between the lines.

    Yields
    ------
    None
        Inside the block the step runs.
    """
    if not enabled:
        yield
        return
    t0 = time.perf_counter()
    done = threading.Event()

    def beat() -> None:
        while not done.wait(every):
            print(f"{PROG}: {label}: {time.perf_counter() - t0:.0f} s ...", file=sys.stderr, flush=True)

    print(f"{PROG}: {label} ...", file=sys.stderr, flush=True)
    th = threading.Thread(target=beat, daemon=True)
    th.start()
    try:
        yield
    finally:
        done.set()
        th.join()
    if time.perf_counter() - t0 >= every:
        print(f"{PROG}: {label}: done in {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
