"""The package's architecture, checked: imports flow one way, modules fit in one sitting.

The import graph is read from the source (every ``import`` statement, at any depth), so
a lazy import inside a function counts like one at the top.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "ebvs_cert"
MAX_LINES = 600

#: The layers, lowest first: a module may import from its own layer's package or from a
#: lower layer, never from a higher one.
LAYERS = {
    "exceptions": 0,
    "lazy": 0,
    "executor": 0,
    "cache": 0,
    "ckernels": 0,
    "setup": 1,
    "model": 2,
    "certify": 3,
    "events": 3,
    "design": 6,
    "codegen": 4,
    "sim": 5,
    "runtime": 6,
    "paper": 7,
    "cli": 8,
}


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(PKG.rglob("*.py")):
        parts = path.relative_to(PKG.parent).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def _resolve(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    base = module.split(".")
    if not is_package:
        base = base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _imports(module: str) -> list[tuple[str, list[str], int]]:
    """(imported module, names, line) for every import of ``module`` inside the package."""
    path = MODULES[module]
    tree = ast.parse(path.read_text())
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            target = _resolve(module, path.name == "__init__.py", node)
            if target.split(".")[0] == "ebvs_cert":
                names = [a.name for a in node.names]
                # "from . import x" imports the submodule x
                full = [f"{target}.{n}" for n in names if f"{target}.{n}" in MODULES]
                out.append((target, names, node.lineno))
                out.extend((f, [], node.lineno) for f in full)
        elif isinstance(node, ast.Import):
            out.extend((a.name, [], node.lineno) for a in node.names if a.name.split(".")[0] == "ebvs_cert")
    return out


def _layer(module: str) -> int | None:
    parts = module.split(".")
    return LAYERS.get(parts[1]) if len(parts) > 1 else None


def _owner(target: str) -> str:
    """The module that defines what ``target`` names (a package resolves to its __init__)."""
    while target and target not in MODULES:
        target = target.rsplit(".", 1)[0] if "." in target else ""
    return target


def test_at_least_four_subpackages():
    subs = [p for p in PKG.iterdir() if p.is_dir() and (p / "__init__.py").is_file()]
    assert len(subs) >= 4, subs


@pytest.mark.parametrize("module", list(MODULES))
def test_module_fits_in_one_sitting(module):
    n = len(MODULES[module].read_text().splitlines())
    assert n <= MAX_LINES, f"{module} has {n} lines (limit {MAX_LINES}): split it by concept"


def test_imports_flow_one_way():
    bad = []
    for module in MODULES:
        lo = _layer(module)
        if lo is None:  # the facade may import anything
            continue
        for target, _, line in _imports(module):
            hi = _layer(target)
            if hi is not None and hi > lo:
                bad.append(f"{module}:{line} imports {target} (layer {hi} above {lo})")
    assert not bad, "\n".join(bad)


def test_no_import_cycle():
    graph = {m: {_owner(t) for t, _, _ in _imports(m)} - {m, ""} for m in MODULES if m != "ebvs_cert"}
    # a package's __init__ re-exports its modules: that edge is not a dependency of the modules
    for m in graph:
        if MODULES[m].name == "__init__.py":
            graph[m] = {t for t in graph[m] if not t.startswith(m + ".")}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for t in sorted(graph.get(m, ())):
            if t == "ebvs_cert":
                continue
            if state.get(t) == 1:
                raise AssertionError("import cycle: " + " -> ".join(stack[stack.index(t):] + [t]))
            if t not in state:
                visit(t)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)


def test_no_private_name_crosses_modules():
    bad = []
    for module in MODULES:
        for target, names, line in _imports(module):
            for n in names:
                if n.startswith("_") and not n.startswith("__") and _owner(target) != module:
                    bad.append(f"{module}:{line} imports {n} from {target}")
    assert not bad, "\n".join(bad)


#: Modules allowed to import package modules inside functions: the CLI loads one command's
#: module when that command runs, so ``ebvs-cert --version`` does not pay for cvxpy or numba.
LAZY_ALLOWED = {"ebvs_cert.cli.main"}


def test_package_imports_sit_at_the_top():
    bad = []
    for module, path in MODULES.items():
        if module in LAZY_ALLOWED:
            continue
        tree = ast.parse(path.read_text())
        top = {id(n) for n in tree.body}
        top |= {id(n) for s in tree.body if isinstance(s, ast.If) for n in s.body}  # TYPE_CHECKING blocks
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)) and id(node) not in top:
                if isinstance(node, ast.ImportFrom) and (node.level > 0 or (node.module or "").startswith("ebvs_cert")):
                    bad.append(f"{module}:{node.lineno}")
    assert not bad, "imports of package modules inside functions:\n" + "\n".join(bad)
