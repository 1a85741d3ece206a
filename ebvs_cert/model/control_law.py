"""Limit-cycle control law (8), its closed loop and its linearisation about the orbit.

The law, for the plant xddot = -p1 xdot + p2 u - p3 and the orbit x* = a sin(w t), is

    u = (1/p2) (p1 a w cos(wt) - a w^2 sin(wt) + p3 - K (x xdot^2 - a^3 w^2 sin(wt) cos^2(wt)))

and the event-based implementation feeds back (xv_hat)(v_hat) in place of
x xdot^2. Everything here is built once symbolically; the linearisation A(t)
and the matrix Q(t) of Corollary 1 are derived, not typed in.

Examples
--------
>>> A = linearisation()
>>> A[1, 0]
-delta*omega**2*cos(omega*t)**2
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
import sympy as sp

from ..exceptions import ConfigError
from ..setup import SWITCHES, Setup, paper_setup
from .loop import PARAM_NAMES, law_parameters

__all__ = [
    "T",
    "LawSymbols",
    "SYM",
    "law_expression",
    "closed_loop_acceleration",
    "linearisation",
    "corollary1_P",
    "corollary1_Q",
    "numeric_linearisation",
    "PARAM_NAMES",
    "switching_law_expression",
    "law_parameters",
    "numpy_law",
    "casadi_law",
]

#: Time t [s], the one free variable of law (8) and of A(t).
T = sp.Symbol("t", real=True)

#: A numeric A(t): time [s] -> (2, 2) array.
MatrixOfTime = Callable[[float], np.ndarray]


@dataclass(frozen=True)
class LawSymbols:
    """Symbols of law (8) and of the plant (positive where physics says so).

    ``p1, p2, p3`` are the plant constants, ``a, omega`` the orbit, ``K`` the gain,
    ``delta = K a^2`` and ``eta`` the entry P[1, 1] of Corollary 1; ``x, xdot`` the
    state and ``xv_hat, v_hat`` the event-based estimates of x xdot and xdot (Theorem 1).
    """

    p1: sp.Symbol = sp.Symbol("p1", positive=True)
    p2: sp.Symbol = sp.Symbol("p2", positive=True)
    p3: sp.Symbol = sp.Symbol("p3", real=True)
    a: sp.Symbol = sp.Symbol("a", positive=True)
    omega: sp.Symbol = sp.Symbol("omega", positive=True)
    K: sp.Symbol = sp.Symbol("K", positive=True)
    delta: sp.Symbol = sp.Symbol("delta", positive=True)
    eta: sp.Symbol = sp.Symbol("eta", positive=True)
    x: sp.Symbol = sp.Symbol("x", real=True)
    xdot: sp.Symbol = sp.Symbol("xdot", real=True)
    xv_hat: sp.Symbol = sp.Symbol("xv_hat", real=True)
    v_hat: sp.Symbol = sp.Symbol("v_hat", real=True)


#: The default symbols used throughout the derivations.
SYM = LawSymbols()


def law_expression(s: LawSymbols = SYM) -> sp.Expr:
    """Law (8) in t, xv_hat, v_hat, with (xv_hat)(v_hat) standing for x xdot^2.

    Parameters
    ----------
    s : LawSymbols
        The symbols to build it from.

    Returns
    -------
    sympy.Expr
        The duty u of law (8).
    """
    wt = s.omega * T
    return (
        s.p1 * s.a * s.omega * sp.cos(wt)
        - s.a * s.omega**2 * sp.sin(wt)
        + s.p3
        - s.K * (s.xv_hat * s.v_hat - s.a**3 * s.omega**2 * sp.sin(wt) * sp.cos(wt) ** 2)
    ) / s.p2


def closed_loop_acceleration(s: LawSymbols = SYM) -> sp.Expr:
    """xddot of the plant under law (8) with ideal feedback xv_hat = x xdot, v_hat = xdot.

    Parameters
    ----------
    s : LawSymbols
        The symbols to build it from.

    Returns
    -------
    sympy.Expr
        The closed-loop acceleration in t, x, xdot.
    """
    u = law_expression(s).subs({s.xv_hat: s.x * s.xdot, s.v_hat: s.xdot})
    return sp.expand(-s.p1 * s.xdot + s.p2 * u - s.p3)


@lru_cache(maxsize=8)
def linearisation(s: LawSymbols = SYM, in_delta: bool = True) -> sp.ImmutableMatrix:
    """A(t) of the error xi = (x - x*, xdot - x*dot) linearised about x* = a sin(wt).

    Derived by substituting x = x* + e1, xdot = x*dot + e2 into the closed loop of
    law (8), taking the Jacobian at e = 0 and (``in_delta``) writing K a^2 = delta;
    derived once per symbol set.

    Parameters
    ----------
    s : LawSymbols
        The symbols to build it from.
    in_delta : bool
        Write the result in delta = K a^2 instead of K and a.

    Returns
    -------
    sympy.ImmutableMatrix
        The 2 x 2 matrix A(t).
    """
    e1, e2 = sp.symbols("e1 e2", real=True)
    xs = s.a * sp.sin(s.omega * T)
    vs = sp.diff(xs, T)
    acc = closed_loop_acceleration(s).subs({s.x: xs + e1, s.xdot: vs + e2}, simultaneous=True)
    err_acc = acc - sp.diff(xs, T, 2)
    rhs = sp.Matrix([e2, err_acc])
    A = rhs.jacobian([e1, e2]).subs({e1: 0, e2: 0})
    if in_delta:
        A = A.subs(s.K, s.delta / s.a**2)
    return sp.ImmutableMatrix(A.applyfunc(lambda e: sp.factor(sp.trigsimp(sp.expand(e)))))


def corollary1_P(s: LawSymbols = SYM) -> sp.Matrix:
    """The constant P = [[1, 1/p1], [1/p1, eta]] of Corollary 1.

    Parameters
    ----------
    s : LawSymbols
        The symbols to build it from.

    Returns
    -------
    sympy.Matrix
        P in p1 and eta.
    """
    return sp.Matrix([[1, 1 / s.p1], [1 / s.p1, s.eta]])


@lru_cache(maxsize=8)
def corollary1_Q(s: LawSymbols = SYM) -> sp.ImmutableMatrix:
    """Q(t) = -(P A(t) + A(t)^T P) / 2 of Corollary 1, derived from :func:`linearisation`.

    Each entry is expanded (a sum of terms in cos(omega t)^2 and sin(2 omega t), as the paper
    prints them); derived once per symbol set.

    Parameters
    ----------
    s : LawSymbols
        The symbols to build it from.

    Returns
    -------
    sympy.ImmutableMatrix
        Q(t) in t, p1, delta, omega and eta.
    """
    A = linearisation(s)
    P = corollary1_P(s)
    return sp.ImmutableMatrix((-(P * A + A.T * P) / 2).applyfunc(sp.expand))


def numeric_linearisation(setup: Setup, p1: float | None = None) -> MatrixOfTime:
    """A(t) of ``setup`` as a numpy function t -> (2, 2) array.

    Parameters
    ----------
    setup : Setup
        Plant, orbit and gain.
    p1 : float, optional
        Velocity damping [1/s]; the forward value by default.

    Returns
    -------
    callable
        t [s] -> A(t), a (2, 2) array.
    """
    A = linearisation()
    vals = {
        SYM.p1: setup.plant.p1_fwd if p1 is None else p1,
        SYM.delta: setup.delta,
        SYM.omega: setup.orbit.omega,
    }
    fn = sp.lambdify(T, A.subs(vals), "numpy")

    def A_of_t(t: float) -> np.ndarray:
        return np.asarray(fn(t), dtype=float)

    return A_of_t


# ------------------------------------------------------------------ executable forms of law (8)
_PARAM_SYMBOLS = sp.symbols(" ".join(PARAM_NAMES), real=True)


def switching_law_expression(s: LawSymbols = SYM, switch: str = "v_hat") -> sp.Expr:
    """Law (8) with its forward/backward plant constants blended smoothly.

    p1, p2, p3 are blended by (1 + tanh(beta v_hat)) / 2 (the paper's switch) or, with
    ``switch="reference"``, by (1 + tanh(beta cos(omega t))) / 2: the sign of the orbit's
    velocity, which the estimate loses near each reversal (a DVS pixel needs 2C of contrast
    before it fires the other polarity).

    Parameters
    ----------
    s : LawSymbols
        The symbols to build it from.
    switch : {"v_hat", "reference"}
        What picks the forward or backward constants.

    Returns
    -------
    sympy.Expr
        u in t, xv_hat, v_hat and the symbols of :data:`PARAM_NAMES`.

    Raises
    ------
    ConfigError
        If ``switch`` is not one of :data:`~ebvs_cert.setup.SWITCHES`.
    """
    P = dict(zip(PARAM_NAMES, _PARAM_SYMBOLS))
    if switch == "v_hat":
        sw = (1 + sp.tanh(P["beta"] * s.v_hat)) / 2
    elif switch == "reference":
        sw = (1 + sp.tanh(P["beta"] * sp.cos(P["omega"] * T))) / 2
    else:
        raise ConfigError(f"switch must be one of {SWITCHES}, got {switch!r}")
    blend = {
        s.p1: sw * P["p1_fwd"] + (1 - sw) * P["p1_bwd"],
        s.p2: sw * P["p2_fwd"] + (1 - sw) * P["p2_bwd"],
        s.p3: sw * P["p3_fwd"] + (1 - sw) * P["p3_bwd"],
        s.a: P["a"], s.omega: P["omega"], s.K: P["K"],
    }
    return law_expression(s).subs(blend, simultaneous=True)


def _law_args() -> tuple[sp.Symbol, ...]:
    return (T, SYM.xv_hat, SYM.v_hat, *_PARAM_SYMBOLS)


def numpy_law(setup: Setup) -> Callable[[Any, Any, Any], np.ndarray]:
    """Law (8) with switching as a vectorised numpy function u(t, xv_hat, v_hat).

    Parameters
    ----------
    setup : Setup
        Plant, orbit, gain and switch of the law.

    Returns
    -------
    callable
        ``u(t, xv_hat, v_hat)`` on scalars or broadcastable arrays.
    """
    fn = sp.lambdify(_law_args(), switching_law_expression(switch=setup.control.switch), "numpy")
    vals = tuple(law_parameters(setup).values())

    def u(t: Any, xv_hat: Any, v_hat: Any) -> np.ndarray:
        return np.asarray(fn(np.asarray(t, float), np.asarray(xv_hat, float), np.asarray(v_hat, float),
                             *vals), dtype=float)

    return u


def casadi_law(setup: Setup | None = None, parametric: bool = False) -> Any:
    """Law (8) as ``casadi.Function('ebvs_control', [t, xv_hat, v_hat], [u])``.

    The parameters of ``setup`` (default: the paper's) are baked in; with
    ``parametric=True`` a fourth input ``params`` (ordered as :data:`PARAM_NAMES`)
    takes them instead. The sympy expression crosses to CasADi through lambdify,
    the one symbolic-to-numeric boundary.

    Parameters
    ----------
    setup : Setup, optional
        The setup whose law is built; the paper's by default.
    parametric : bool
        Take the parameters as a fourth input instead of baking them in.

    Returns
    -------
    casadi.Function
        The law, ready for CasADi's code generator.
    """
    import casadi as ca

    setup = setup or paper_setup()
    mapping = {"sin": ca.sin, "cos": ca.cos, "tanh": ca.tanh, "exp": ca.exp, "sqrt": ca.sqrt}
    fn = sp.lambdify(_law_args(), switching_law_expression(switch=setup.control.switch), modules=[mapping])
    t, xv, v = ca.SX.sym("t"), ca.SX.sym("xv_hat"), ca.SX.sym("v_hat")
    if parametric:
        p = ca.SX.sym("params", len(PARAM_NAMES))
        u = fn(t, xv, v, *[p[i] for i in range(len(PARAM_NAMES))])
        return ca.Function("ebvs_control", [t, xv, v, p], [u], ["t", "xv_hat", "v_hat", "params"], ["u"])
    u = fn(t, xv, v, *law_parameters(setup).values())
    return ca.Function("ebvs_control", [t, xv, v], [u], ["t", "xv_hat", "v_hat"], ["u"])
