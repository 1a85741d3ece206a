"""The camera's f(u): the numpy function lambdify writes for a pattern, kept for the next run.

The symbolic-to-numeric boundary stays lambdify's: for a profile given as text, the source
lambdify generates (``def _lambdifygenerated(u): return ...``) is stored in the result cache
(:func:`~ebvs_cert.cache.cached_result`, keyed by the text, its parameters, the package's source
and the libraries' versions) and run again in numpy's namespace, so a simulation of a setup seen
before loads no sympy. It is stored only where every name it uses resolves to the same object
in numpy's namespace as in lambdify's (a function lambdify takes from scipy or math, say, is
not), so the function read back computes what lambdify's does, bit for bit; anything else, and
a profile given as a sympy expression, is lambdified afresh.

Examples
--------
>>> import numpy as np
>>> from ebvs_cert.setup import Pattern
>>> f = numeric_profile(Pattern(expr="-u**2/(2*sigma**2)", params={"sigma": 330.0}))
>>> round(float(f(np.array([330.0]))[0]), 12)
-0.5
"""

from __future__ import annotations

import ast
import inspect
from collections.abc import Callable
from functools import lru_cache
from typing import Any

import numpy as np

from ..cache import cached_result
from ..setup import Pattern
from ..setup.patterns import u_symbol

__all__ = ["numeric_profile", "portable_code"]


def numeric_profile(pattern: Pattern) -> Callable[[np.ndarray], np.ndarray]:
    """f(u) of ``pattern``, its parameters valued, as lambdify's numpy function.

    Parameters
    ----------
    pattern : Pattern
        The profile; every parameter needs a value.

    Returns
    -------
    callable
        u (array) -> f(u) (a scalar for a constant term, as lambdify gives).

    Raises
    ------
    ProfileError
        If a parameter has no value, or sympy cannot read the text.
    """
    if isinstance(pattern.expr, str):
        code = cached_result("profile_code", {"expr": pattern.expr, "params": pattern.params},
                             lambda: portable_code(pattern), valid=_code_or_none)
        if code is not None:
            namespace: dict[str, Any] = dict(vars(np))
            exec(compile(code["source"], "<lambdify code of the profile>", "exec"), namespace)
            return namespace[code["name"]]
    return _lambdified(pattern)


def _code_or_none(stored: object) -> bool:
    return stored is None or (isinstance(stored, dict) and isinstance(stored.get("source"), str)
                              and isinstance(stored.get("name"), str))


@lru_cache(maxsize=64)
def _lambdified(pattern: Pattern) -> Callable[[np.ndarray], np.ndarray]:
    import sympy as sp  # the symbolic stack loads only when the code is written

    return sp.lambdify(u_symbol(), pattern.numeric_expr(), "numpy")


def portable_code(pattern: Pattern) -> dict[str, str] | None:
    """The source lambdify writes for ``pattern``, if it runs alike in numpy's namespace.

    Parameters
    ----------
    pattern : Pattern
        The profile; every parameter needs a value.

    Returns
    -------
    dict or None
        ``{"source": ..., "name": ...}``, or None where a name of the code would resolve to
        another object in numpy's namespace than in lambdify's (or the source is not at hand).

    Raises
    ------
    ProfileError
        If a parameter has no value, or sympy cannot read the text.
    """
    fn = _lambdified(pattern)
    try:
        source = inspect.getsource(fn)
    except (OSError, TypeError):
        return None
    tree = ast.parse(source)
    defs = [node for node in tree.body if isinstance(node, ast.FunctionDef)]
    if len(defs) != 1 or defs[0].name != fn.__name__:
        return None
    local = {a.arg for a in defs[0].args.args}
    numpy_names = vars(np)
    for name in {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)} - local:
        if name in fn.__globals__:
            if numpy_names.get(name, _MISSING) is not fn.__globals__[name]:
                return None
        elif name in numpy_names:  # lambdify's namespace would take the builtin, numpy's would not
            return None
    return {"source": source, "name": fn.__name__}


_MISSING = object()
