"""Setups from TOML files or nested dicts, and back to TOML.

Examples
--------
>>> s = load_setup({"control": {"K": 2.0}})
>>> s.control.K
2.0
>>> "K = 2.0" in setup_to_toml(s)
True
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..exceptions import ConfigError
from .parameters import Setup
from .presets import paper_setup

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["load_setup", "setup_from_dict", "setup_to_toml", "write_setup"]


def setup_from_dict(data: Mapping[str, Any], base: Setup | None = None) -> Setup:
    """Override fields of ``base`` (default: the paper's setup) from nested mappings.

    Parameters
    ----------
    data : mapping
        ``{section: {field: value}}``, as a TOML file holds it.
    base : Setup, optional
        The setup to start from; the paper's by default.

    Returns
    -------
    Setup

    Raises
    ------
    ConfigError
        If a section or field is unknown or a value is invalid.
    """
    if not isinstance(data, Mapping):
        raise ConfigError(f"a setup must be a mapping of sections, got {type(data).__name__}")
    return (base or paper_setup()).replace(**data)


def load_setup(source: str | Path | Mapping[str, Any] | None = None) -> Setup:
    """The paper's setup, with any field overridden by a TOML file or a nested dict.

    Parameters
    ----------
    source : str, Path or mapping, optional
        Path of a TOML file, or ``{section: {field: value}}``; None gives the paper's setup.

    Returns
    -------
    Setup

    Raises
    ------
    ConfigError
        If the file is missing, is not valid TOML or names an unknown field.

    Examples
    --------
    >>> load_setup({"orbit": {"a": 0.12}}).orbit.a
    0.12
    """
    if source is None:
        return paper_setup()
    if isinstance(source, Mapping):
        return setup_from_dict(source)
    p = Path(source)
    if not p.is_file():
        raise ConfigError(f"configuration file {str(p)!r} does not exist")
    try:
        data = tomllib.loads(p.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{p}: not valid TOML: {exc}") from exc
    return setup_from_dict(data)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, Mapping):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise ConfigError(f"cannot write {v!r} to TOML")


def setup_to_toml(setup: Setup, sections: Any = None, only_changed: bool = False) -> str:
    """The setup as TOML text that :func:`load_setup` reads back to an equal setup.

    Parameters
    ----------
    setup : Setup
        The setup to write.
    sections : iterable of str, optional
        Only these sections (all by default).
    only_changed : bool
        Write only the fields that differ from the paper's setup.

    Returns
    -------
    str
        TOML text; fields that are None (no value) are left out, as TOML has no null.
    """
    base = paper_setup().to_dict() if only_changed else {}
    out = []
    for name, fields in setup.to_dict().items():
        if sections is not None and name not in sections:
            continue
        lines = [f"{k} = {_toml_value(v)}" for k, v in fields.items()
                 if v is not None and (not only_changed or base[name].get(k) != v)]
        if lines:
            out.append(f"[{name}]\n" + "\n".join(lines) + "\n")
    return "\n".join(out)


def write_setup(path: str | Path, setup: Setup, **kw: Any) -> Path:
    """Write :func:`setup_to_toml` of ``setup`` to ``path``.

    Parameters
    ----------
    path : str or Path
        Output file; its folder must exist.
    setup : Setup
        The setup to write.
    **kw
        Passed on to :func:`setup_to_toml`.

    Returns
    -------
    Path
        The file written.
    """
    p = Path(path)
    p.write_text(setup_to_toml(setup, **kw))
    return p
