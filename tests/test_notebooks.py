"""The tutorials: six executed notebooks, each the image of its plain-text source, each run here.

``test_notebook_runs`` executes every code cell of a committed notebook in order, in a fresh
namespace, with a temporary working directory and ``EBVS_TUTORIAL_QUICK=1`` (the tutorials
shorten their long steps in that mode and say so): a cell that raises fails the test. The other
tests check the committed files: the six are there, each holds exactly the cells of its source
in ``notebooks/src`` (rebuild with ``python notebooks/make_notebooks.py``), each was executed,
shows at least one figure and holds no error output.
"""

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NB_DIR = ROOT / "notebooks"
NOTEBOOKS = sorted(NB_DIR.glob("*.ipynb"))
#: The six tutorials of the README, in order.
TUTORIALS = (
    "01_certify_the_paper_orbit",
    "02_your_own_pattern",
    "03_the_loop_that_runs",
    "04_design_under_limits",
    "05_generated_c",
    "06_real_recordings",
)


def _make_notebooks():
    spec = importlib.util.spec_from_file_location("make_notebooks", NB_DIR / "make_notebooks.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _cells(path):
    return json.loads(path.read_text())["cells"]


def _source(cell):
    src = cell["source"]
    return "".join(src) if isinstance(src, list) else src


def test_there_are_tutorials():
    assert tuple(p.stem for p in NOTEBOOKS) == TUTORIALS
    assert tuple(p.stem for p in _make_notebooks().sources()) == TUTORIALS


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_is_its_source(path):
    """Same cells, same order, same text as notebooks/src/<name>.py (the notebook is generated)."""
    mk = _make_notebooks()
    want = mk.parse_percent((mk.SRC / f"{path.stem}.py").read_text())
    have = [(c["cell_type"], _source(c)) for c in _cells(path)]
    assert have == want, f"{path.name} is stale: run python notebooks/make_notebooks.py {path.stem}"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_committed_notebook_is_executed(path):
    cells = _cells(path)
    code = [c for c in cells if c["cell_type"] == "code"]
    assert code, "a tutorial without code"
    assert all(c.get("execution_count") for c in code), "every code cell executed, in order"
    outputs = [o for c in code for o in c.get("outputs", [])]
    assert not [o for o in outputs if o["output_type"] == "error"], "an error output"
    assert not [o for o in outputs if o.get("name") == "stderr" and "Traceback" in "".join(o.get("text", ""))]
    assert any("image/png" in o.get("data", {}) for o in outputs), "a tutorial without a figure"
    assert cells[0]["cell_type"] == "markdown" and _source(cells[0]).startswith("# ")


def test_percent_parser():
    mk = _make_notebooks()
    text = "\n# %% [markdown]\n# # Title\n#\n# text\n\n# %%\nx = 1\n\n\ny = 2\n# %%\nprint(x)\n"
    assert mk.parse_percent(text) == [("markdown", "# Title\n\ntext"), ("code", "x = 1\n\n\ny = 2"),
                                      ("code", "print(x)")]
    for bad in ("x = 1\n# %%\ny = 2\n", "# %% [markdown]\nnot a comment\n", "# %%\n\n# %%\nx = 1\n"):
        with pytest.raises(ValueError):
            mk.parse_percent(bad)


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs(path, monkeypatch, tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("EBVS_TUTORIAL_QUICK", "1")
    code = [_source(c) for c in _cells(path) if c["cell_type"] == "code"]
    ns: dict = {"__name__": "__main__"}
    try:
        for i, src in enumerate(code):
            exec(compile(src, f"{path.name}, code cell {i + 1}", "exec"), ns)  # noqa: S102 - our own tutorial code
    finally:
        plt.close("all")
