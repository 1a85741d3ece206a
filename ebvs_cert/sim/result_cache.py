"""On-disk cache of small computed results (the open-loop calibration of the estimator constants).

A result is stored as JSON under :func:`~ebvs_cert.codegen.cache_dir` (``$EBVS_CERT_CACHE`` or
``~/.cache/ebvs_cert``), keyed by a SHA-256 of everything it depends on: the inputs given, the
numpy version and the source of the modules that compute it (a change of code is a new key).
A file that cannot be read is recomputed; ``EBVS_CERT_NO_RESULT_CACHE=1`` turns the cache off.

Examples
--------
>>> import tempfile
>>> root, calls = tempfile.mkdtemp(), []
>>> f = lambda: calls.append(1) or [1.5, 2.5]
>>> cached_result("demo", {"x": 1}, f, root), cached_result("demo", {"x": 1}, f, root), len(calls)
([1.5, 2.5], [1.5, 2.5], 1)
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from ..codegen import cache_dir

__all__ = ["cached_result", "code_hash"]

#: The packages whose source a cached result depends on (the simulator and what it calls).
SOURCES = ("sim", "model", "setup", "events")


@lru_cache(maxsize=1)
def code_hash() -> str:
    """SHA-256 of the source of :data:`SOURCES` and the numpy version.

    Returns
    -------
    str
    """
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256(np.__version__.encode())
    for sub in SOURCES:
        for path in sorted((root / sub).glob("*.py")):
            h.update(path.name.encode())
            h.update(path.read_bytes())
    return h.hexdigest()


def cached_result(kind: str, key: Any, compute: Callable[[], Any], root: str | os.PathLike | None = None) -> Any:
    """``compute()``, or its stored result for the same ``kind``, ``key`` and code.

    Parameters
    ----------
    kind : str
        A name for the folder of results of one kind.
    key : object
        What the result depends on, JSON-serialisable (``repr`` for the rest).
    compute : callable
        Returns a JSON-serialisable result.
    root : path, optional
        The cache's folder (default: ``cache_dir() / "results"``).

    Returns
    -------
    object
        The result (as JSON reads it back: lists for tuples).
    """
    if os.environ.get("EBVS_CERT_NO_RESULT_CACHE") == "1":
        return compute()
    text = json.dumps({"kind": kind, "key": key, "code": code_hash()}, sort_keys=True, default=repr)
    base = Path(root) if root is not None else cache_dir() / "results"
    path = base / kind / f"{hashlib.sha256(text.encode()).hexdigest()}.json"
    try:
        return json.loads(path.read_text())["result"]
    except (OSError, ValueError, KeyError, TypeError):
        pass
    result = compute()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps({"result": result}))
        tmp.replace(path)  # atomic: a reader sees the whole file or none
    except OSError:
        pass  # a read-only cache: the result is still returned
    return result
