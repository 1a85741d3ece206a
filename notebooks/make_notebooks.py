"""Build the tutorial notebooks from their plain-text sources and execute them.

Usage (needs the ``notebooks`` extra: ``pip install -e '.[notebooks]'``)::

    python notebooks/make_notebooks.py                 # all six
    python notebooks/make_notebooks.py 03 05_generated_c   # some: a name, its number or a prefix

Each tutorial is kept as ``notebooks/src/NN_name.py`` in the "percent" format: a line
``# %% [markdown]`` starts a markdown cell whose lines are comments (``# `` is stripped), a line
``# %%`` starts a code cell. :func:`parse_percent` reads that format (no jupytext needed); the
test suite (``tests/test_notebooks.py``) uses it too, to check that each ``.ipynb`` holds exactly
the code of its source.

The notebook is executed by nbclient in a fresh kernel whose working directory is a temporary
folder (files a tutorial writes do not land in the repository), in full mode
(``EBVS_TUTORIAL_QUICK`` unset); the executed notebook, outputs included, is written next to
this script. A cell that fails stops the build of that notebook, leaves its old ``.ipynb``
untouched and makes this script exit with status 1.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
SRC = HERE / "src"
#: The marker lines of the percent format.
MARKDOWN = "# %% [markdown]"
CODE = "# %%"
#: Seconds a single cell may take in full mode before the build gives up.
CELL_TIMEOUT = 1200


def sources() -> list[Path]:
    """The tutorial sources, in order (``notebooks/src/NN_*.py``)."""
    return sorted(SRC.glob("[0-9][0-9]_*.py"))


def _markdown_line(line: str) -> str:
    if line.startswith("# "):
        return line[2:]
    if line.rstrip() in ("#", ""):
        return ""
    raise ValueError(f"a markdown cell's lines must be comments ('# text' or '#'), got {line!r}")


def parse_percent(text: str) -> list[tuple[str, str]]:
    """The cells of a percent-format source, as (``markdown`` | ``code``, source) pairs.

    Leading and trailing blank lines of a cell are dropped; lines before the first marker
    must be blank.

    Parameters
    ----------
    text : str
        The source file's text.

    Returns
    -------
    list of tuple of str
        The cells in order.

    Raises
    ------
    ValueError
        If text precedes the first marker, a markdown line is not a comment or a cell is empty.
    """
    cells: list[tuple[str, list[str]]] = []
    for n, line in enumerate(text.splitlines(), 1):
        stripped = line.rstrip()
        if stripped == MARKDOWN:
            cells.append(("markdown", []))
        elif stripped == CODE:
            cells.append(("code", []))
        elif not cells:
            if stripped:
                raise ValueError(f"line {n}: text before the first '# %%' marker")
        elif cells[-1][0] == "markdown":
            try:
                cells[-1][1].append(_markdown_line(line))
            except ValueError as exc:
                raise ValueError(f"line {n}: {exc}") from None
        else:
            cells[-1][1].append(line)
    out = []
    for kind, lines in cells:
        while lines and not lines[0].strip():
            lines.pop(0)
        while lines and not lines[-1].strip():
            lines.pop()
        if not lines:
            raise ValueError(f"an empty {kind} cell (cell {len(out) + 1})")
        out.append((kind, "\n".join(lines)))
    return out


def build(src: Path):
    """The (unexecuted) notebook of one source.

    Parameters
    ----------
    src : Path
        A percent-format source.

    Returns
    -------
    nbformat.NotebookNode
    """
    import nbformat as nbf

    nb = nbf.v4.new_notebook()
    nb.cells = [nbf.v4.new_markdown_cell(s) if kind == "markdown" else nbf.v4.new_code_cell(s)
                for kind, s in parse_percent(src.read_text())]
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nb.metadata["language_info"] = {"name": "python"}
    nb.metadata["ebvs_cert"] = {"source": f"notebooks/src/{src.name}"}
    return nb


def execute(src: Path, out_dir: Path = HERE, quick: bool = False) -> Path:
    """Build, execute (in a temporary working directory) and write one tutorial.

    Parameters
    ----------
    src : Path
        A percent-format source.
    out_dir : Path
        Where the ``.ipynb`` goes.
    quick : bool
        Execute in the test suite's quick mode (``EBVS_TUTORIAL_QUICK=1``).

    Returns
    -------
    Path
        The notebook written.
    """
    import nbformat as nbf
    from nbclient import NotebookClient

    nb = build(src)
    env = dict(os.environ)
    env.pop("EBVS_TUTORIAL_QUICK", None)
    if quick:
        env["EBVS_TUTORIAL_QUICK"] = "1"
    env.setdefault("MPLBACKEND", "module://matplotlib_inline.backend_inline")
    with tempfile.TemporaryDirectory(prefix="ebvs_tutorial_") as cwd:
        client = NotebookClient(nb, timeout=CELL_TIMEOUT, kernel_name="python3", record_timing=False,
                                resources={"metadata": {"path": cwd}})
        old = dict(os.environ)
        os.environ.clear()
        os.environ.update(env)  # the kernel inherits this process's environment
        try:
            client.execute()
        finally:
            os.environ.clear()
            os.environ.update(old)
    path = out_dir / (src.stem + ".ipynb")
    nbf.write(nb, str(path))
    return path


def select(names: list[str]) -> list[Path]:
    """The sources named (by stem, number or prefix); all without names.

    Parameters
    ----------
    names : list of str
        Names such as ``03``, ``03_the_loop_that_runs`` or ``03_the_loop_that_runs.ipynb``.

    Returns
    -------
    list of Path

    Raises
    ------
    SystemExit
        If a name matches no source, or several.
    """
    all_src = sources()
    if not names:
        return all_src
    chosen = []
    for name in names:
        stem = Path(name).name.removesuffix(".ipynb").removesuffix(".py")
        hits = [p for p in all_src if p.stem == stem] or [p for p in all_src if p.stem.startswith(stem)]
        if len(hits) != 1:
            raise SystemExit(f"make_notebooks: {name!r} matches {len(hits)} tutorials of "
                             f"{[p.stem for p in all_src]}")
        chosen.append(hits[0])
    return chosen


def main(argv: list[str] | None = None) -> int:
    """Rebuild the tutorials named on the command line (all by default).

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments.

    Returns
    -------
    int
        0 when every notebook executed, 1 otherwise.
    """
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("names", nargs="*", help="tutorials to rebuild (default: all)")
    ap.add_argument("--quick", action="store_true", help="execute in quick mode (EBVS_TUTORIAL_QUICK=1); "
                                                         "the committed notebooks are executed in full mode")
    ap.add_argument("--out", type=Path, default=HERE, help="output folder (default: notebooks/)")
    args = ap.parse_args(argv)
    from nbclient.exceptions import CellExecutionError

    failed = []
    for src in select(args.names):
        t0 = time.perf_counter()
        try:
            path = execute(src, args.out, quick=args.quick)
        except CellExecutionError as exc:
            failed.append(src.stem)
            print(f"FAILED {src.stem}: {exc.ename}: {exc.evalue} (the old notebook is kept)", file=sys.stderr)
            continue
        print(f"wrote {path} ({time.perf_counter() - t0:.1f} s)")
    if failed:
        print(f"make_notebooks: {len(failed)} tutorial(s) failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
