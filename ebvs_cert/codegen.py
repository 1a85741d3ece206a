"""C code generation of law (8) with CasADi, compilation, caching and loading.

The generated ``ebvs_control.c`` keeps CasADi's calling convention
(``int ebvs_control(const casadi_real** arg, casadi_real** res, casadi_int* iw,
casadi_real* w, int mem)`` with the ``_work``/``_n_in`` helpers, declared in
``ebvs_control.h``) and appends three small wrappers of ours:

* ``ebvs_control_eval1(t, xv_hat, v_hat, &u)``: one call, no work arrays to manage;
* ``ebvs_control_batch(t[], xv_hat[], v_hat[], u[], n)``: a plain C loop (the
  simulator and the runtime call this, never paying Python per sample);
* ``main``: reads ``t xv_hat v_hat`` triples from standard input until EOF and
  prints u (``%.17g``), so ``cc -O2 ebvs_control.c -lm -o ebvs_control`` gives
  a standalone program. Define ``EBVS_NO_MAIN`` to leave it out (shared builds do).

Builds are cached by a SHA-256 of the source, the CasADi version, the compiler
and its flags, never by file name; the compiler's exit status is checked. :func:`load`
also remembers which build a setup's law gave (by the law's parameters and switch, the
compiler, the package's source and the libraries' versions, :func:`~ebvs_cert.cache.cached_result`),
so a simulation or a runtime that loads a law it loaded before imports neither sympy nor
CasADi.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from . import model as model_pkg
from .cache import cache_dir, cached_result
from .exceptions import CodegenError
from .model.loop import PARAM_NAMES, law_parameters
from .setup import Setup, paper_setup

__all__ = [
    "CodegenError",
    "GeneratedCode",
    "generate",
    "find_compiler",
    "compile_shared",
    "compile_program",
    "CompiledLaw",
    "load",
    "cache_dir",
    "compiler_id",
    "compile_source",
    "cpu_id",
]

#: Compiler flags of the shared library (no ``main``).
SHARED_FLAGS = ("-O2", "-shared", "-fPIC", "-DEBVS_NO_MAIN")
#: Compiler flags of the standalone program.
PROGRAM_FLAGS = ("-O2",)


@dataclass(frozen=True)
class GeneratedCode:
    """Files written by :func:`generate`.

    Attributes
    ----------
    c_file, h_file : Path
        The generated source and header.
    function : str
        Name of the CasADi function (and prefix of the wrappers).
    inputs, outputs : tuple of str
        Its input and output names.
    parameters : dict of str to float
        The baked parameter values of law (8) (empty when parametric).
    parametric : bool
        Whether the parameters are a fourth input.
    """

    c_file: Path
    h_file: Path
    function: str
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    parameters: dict[str, float] = field(default_factory=dict)
    parametric: bool = False

    def to_dict(self) -> dict[str, Any]:
        """The generated files and how to build them, JSON-ready.

        Returns
        -------
        dict
            Paths as strings, names, parameters and the ``cc`` command line.
        """
        return {"c_file": str(self.c_file), "h_file": str(self.h_file), "function": self.function,
                "inputs": list(self.inputs), "outputs": list(self.outputs),
                "parameters": self.parameters, "parametric": self.parametric,
                "build": f"cc -O2 {self.c_file.name} -lm -o {self.function}"}


def _wrappers(name: str, F: Any, parametric: bool) -> str:
    sz_arg, sz_res, sz_iw, sz_w = F.sz_arg(), F.sz_res(), F.sz_iw(), F.sz_w()
    np_ = len(PARAM_NAMES)
    par_decl = ", const casadi_real* params" if parametric else ""
    par_set = "  arg[3] = params;\n" if parametric else ""
    par_call = ", params" if parametric else ""
    main = "" if parametric else f"""
#ifndef EBVS_NO_MAIN
#include <stdio.h>
/* Reads "t xv_hat v_hat" triples from standard input until EOF, prints u per line. */
int main(void) {{
  double t, xv, v, u;
  int n;
  while ((n = scanf("%lg %lg %lg", &t, &xv, &v)) == 3) {{
    if ({name}_eval1(t, xv, v, &u)) return 3;
    printf("%.17g\\n", u);
  }}
  return n == EOF ? 0 : 2;
}}
#endif
"""
    return f"""
/* ---- ebvs_cert wrappers (not part of CasADi's output) ---- */
CASADI_SYMBOL_EXPORT int {name}_eval1(casadi_real t, casadi_real xv_hat, casadi_real v_hat,
                                      casadi_real* u{par_decl}) {{
  const casadi_real* arg[{max(sz_arg, 4)}];
  casadi_real* res[{max(sz_res, 1)}];
  casadi_int iw[{max(sz_iw, 1)}];
  casadi_real w[{max(sz_w, 1)}];
  arg[0] = &t; arg[1] = &xv_hat; arg[2] = &v_hat;
{par_set}  res[0] = u;
  return {name}(arg, res, iw, w, 0);
}}

CASADI_SYMBOL_EXPORT int {name}_batch(const casadi_real* t, const casadi_real* xv_hat,
                                      const casadi_real* v_hat, casadi_real* u, long n{par_decl}) {{
  long i;
  for (i = 0; i < n; ++i) {{
    if ({name}_eval1(t[i], xv_hat[i], v_hat[i], u + i{par_call})) return 1;
  }}
  return 0;
}}
/* number of parameters of the parametric variant: {np_} */
{main}"""


def generate(out_dir: str | Path, setup: Setup | None = None, parametric: bool = False,
             name: str = "ebvs_control") -> GeneratedCode:
    """Write ``name.c`` and ``name.h`` for law (8) of ``setup`` into ``out_dir``.

    Parameters
    ----------
    out_dir : str or Path
        Output folder (created if missing).
    setup : Setup, optional
        The setup whose law is generated; the paper's by default.
    parametric : bool
        Take the parameters of :data:`~ebvs_cert.model.control_law.PARAM_NAMES` as an input.
    name : str
        Name of the C function and of the files.

    Returns
    -------
    GeneratedCode
        The files written.

    Raises
    ------
    CodegenError
        If the output folder cannot be created.
    """
    import casadi as ca

    setup = setup or paper_setup()
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CodegenError(f"cannot create output directory {out}: {exc}") from exc
    F = model_pkg.casadi_law(setup, parametric=parametric)
    if name != "ebvs_control":
        F = F.wrap_as(name) if hasattr(F, "wrap_as") else ca.Function(name, F.mx_in(), F.call(F.mx_in()))
    cg = ca.CodeGenerator(f"{name}.c", {"with_header": True})
    cg.add(F)
    cg.generate(str(out) + os.sep)
    c_file, h_file = out / f"{name}.c", out / f"{name}.h"
    with c_file.open("a") as fh:
        fh.write(_wrappers(name, F, parametric))
    with h_file.open("a") as fh:
        par = ", const casadi_real* params" if parametric else ""
        fh.write(f"\nint {name}_eval1(casadi_real t, casadi_real xv_hat, casadi_real v_hat, "
                 f"casadi_real* u{par});\n"
                 f"int {name}_batch(const casadi_real* t, const casadi_real* xv_hat, "
                 f"const casadi_real* v_hat, casadi_real* u, long n{par});\n")
    return GeneratedCode(c_file, h_file, name, tuple(F.name_in()), tuple(F.name_out()),
                         {} if parametric else law_parameters(setup), parametric)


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


def _build_key(source: bytes, compiler: str, flags: tuple[str, ...], tag: str) -> str:
    h = hashlib.sha256()
    for part in (source, tag.encode(), compiler.encode(), compiler_id(compiler).encode(), " ".join(flags).encode()):
        h.update(part)
        h.update(b"\0")
    return h.hexdigest()[:24]


def _casadi_tag() -> str:
    import casadi as ca

    return "casadi " + str(getattr(ca, "__version__", "unknown"))  # casadi's stubs do not declare it


def _compile(src: Path, flags: tuple[str, ...], suffix: str, libs: tuple[str, ...] = ("-lm",), tag: str | None = None) -> Path:
    cc = find_compiler()
    key = _build_key(src.read_bytes(), cc, flags, _casadi_tag() if tag is None else tag)
    target = cache_dir() / f"{src.stem}-{key}{suffix}"
    if target.exists():
        return target
    tmp = target.with_suffix(target.suffix + f".tmp{os.getpid()}")
    cmd = [cc, *flags, str(src), *libs, "-o", str(tmp)]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise CodegenError(f"could not run the C compiler {cc}: {exc}") from exc
    if proc.returncode != 0:
        tmp.unlink(missing_ok=True)
        raise CodegenError(f"C compiler failed (exit {proc.returncode}): {' '.join(cmd)}\n{proc.stderr}")
    os.replace(tmp, target)  # atomic: concurrent builds never see a half-written file
    return target


@lru_cache(maxsize=1)
def cpu_id() -> str:
    """The processor's identity, for builds that target it (``-march=native``).

    Returns
    -------
    str
        On Linux the model name and feature flags of ``/proc/cpuinfo``'s first processor;
        elsewhere the platform's machine and processor names.
    """
    import platform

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


def compile_source(src: str | Path, flags: tuple[str, ...], tag: str = "") -> Path:
    """Shared library (or program) of a C source of ours, cached by its hash, the compiler and flags.

    The package's own C kernels (the simulator's, :mod:`ebvs_cert.sim.kernels`) are built
    with this; nothing of CasADi enters them or their key.

    Parameters
    ----------
    src : str or Path
        The C source.
    flags : tuple of str
        Compiler flags (``-shared -fPIC`` for a library).
    tag : str
        Whatever else the build depends on, made part of its key (for ``-march=native``:
        :func:`cpu_id`, so a cache folder shared by different machines keeps one build each).

    Returns
    -------
    Path
        The build in :func:`cache_dir` (``.so`` when ``-shared`` is among the flags).

    Raises
    ------
    CodegenError
        If no compiler is found or it fails.
    """
    return _compile(Path(src), tuple(flags), ".so" if "-shared" in flags else "", tag=tag)


def compile_shared(gen: GeneratedCode) -> Path:
    """Shared library of the generated code (cached by content hash).

    Parameters
    ----------
    gen : GeneratedCode
        What :func:`generate` wrote.

    Returns
    -------
    Path
        The ``.so`` in :func:`cache_dir`.

    Raises
    ------
    CodegenError
        If no compiler is found or it fails.
    """
    return _compile(gen.c_file, SHARED_FLAGS, ".so")


def compile_program(gen: GeneratedCode) -> Path:
    """Standalone program reading ``t xv_hat v_hat`` from stdin (cached by content hash).

    Parameters
    ----------
    gen : GeneratedCode
        What :func:`generate` wrote (not parametric).

    Returns
    -------
    Path
        The executable in :func:`cache_dir`.

    Raises
    ------
    CodegenError
        If the code is parametric, no compiler is found or it fails.
    """
    if gen.parametric:
        raise CodegenError("the standalone program is built from the baked (non-parametric) law")
    return _compile(gen.c_file, PROGRAM_FLAGS, "")


class CompiledLaw:
    """The compiled law (8) loaded with ctypes: scalar calls and a C batch loop.

    Parameters
    ----------
    so_path : str or Path
        The shared library.
    name : str
        Name of the generated function.
    parametric : bool
        Whether it takes the parameters as an input.
    params : numpy.ndarray, optional
        The parameter values, ordered as :data:`~ebvs_cert.model.control_law.PARAM_NAMES`
        (required when parametric).

    Raises
    ------
    CodegenError
        If the library cannot be loaded or the parameters are missing.
    """

    def __init__(self, so_path: str | Path, name: str = "ebvs_control", parametric: bool = False,
                 params: np.ndarray | None = None) -> None:
        self.path = Path(so_path)
        self.name = name
        self.parametric = parametric
        try:
            self.lib = ctypes.CDLL(str(self.path))
        except OSError as exc:
            raise CodegenError(f"cannot load {self.path}: {exc}") from exc
        d = ctypes.c_double
        pd = ctypes.POINTER(ctypes.c_double)
        extra = [pd] if parametric else []
        self._eval1 = getattr(self.lib, f"{name}_eval1")
        self._eval1.argtypes = [d, d, d, pd, *extra]
        self._eval1.restype = ctypes.c_int
        self._batch = getattr(self.lib, f"{name}_batch")
        self._batch.argtypes = [pd, pd, pd, pd, ctypes.c_long, *extra]
        self._batch.restype = ctypes.c_int
        self._out = ctypes.c_double()
        self._params: np.ndarray | None = None
        if parametric:
            if params is None or len(params) != len(PARAM_NAMES):
                raise CodegenError(f"the parametric law needs {len(PARAM_NAMES)} parameters {PARAM_NAMES}")
            self._params = np.ascontiguousarray(params, dtype=float)

    def _pp(self) -> tuple[Any, ...]:
        if self._params is None:
            return ()
        return (self._params.ctypes.data_as(ctypes.POINTER(ctypes.c_double)),)

    def __call__(self, t: float, xv_hat: float, v_hat: float) -> float:
        if self._eval1(t, xv_hat, v_hat, ctypes.byref(self._out), *self._pp()):
            raise CodegenError("generated function returned an error")
        return self._out.value

    def batch(self, t: Any, xv_hat: Any, v_hat: Any) -> np.ndarray:
        """u for arrays of inputs, evaluated by one C loop.

        Parameters
        ----------
        t, xv_hat, v_hat : array_like
            Time [s] and the two estimates (broadcast together).

        Returns
        -------
        numpy.ndarray
            u, flattened.

        Raises
        ------
        CodegenError
            If the generated function reports an error.
        """
        t, xv, v = (np.ascontiguousarray(np.broadcast_to(a, np.broadcast(t, xv_hat, v_hat).shape),
                                         dtype=float).ravel() for a in (t, xv_hat, v_hat))
        u = np.empty_like(t)
        p = ctypes.POINTER(ctypes.c_double)
        if self._batch(t.ctypes.data_as(p), xv.ctypes.data_as(p), v.ctypes.data_as(p), u.ctypes.data_as(p),
                       len(t), *self._pp()):
            raise CodegenError("generated function returned an error")
        return u


def load(setup: Setup | None = None, out_dir: str | Path | None = None, parametric: bool = False) -> CompiledLaw:
    """Generate, compile (cached) and load the controller of ``setup``.

    Parameters
    ----------
    setup : Setup, optional
        The setup whose law (8) is compiled; the paper's by default.
    out_dir : str or Path, optional
        Where to keep the generated sources (a temporary folder by default).
    parametric : bool
        Compile the parametric variant and pass the setup's parameters at call time.

    Returns
    -------
    CompiledLaw
        The loaded controller.

    Raises
    ------
    CodegenError
        If generation, compilation or loading fails.
    """
    setup = setup or paper_setup()
    if out_dir is None:
        cc = find_compiler()
        key = {"law": law_parameters(setup), "switch": setup.control.switch, "parametric": parametric,
               "compiler": cc, "compiler_id": compiler_id(cc), "flags": SHARED_FLAGS}
        # the build's file name (content-keyed), found in the cache folder of now
        name = cached_result("compiled_law", key, lambda: _build_law(setup, None, parametric).name,
                             valid=lambda r: isinstance(r, str) and Path(r).name == r and r.endswith(".so"))
        so = cache_dir() / name
        if not so.exists():  # the build was removed from the cache since: build it again (same name)
            so = _build_law(setup, None, parametric)
    else:
        so = _build_law(setup, out_dir, parametric)
    params = np.array(list(law_parameters(setup).values())) if parametric else None
    return CompiledLaw(so, "ebvs_control", parametric=parametric, params=params)


def _build_law(setup: Setup, out_dir: str | Path | None, parametric: bool) -> Path:
    """Generate law (8) of ``setup`` (into ``out_dir``, else a temporary folder) and compile it (cached)."""
    with tempfile.TemporaryDirectory() as tmp:
        return compile_shared(generate(out_dir or tmp, setup, parametric=parametric))
