"""Monitor patterns: a log-intensity profile f(u) with its parameters.

A profile given as text is checked when the pattern is made (its syntax, its names, that it
depends on u) without sympy, and parsed by sympy on first symbolic use
(:attr:`Pattern.symbolic`): the loop models, which never look at the profile, do not pay for
importing sympy.

Examples
--------
>>> p = Pattern(expr="k*u", params={"k": 2.205e-3})
>>> str(p.numeric_expr())
'0.002205*u'
"""

from __future__ import annotations

import ast
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any

from ..exceptions import ProfileError
from .validation import check_finite

if TYPE_CHECKING:  # pragma: no cover
    import sympy as sp

    #: The horizontal pixel coordinate of a profile f(u), relative to the principal point.
    U: sp.Symbol

__all__ = ["U", "Pattern", "u_symbol"]

#: Names a profile may use besides u and its parameters (sympy's constants); called names are functions.
CONSTANTS = frozenset({"pi", "E", "I", "oo"})


def u_symbol() -> sp.Symbol:
    """The horizontal pixel coordinate u of a profile f(u) (``U``), relative to the principal point.

    Returns
    -------
    sympy.Symbol
        The real symbol ``u`` (sympy keeps one symbol per name and assumptions).
    """
    import sympy as sp  # the symbolic stack loads on first symbolic use

    return sp.Symbol("u", real=True)


def __getattr__(name: str) -> Any:
    if name == "U":
        return u_symbol()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _check_source(expr: str, param_names: set[str]) -> None:
    """The checks of a text profile that need no sympy: syntax, names, dependence on u."""
    try:
        tree = ast.parse(expr.replace("^", "**").strip(), mode="eval")  # sympify reads ^ as **
    except SyntaxError as exc:
        raise ProfileError(f"cannot parse profile {expr!r}: {exc.msg}") from exc
    called = {n.func.id for n in ast.walk(tree) if isinstance(n, ast.Call) and isinstance(n.func, ast.Name)}
    used = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)} - called
    _check_names(expr, used, param_names)


def _check_names(expr: Any, used: set[str], param_names: set[str]) -> None:
    extra = used - {"u"} - param_names - CONSTANTS
    if extra:
        raise ProfileError(
            f"profile {expr!r} must be a function of u alone, but it also depends "
            f"on {sorted(extra)}; give them values as parameters "
            f"(e.g. params={{{sorted(extra)[0]!r}: 1.0}})"
        )
    if "u" not in used:
        raise ProfileError(
            f"profile {expr!r} does not depend on u: a uniform pattern produces no "
            "events under horizontal motion"
        )


def _parse_profile(expr: Any, param_names: set[str]) -> sp.Expr:
    import sympy as sp  # the symbolic stack loads on first symbolic use

    U = u_symbol()
    local: dict[str, Any] = {name: sp.Symbol(name, positive=True) for name in param_names}
    local["u"] = U
    try:
        e = sp.sympify(expr, locals=local) if isinstance(expr, str) else sp.sympify(expr)
    except (sp.SympifyError, SyntaxError, TypeError) as exc:
        raise ProfileError(f"cannot parse profile {expr!r}: {exc}") from exc
    if not isinstance(e, sp.Expr):
        raise ProfileError(f"profile {expr!r} is not a scalar expression")
    # Map any plain Symbol('u') the caller built to our real u.
    e = e.subs({s: U for s in e.free_symbols if s.name == "u" and s != U})
    return e


@dataclass(frozen=True)
class Pattern:
    """A horizontally varying log-intensity pattern f(u) on the monitor.

    ``expr`` is a sympy expression (or string) in ``u`` [px] and in the named
    parameters of ``params``, kept as given; :attr:`symbolic` is its sympy expression.
    Parameters without a value stay symbolic in the symbolic derivations (Theorem 1).
    Every parameter is a *positive* sympy symbol, so a value must be > 0: write a sign
    into the expression instead.

    Parameters
    ----------
    expr : sympy.Expr or str
        The log-intensity profile f(u).
    params : mapping of str to float or None
        Parameter values (> 0), None for a symbolic parameter; stored as sorted pairs.
    u_range : tuple of float
        Image columns [px] over which the monitor shows the profile.

    Raises
    ------
    ProfileError
        If the expression cannot be parsed, depends on anything but u and the parameters,
        does not depend on u, or a parameter value is zero or negative (for a text, what
        only sympy can tell, such as ``u - u`` not depending on u, is raised by
        :attr:`symbolic`).
    ConfigError
        If a parameter value is not a finite number.
    """

    expr: Any = "-u**2/(2*sigma**2)"
    """Log intensity f(u) seen at image column u [px] when the robot is at x = 0."""
    params: Any = field(default_factory=lambda: {"sigma": 330.0})
    """Parameter values, e.g. {"sigma": 330.0} [px] (Table 1 value, assumed default)."""
    u_range: tuple[float, float] = (-1200.0, 1200.0)
    """Image columns [px] over which the monitor shows the profile."""

    def __post_init__(self) -> None:
        params = dict(self.params or {})
        for k, v in params.items():
            if not isinstance(k, str) or not k.isidentifier():
                raise ProfileError(f"parameter name {k!r} is not an identifier")
            if v is not None:
                check_finite(f"Pattern.params[{k!r}]", v)
                if v <= 0:
                    raise ProfileError(
                        f"Pattern.params[{k!r}] = {v!r}: the parameter {k!r} is a positive symbol "
                        f"(the derivations assume {k} > 0); give a positive value and put the sign "
                        f"in the expression (e.g. '-{k}*u' with {k} = {abs(v) or 1.0!r})"
                    )
        object.__setattr__(self, "params", tuple(sorted(params.items())))
        if isinstance(self.expr, str):
            _check_source(self.expr, set(params))
        else:  # a sympy expression: sympy is loaded already, so check it in full now
            self.__dict__["symbolic"] = self._parsed()
        lo, hi = self.u_range
        check_finite("Pattern.u_range[0]", lo)
        check_finite("Pattern.u_range[1]", hi)
        if not lo < hi:
            raise ProfileError(f"Pattern.u_range must be increasing, got {self.u_range}")
        object.__setattr__(self, "u_range", (float(lo), float(hi)))

    def _parsed(self) -> sp.Expr:
        names = {name for name, _ in self.params}
        e = _parse_profile(self.expr, names)  # maps any symbol named u to the real u
        _check_names(self.expr, {s.name for s in e.free_symbols}, names)
        return e

    @cached_property
    def symbolic(self) -> sp.Expr:
        """The profile f(u) as a sympy expression (parsed on first use).

        Raises
        ------
        ProfileError
            If sympy cannot read the text, or the expression does not depend on u once
            simplified (``u - u``).
        """
        return self._parsed()

    @property
    def param_dict(self) -> dict[str, float | None]:
        """The parameters as a dict ``{name: value or None}``."""
        return dict(self.params)

    def symbols(self) -> dict[str, sp.Symbol]:
        """The parameter symbols used in ``expr``.

        Returns
        -------
        dict of str to sympy.Symbol
            ``{name: positive symbol}`` for each parameter that appears in ``expr``.
        """
        names = {name for name, _ in self.params}
        return {s.name: s for s in self.symbolic.free_symbols if s.name in names}

    def numeric_expr(self) -> sp.Expr:
        """``expr`` with every parameter that has a value substituted.

        Returns
        -------
        sympy.Expr
            f(u) with numbers in place of the parameters.

        Raises
        ------
        ProfileError
            If a parameter has no value.
        """
        syms = self.symbols()
        subs = {}
        for name, v in self.params:
            if name in syms:
                if v is None:
                    raise ProfileError(f"parameter {name!r} needs a value for numeric work")
                subs[syms[name]] = v
        return self.symbolic.subs(subs)


