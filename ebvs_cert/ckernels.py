"""C builds: the compiler, cached builds, and the package's own kernels built for this processor.

Two kinds of C are built here: the generated law (8) (:mod:`ebvs_cert.codegen`) and the
package's own kernels, ``sim/kernels.c`` (the camera's window and the plant) and
``certify/kernels.c`` (the sampled loop's period map, its worst-case sums and the discrete
certificate's construction). Every build is
cached in :func:`~ebvs_cert.cache.cache_dir` under a key of its source, the compiler and its
``--version``, the flags, the linked libraries, the machine and whatever else it depends on; a
build is written under a name of its own and renamed when complete, so no process or thread
loads half a file. A cache folder that can only be read serves the builds it holds; where it
cannot be written, new builds go to a temporary folder of the process.

The kernels are built for the machine's own instruction set (``-march=native``, the key
holding :func:`cpu_id`), falling back to a portable build, and without contraction of
products and sums (``-ffp-contract=off``): every operation is rounded as written, whatever the
vector width. They are loaded with ctypes (a call releases the GIL); :func:`address` checks
each array's type, dtype, alignment, contiguity and size before its address is passed. A
damaged build in the cache is built again.
"""

from __future__ import annotations

import atexit
import ctypes
import hashlib
import os
import platform
import shutil
import subprocess
import tempfile
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from .cache import cache_dir, cache_path
from .exceptions import CodegenError

__all__ = ["find_compiler", "compiler_id", "cpu_id", "compile_c", "build_dir", "build_kernels", "load_kernels", "address",
           "PORTABLE_FLAGS", "NATIVE_FLAGS"]

#: The kernels' flags where the machine's own instructions cannot be used: no fused
#: multiply-add, so every result is rounded as written.
PORTABLE_FLAGS = ("-O2", "-shared", "-fPIC", "-ffp-contract=off")
#: The flags tried first: the same, for this processor's instruction set (its vector width).
NATIVE_FLAGS = ("-O2", "-march=native", "-shared", "-fPIC", "-ffp-contract=off")


def find_compiler() -> str:
    """Path of the C compiler ($CC, then cc, gcc, clang).

    Returns
    -------
    str
        The compiler's full path.

    Raises
    ------
    CodegenError
        If none is found.
    """
    for cand in (os.environ.get("CC"), "cc", "gcc", "clang"):
        found = shutil.which(cand) if cand else None
        if found:
            return found
    raise CodegenError(
        "no C compiler found (looked for $CC, cc, gcc, clang); install one "
        "(e.g. 'apt-get install gcc') or set CC"
    )


@lru_cache(maxsize=8)
def compiler_id(compiler: str) -> str:
    """The compiler's own account of itself: the first line of ``compiler --version``.

    Parameters
    ----------
    compiler : str
        Path of the compiler.

    Returns
    -------
    str
        That line, or an empty string where the compiler gives none.
    """
    try:
        proc = subprocess.run([compiler, "--version"], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired):
        return ""
    return (proc.stdout.splitlines() or [""])[0]


@lru_cache(maxsize=1)
def cpu_id() -> str:
    """The processor's identity, for builds that target it (``-march=native``).

    Returns
    -------
    str
        On Linux the vendor, model name and feature flags of ``/proc/cpuinfo``'s first
        processor; elsewhere the platform's machine and processor names.
    """
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as fh:
            keep = []
            for line in fh:
                if not line.strip():
                    break  # the first processor's block only
                if line.split(":")[0].strip() in ("vendor_id", "model name", "flags", "Features", "CPU part"):
                    keep.append(line.strip())
        if keep:
            return "\n".join(keep)
    except OSError:
        pass
    return f"{platform.machine()} {platform.processor()}"


def _build_key(source: bytes, compiler: str, flags: tuple[str, ...], tag: str, libs: tuple[str, ...] = ()) -> str:
    h = hashlib.sha256()
    for part in (source, tag.encode(), compiler.encode(), compiler_id(compiler).encode(), " ".join(flags).encode(),
                 " ".join(libs).encode(), platform.machine().encode()):
        h.update(part)
        h.update(b"\0")
    return h.hexdigest()[:24]


@lru_cache(maxsize=1)
def _fallback_dir() -> Path:
    """A folder of this process's own, for builds where the cache folder cannot be written
    (removed when the process ends)."""
    d = tempfile.mkdtemp(prefix="ebvs_cert_builds_")
    atexit.register(shutil.rmtree, d, True)
    return Path(d)


def build_dir() -> Path:
    """Where builds go: :func:`~ebvs_cert.cache.cache_dir`, or, where that folder cannot be made or
    written, a temporary folder of this process's (the build is then redone by the next process,
    as the result cache computes anyway).

    Returns
    -------
    Path
    """
    try:
        d = cache_dir()
        if os.access(d, os.W_OK | os.X_OK):
            return d
    except OSError:
        pass
    return _fallback_dir()


def _target(src: Path, cc: str, flags: tuple[str, ...], suffix: str, tag: str, libs: tuple[str, ...] = ()) -> Path:
    """Where the build of ``src`` with these inputs lives: in the cache folder where it is there
    already (a folder that is readable only still serves its builds), else in :func:`build_dir`."""
    name = f"{src.stem}-{_build_key(src.read_bytes(), cc, tuple(flags), tag, libs)}{suffix}"
    try:
        found = cache_path() / name
        if found.exists():
            return found
    except OSError:
        pass
    return build_dir() / name


def compile_c(src: str | Path, flags: tuple[str, ...], suffix: str, tag: str = "",
              libs: tuple[str, ...] = ("-lm",)) -> Path:
    """A build of a C source, cached by its content, the compiler, the flags and ``tag``.

    Parameters
    ----------
    src : str or Path
        The C source.
    flags : tuple of str
        Compiler flags (``-shared -fPIC`` for a library).
    suffix : str
        The build's suffix (``.so``, or empty for a program).
    tag : str
        Whatever else the build depends on, made part of its key (a generator's version,
        :func:`cpu_id` for ``-march=native``).
    libs : tuple of str
        Libraries to link.

    Returns
    -------
    Path
        The build in :func:`~ebvs_cert.cache.cache_dir`.

    Raises
    ------
    CodegenError
        If no compiler is found or it fails.
    """
    src = Path(src)
    cc = find_compiler()
    target = _target(src, cc, flags, suffix, tag, libs)
    if target.exists():
        return target
    try:  # a folder of this build's own (processes and threads alike); the file renamed when complete
        work = Path(tempfile.mkdtemp(prefix=target.name + ".", suffix=".tmp", dir=target.parent))
    except OSError as exc:
        raise CodegenError(f"cannot write a build into {target.parent}: {exc}") from exc
    tmp = work / target.name  # made by the compiler: the mode it gives its outputs (the umask's)
    cmd = [cc, *flags, str(src), *libs, "-o", str(tmp)]
    try:
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        except (OSError, subprocess.TimeoutExpired) as exc:
            raise CodegenError(f"could not run the C compiler {cc}: {exc}") from exc
        if proc.returncode != 0:
            err = CodegenError(f"C compiler failed (exit {proc.returncode}): {' '.join(cmd)}\n{proc.stderr}")
            err.returncode, err.stderr = proc.returncode, proc.stderr  # type: ignore[attr-defined]
            raise err
        os.replace(tmp, target)  # atomic: a build is never seen half-written
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return target


def build_kernels(src: str | Path, native: bool = True) -> Path:
    """The shared library of one of the package's kernel sources, built on first use.

    Parameters
    ----------
    src : str or Path
        The C source (``sim/kernels.c``, ``certify/kernels.c``).
    native : bool
        Try the build for this processor first (:data:`NATIVE_FLAGS`, keyed by
        :func:`cpu_id`; where the compiler refuses them, a mark in the cache says so and the
        portable build is used from then on); False: the portable build
        (:data:`PORTABLE_FLAGS`) only.

    Returns
    -------
    Path
        The ``.so``.

    Raises
    ------
    CodegenError
        If no compiler is found or the portable build fails too.
    """
    if native:
        # a compiler that refused the native flags is not asked again (the mark is keyed like a build)
        refused = _target(Path(src), find_compiler(), NATIVE_FLAGS, ".refused", cpu_id())
        if not refused.exists():
            try:
                return compile_c(src, NATIVE_FLAGS, ".so", tag=cpu_id())
            except CodegenError as exc:  # the portable build: the same results, narrower vectors
                portable = compile_c(src, PORTABLE_FLAGS, ".so")
                said = str(getattr(exc, "stderr", ""))
                if getattr(exc, "returncode", 0) > 0 and ("march" in said or "native" in said):
                    try:  # the compiler ran and named the flag: it refuses it, and will again
                        refused.touch()
                    except OSError:
                        pass
                return portable
    return compile_c(src, PORTABLE_FLAGS, ".so")


def load_kernels(src: str | Path, signatures: dict[str, tuple[list[Any], Any]], native: bool = True) -> Any:
    """Build (on first use) and load a kernel library, its functions typed.

    Parameters
    ----------
    src : str or Path
        The C source.
    signatures : dict
        Function name -> (argtypes, restype).
    native : bool
        As :func:`build_kernels`.

    Returns
    -------
    ctypes.CDLL
        The library (its calls release the GIL).

    Raises
    ------
    CodegenError
        If it cannot be built or loaded.
    """
    path = build_kernels(src, native)
    try:
        lib = ctypes.CDLL(str(path))
    except OSError:  # a damaged build in the cache: built again, once
        path.unlink(missing_ok=True)
        path = build_kernels(src, native)
        try:
            lib = ctypes.CDLL(str(path))
        except OSError as exc:
            raise CodegenError(f"cannot load {path}: {exc}") from exc
    for name, (argtypes, restype) in signatures.items():
        fn = getattr(lib, name)
        fn.argtypes = argtypes
        fn.restype = restype
    return lib


def address(a: Any, name: str, dtype: Any, n: int | None = None, writable: bool = False,
            shape: tuple[int, ...] | None = None) -> int:
    """Address of a C-contiguous array of ``dtype``, checked before it is passed to C.

    Parameters
    ----------
    a : numpy.ndarray
        The array.
    name : str
        Its name, for the error.
    dtype : numpy dtype
        The dtype it must have.
    n : int, optional
        The number of elements it must have.
    writable : bool
        Whether C writes to it.
    shape : tuple of int, optional
        The shape it must have.

    Returns
    -------
    int
        The address of its first element.

    Raises
    ------
    TypeError
        For something other than an array of that dtype.
    ValueError
        For an array that is not C-contiguous, is read-only where C writes, or has the wrong size.
    """
    if not isinstance(a, np.ndarray) or a.dtype != dtype:
        raise TypeError(f"{name} must be a numpy array of {np.dtype(dtype).name}, not "
                        f"{getattr(a, 'dtype', type(a).__name__)}")
    if not (a.flags.c_contiguous and a.flags.aligned):
        raise ValueError(f"{name} must be C-contiguous and aligned")
    if writable and not a.flags.writeable:
        raise ValueError(f"{name} must be writable")
    if n is not None and a.size != n:
        raise ValueError(f"{name} has {a.size} elements, expected {n}")
    if shape is not None and a.shape != shape:
        raise ValueError(f"{name} has shape {a.shape}, expected {shape}")
    return int(a.ctypes.data)
