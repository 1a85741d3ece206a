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
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import model as model_pkg
from .cache import cache_dir, cache_path, cached_result
from .ckernels import compile_c, compiler_id, find_compiler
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


def _casadi_tag() -> str:
    import casadi as ca

    return "casadi " + str(getattr(ca, "__version__", "unknown"))  # casadi's stubs do not declare it


def _compile(src: Path, flags: tuple[str, ...], suffix: str) -> Path:
    """A build of generated code: keyed also by the CasADi version that generated it."""
    return compile_c(src, flags, suffix, tag=_casadi_tag())


def compile_shared(gen: GeneratedCode) -> Path:
    """Shared library of the generated code (cached by content hash).

    Parameters
    ----------
    gen : GeneratedCode
        What :func:`generate` wrote.

    Returns
    -------
    Path
        The ``.so`` in :func:`cache_dir` (:func:`~ebvs_cert.ckernels.build_dir`).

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
        The executable in :func:`cache_dir` (:func:`~ebvs_cert.ckernels.build_dir`).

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
        so = cache_path() / name
        if not so.exists():  # the build was removed from the cache since: build it again (same name)
            so = _build_law(setup, None, parametric)
    else:
        so = _build_law(setup, out_dir, parametric)
    params = np.array(list(law_parameters(setup).values())) if parametric else None
    try:
        return CompiledLaw(so, "ebvs_control", parametric=parametric, params=params)
    except CodegenError:
        if out_dir is not None:
            raise
        so.unlink(missing_ok=True)  # a damaged build in the cache: built again, once
        return CompiledLaw(_build_law(setup, None, parametric), "ebvs_control", parametric=parametric, params=params)


def _build_law(setup: Setup, out_dir: str | Path | None, parametric: bool) -> Path:
    """Generate law (8) of ``setup`` (into ``out_dir``, else a temporary folder) and compile it (cached)."""
    with tempfile.TemporaryDirectory() as tmp:
        return compile_shared(generate(out_dir or tmp, setup, parametric=parametric))
