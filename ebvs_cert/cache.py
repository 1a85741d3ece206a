"""The on-disk cache: compiled controllers and kernels, and small computed results.

The folder is :func:`cache_dir` (``$EBVS_CERT_CACHE`` or ``~/.cache/ebvs_cert``). Besides the
builds of :mod:`~ebvs_cert.ckernels` (the generated law's, the package's C kernels) it keeps small results as JSON (the open-loop calibration of
the estimator constants, Theorem 1's constants of a setup, the compiled law of a setup, the
code lambdify wrote for a profile), keyed by a SHA-256 of everything they depend on: the inputs
given, the versions of numpy, sympy and CasADi, and the source of the package (a change of code
is a new key). A file that cannot be read is recomputed; ``EBVS_CERT_NO_RESULT_CACHE=1`` turns
the result cache off. Like numba's cache beside the package, the folder holds code that is run
(compiled laws and the package's kernels, a profile's numpy code): trust it as much as the installation, and do not share
it with users who may write into it.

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
from importlib import metadata
from pathlib import Path
from typing import Any

__all__ = ["cache_dir", "cache_path", "cached_result", "code_hash", "source_files", "stored_result"]

#: The package's top-level modules and these subpackages make the source a result depends on.
SOURCES = ("sim", "model", "setup", "events")
#: The libraries whose version a result depends on (read from their metadata, not imported).
LIBRARIES = ("numpy", "sympy", "casadi")


def cache_path() -> Path:
    """The cache folder's path, $EBVS_CERT_CACHE, else ~/.cache/ebvs_cert (not created).

    Returns
    -------
    Path
    """
    return Path(os.environ.get("EBVS_CERT_CACHE", Path.home() / ".cache" / "ebvs_cert"))


def cache_dir() -> Path:
    """Build cache: $EBVS_CERT_CACHE, else ~/.cache/ebvs_cert.

    Returns
    -------
    Path
        The folder (created if missing).
    """
    d = cache_path()
    d.mkdir(parents=True, exist_ok=True)
    return d


def _version(name: str) -> str:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "absent"


@lru_cache(maxsize=1)
def code_hash() -> str:
    """SHA-256 of :func:`source_files` and of the :data:`LIBRARIES`' versions.

    Returns
    -------
    str
    """
    root = Path(__file__).resolve().parent
    h = hashlib.sha256(" ".join(f"{lib}={_version(lib)}" for lib in LIBRARIES).encode())
    for path in source_files():
        h.update(str(path.relative_to(root)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def source_files() -> list[Path]:
    """The files :func:`code_hash` reads: the top-level modules, and the Python and C sources of
    :data:`SOURCES` (the simulator's C kernels make the calibrations it stores).

    Returns
    -------
    list of Path
    """
    root = Path(__file__).resolve().parent
    return [*sorted(root.glob("*.py")),
            *(p for sub in SOURCES for pattern in ("*.py", "*.c") for p in sorted((root / sub).glob(pattern)))]


def _result_path(kind: str, key: Any, root: str | os.PathLike | None) -> Path | None:
    """Where :func:`cached_result` keeps the result of ``kind`` and ``key`` for this code (None: no folder)."""
    text = json.dumps({"kind": kind, "key": key, "code": code_hash()}, sort_keys=True, default=repr)
    try:
        base = Path(root) if root is not None else cache_dir() / "results"
    except OSError:
        return None
    return base / kind / f"{hashlib.sha256(text.encode()).hexdigest()}.json"


def stored_result(kind: str, key: Any, root: str | os.PathLike | None = None) -> Any:
    """The result :func:`cached_result` stored for ``kind``, ``key`` and this code, or None; nothing
    is computed.

    Parameters
    ----------
    kind : str
        The folder of results of one kind.
    key : object
        What the result depends on.
    root : path, optional
        The cache's folder (default: ``cache_dir() / "results"``).

    Returns
    -------
    object or None
    """
    if os.environ.get("EBVS_CERT_NO_RESULT_CACHE") == "1":
        return None
    path = _result_path(kind, key, root)
    try:
        return None if path is None else json.loads(path.read_text())["result"]
    except (OSError, ValueError, KeyError, TypeError):
        return None


def cached_result(kind: str, key: Any, compute: Callable[[], Any], root: str | os.PathLike | None = None,
                  valid: Callable[[Any], bool] | None = None) -> Any:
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
    valid : callable, optional
        Whether a stored result has the shape ``compute`` gives; one that has not is
        recomputed and stored again, like a file that cannot be read.

    Returns
    -------
    object
        The result (as JSON reads it back: lists for tuples). Where the cache's folder cannot
        be made or written, the result is computed and returned all the same.
    """
    if os.environ.get("EBVS_CERT_NO_RESULT_CACHE") == "1":
        return compute()
    path = _result_path(kind, key, root)
    if path is None:  # no cache folder to be had (a read-only home, a file in the way): no cache
        return compute()
    try:
        stored = json.loads(path.read_text())["result"]
        if valid is None or valid(stored):
            return stored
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
