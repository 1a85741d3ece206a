"""Every public function and class has a numpydoc docstring that matches its signature.

As python-control does: for each name in a module's ``__all__`` that the module defines,
a summary line; a ``Parameters`` section naming every parameter of the signature (and
nothing else); a ``Returns`` (or ``Yields``) section when it returns something. Public
methods of public classes get the same treatment.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re

import pytest

import ebvs_cert

SECTION = re.compile(r"^(\s*)([A-Z][A-Za-z ]+)\n\1-{3,}\s*$", re.M)


def _public_modules() -> list[str]:
    names = ["ebvs_cert"]
    for m in pkgutil.walk_packages(ebvs_cert.__path__, "ebvs_cert."):
        if not any(p.startswith("_") for p in m.name.split(".")):
            names.append(m.name)
    return names


def _sections(doc: str) -> dict[str, str]:
    doc = inspect.cleandoc(doc)
    marks = list(SECTION.finditer(doc))
    out = {}
    for i, m in enumerate(marks):
        end = marks[i + 1].start() if i + 1 < len(marks) else len(doc)
        out[m.group(2).strip()] = doc[m.end():end]
    return out


def _documented_params(text: str) -> set[str]:
    names: set[str] = set()
    for line in text.splitlines():
        if line and not line[0].isspace():
            head = line.split(" : ")[0]
            for n in head.split(","):
                names.add(n.strip().lstrip("*"))
    return names


def _check(obj, where: str, is_method: bool = False) -> list[str]:
    doc = inspect.getdoc(obj) if not is_method else obj.__doc__
    if not doc or not doc.strip():
        return [f"{where}: no docstring"]
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):
        return []
    params = [p for p in sig.parameters.values() if p.name not in ("self", "cls")]
    sec = _sections(doc)
    bad = []
    if params:
        if "Parameters" not in sec:
            bad.append(f"{where}: no Parameters section for {[p.name for p in params]}")
        else:
            documented = _documented_params(sec["Parameters"])
            missing = [p.name for p in params if p.name not in documented]
            extra = documented - {p.name for p in params}
            if missing:
                bad.append(f"{where}: parameters not documented: {missing}")
            if extra:
                bad.append(f"{where}: documented but not in the signature: {sorted(extra)}")
    ret = sig.return_annotation
    returns_something = ret not in (inspect.Signature.empty, None, "None") and not str(ret).endswith("None")
    if returns_something and not ({"Returns", "Yields"} & set(sec)):
        bad.append(f"{where}: returns {ret} but has no Returns section")
    return bad


def _targets():
    for modname in _public_modules():
        mod = importlib.import_module(modname)
        for name in getattr(mod, "__all__", ()):
            obj = getattr(mod, name, None)
            if obj is None or getattr(obj, "__module__", None) != modname:
                continue  # re-exported, checked where it is defined
            if inspect.isfunction(obj) or inspect.isclass(obj):
                yield f"{modname}.{name}", obj


TARGETS = dict(_targets())


@pytest.mark.parametrize("name", sorted(TARGETS))
def test_numpydoc(name):
    obj = TARGETS[name]
    bad: list[str] = []
    if inspect.isclass(obj):
        if not (obj.__doc__ or "").strip():
            bad.append(f"{name}: no class docstring")
        for mname, member in vars(obj).items():
            if mname.startswith("_") or not inspect.isfunction(member):
                continue
            bad += _check(member, f"{name}.{mname}", is_method=True)
    else:
        bad += _check(obj, name)
    assert not bad, "\n".join(bad)


def test_the_facade_names_resolve():
    for name in ebvs_cert.__all__:
        assert getattr(ebvs_cert, name) is not None, name
