"""Stability certificates of the limit cycle: the paper's constant-P route.

:func:`corollary1` is the constant-P certificate of Corollary 1, with Q(t)
taken from the symbolic derivation of :mod:`ebvs_cert.model.control_law` and
mu = int_0^T lambda_min(Q(t)) dt by adaptive quadrature. :func:`corollary2`
is the ISS bound of Corollary 2. The periodic-P(t) engine lives in
:mod:`ebvs_cert.certify.lyapunov`, Floquet analysis in :mod:`ebvs_cert.certify.ltv`.

Examples
--------
>>> c = corollary1(p1=2.530, a=0.18, omega=2 * 3.141592653589793 / 1.5, K=1.5)
>>> c.certified, round(c.delta, 4)
(True, 0.0486)
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, fields
from functools import lru_cache
from typing import Any

import numpy as np
import scipy.integrate
import sympy as sp

from ..exceptions import CertificationError
from ..model.control_law import SYM, T, corollary1_Q
from ..setup import IssEnvelope, Setup

__all__ = [
    "ConstantPCertificate",
    "Corollary2Bound",
    "eta_dagger",
    "delta_dagger",
    "corollary1",
    "corollary2",
    "corollary1_for_setup",
]

#: Absolute tolerance of the quadrature of mu = int_0^T lambda_min(Q(t)) dt.
QUAD_EPSABS = 1e-13
#: Relative tolerance of that quadrature.
QUAD_EPSREL = 1e-12


def eta_dagger(p1: float, omega: float) -> float:
    """eta_dagger = (1 + sqrt(1 + 4 p1^2 / w^2)) / p1^2 (Corollary 1).

    Parameters
    ----------
    p1 : float
        Velocity damping [1/s].
    omega : float
        Orbit angular frequency [rad/s].

    Returns
    -------
    float
        The paper's choice of P[1, 1].
    """
    return (1.0 + math.sqrt(1.0 + 4.0 * p1**2 / omega**2)) / p1**2


def delta_dagger(p1: float, omega: float) -> float:
    """delta_dagger = (sqrt(w^2 + 4 p1^2) - w) / (2 w) (Corollary 1).

    Parameters
    ----------
    p1 : float
        Velocity damping [1/s].
    omega : float
        Orbit angular frequency [rad/s].

    Returns
    -------
    float
        The largest delta = K a^2 for which Corollary 1 applies.
    """
    return (math.sqrt(omega**2 + 4.0 * p1**2) - omega) / (2.0 * omega)


@lru_cache(maxsize=2)
def _q_function(module: str = "math") -> Callable[..., Any]:
    Q = corollary1_Q()
    args = (T, SYM.p1, SYM.delta, SYM.omega, SYM.eta)
    return sp.lambdify(args, [Q[0, 0], Q[0, 1], Q[1, 1]], module)


def _lambda_min_Q(t: Any, p1: float, delta: float, omega: float, eta: float) -> Any:
    """lambda_min of the symmetric 2x2 Q(t) in closed form (scalar t: math, array t: numpy)."""
    if np.ndim(t):
        q11, q12, q22 = (np.asarray(q) + 0 * t for q in _q_function("numpy")(t, p1, delta, omega, eta))
        return 0.5 * (q11 + q22) - np.hypot(0.5 * (q11 - q22), q12)
    q11, q12, q22 = _q_function()(t, p1, delta, omega, eta)
    return 0.5 * (q11 + q22) - math.hypot(0.5 * (q11 - q22), q12)


@dataclass(frozen=True)
class ConstantPCertificate:
    """Result of Corollary 1 (constant P = [[1, 1/p1], [1/p1, eta]]).

    Attributes
    ----------
    p1, omega, delta, eta : float
        The inputs (delta = K a^2).
    eta_dagger, delta_dagger : float
        Corollary 1's thresholds.
    period : float
        T = pi / omega [s] of A(t).
    mu : float
        int_0^T lambda_min(Q(t)) dt.
    alpha, kappa : float
        The certified rate mu / (T lambda_max(P)) and transient constant.
    lambda_min_P, lambda_max_P, min_lambda_Q : float
        Eigenvalue bounds.
    certified : bool
        True when 0 < delta <= delta_dagger and mu > 0.
    status : str
        The verdict in words.
    """

    p1: float
    omega: float
    delta: float
    eta: float
    eta_dagger: float
    delta_dagger: float
    period: float
    mu: float
    alpha: float
    kappa: float
    lambda_min_P: float
    lambda_max_P: float
    min_lambda_Q: float
    certified: bool
    status: str

    def to_dict(self) -> dict[str, Any]:
        """Every field, JSON-ready.

        Returns
        -------
        dict
            ``{field: value}``; :meth:`from_dict` reads it back.
        """
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ConstantPCertificate:
        """Read back :meth:`to_dict`.

        Parameters
        ----------
        data : mapping
            As :meth:`to_dict` returns it.

        Returns
        -------
        ConstantPCertificate
            Equal to the one written.
        """
        return cls(**{f.name: data[f.name] for f in fields(cls)})


def corollary1(
    p1: float, a: float, omega: float, K: float, eta: float | None = None
) -> ConstantPCertificate:
    """Corollary 1: the constant-P exponential certificate of the orbit.

    Parameters
    ----------
    p1 : float
        Velocity damping [1/s].
    a, omega : float
        Orbit amplitude [m] and angular frequency [rad/s].
    K : float
        Gain of law (8); delta = K a^2.
    eta : float, optional
        Entry P[1, 1]; eta_dagger by default, as in the paper.

    Returns
    -------
    ConstantPCertificate
        ``certified`` only when 0 < delta <= delta_dagger and mu > 0.

    Raises
    ------
    CertificationError
        If an input is not finite and positive, or P is not positive definite.
    """
    for name, v in (("p1", p1), ("a", a), ("omega", omega), ("K", K)):
        if not (math.isfinite(v) and v > 0):
            raise CertificationError(f"Corollary 1 needs {name} > 0 and finite, got {v}")
    delta = K * a**2
    eta_d = eta_dagger(p1, omega)
    eta = eta_d if eta is None else float(eta)
    delta_d = delta_dagger(p1, omega)
    period = math.pi / omega
    P = np.array([[1.0, 1.0 / p1], [1.0 / p1, eta]])
    lam = np.linalg.eigvalsh(P)
    if lam[0] <= 0:
        raise CertificationError(f"P is not positive definite for eta = {eta}; need eta > 1/p1^2")

    def integrand(t: float) -> float:
        return _lambda_min_Q(t, p1, delta, omega, eta)

    # lambda_min(Q) touches 0 where cos(wt) = 0 (t = T/2): split there for accuracy.
    mu = 0.0
    for lo, hi in ((0.0, period / 2), (period / 2, period)):
        val, _err = scipy.integrate.quad(
            integrand, lo, hi, epsabs=QUAD_EPSABS, epsrel=QUAD_EPSREL, limit=200
        )
        mu += val
    min_q = float(np.min(_lambda_min_Q(np.linspace(0.0, period, 2001), p1, delta, omega, eta)))
    alpha = float(mu / (period * lam[1]))
    kappa = math.sqrt(lam[1] / lam[0]) * math.exp(mu / lam[1])
    if not 0 < delta <= delta_d:
        status = (
            f"not certified: delta = K a^2 = {delta:.6g} exceeds delta_dagger = {delta_d:.6g}, "
            "so Corollary 1 does not apply; lower K or a, or try the periodic certificate"
        )
        certified = False
    elif not mu > 0:
        status = f"not certified: mu = {mu:.6g} <= 0"
        certified = False
    else:
        status = (
            f"certified by Corollary 1: 0 < delta = {delta:.6g} <= delta_dagger = {delta_d:.6g}, "
            f"mu = {mu:.6g} > 0, rate alpha = {alpha:.6g}"
        )
        certified = True
    return ConstantPCertificate(
        p1=p1, omega=omega, delta=delta, eta=eta, eta_dagger=eta_d, delta_dagger=delta_d,
        period=period, mu=mu, alpha=alpha, kappa=kappa,
        lambda_min_P=float(lam[0]), lambda_max_P=float(lam[1]), min_lambda_Q=float(min_q),
        certified=certified, status=status,
    )


def corollary1_for_setup(setup: Setup) -> ConstantPCertificate:
    """Corollary 1 on ``setup`` (forward p1, as in the paper).

    Parameters
    ----------
    setup : Setup
        Plant, orbit and gain.

    Returns
    -------
    ConstantPCertificate
        As :func:`corollary1`.
    """
    return corollary1(setup.plant.p1_fwd, setup.orbit.a, setup.orbit.omega, setup.control.K)


@dataclass(frozen=True)
class Corollary2Bound:
    """ISS bound of Corollary 2: limsup ||xi|| <= (kappa K / alpha) (h eps_l + v eps_q + eps_q eps_l).

    Attributes
    ----------
    value : float
        The bound on the asymptotic orbit error.
    disturbance_bound : float
        d_max = K (h eps_l + v eps_q + eps_q eps_l).
    gain : float
        kappa / alpha.
    inputs : dict of str to float
        kappa, alpha, K and the envelope.
    """

    value: float
    disturbance_bound: float
    gain: float
    inputs: dict[str, float]

    def to_dict(self) -> dict[str, Any]:
        """Every field, JSON-ready.

        Returns
        -------
        dict
            ``{field: value}``; :meth:`from_dict` reads it back.
        """
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Corollary2Bound:
        """Read back :meth:`to_dict`.

        Parameters
        ----------
        data : mapping
            As :meth:`to_dict` returns it.

        Returns
        -------
        Corollary2Bound
            Equal to the one written.
        """
        return cls(value=float(data["value"]), disturbance_bound=float(data["disturbance_bound"]),
                   gain=float(data["gain"]), inputs={k: float(v) for k, v in data["inputs"].items()})


def corollary2(kappa: float, alpha: float, K: float, envelope: IssEnvelope) -> Corollary2Bound:
    """Corollary 2's asymptotic bound on the orbit error.

    Parameters
    ----------
    kappa : float
        Transient constant of the exponential certificate.
    alpha : float
        Its rate [1/s].
    K : float
        Gain of law (8).
    envelope : IssEnvelope
        h_max, v_max, eps_q, eps_l.

    Returns
    -------
    Corollary2Bound
        (kappa K / alpha) (h_max eps_l + v_max eps_q + eps_q eps_l).

    Raises
    ------
    CertificationError
        If alpha <= 0 (no exponential certificate to build on).
    """
    if not (math.isfinite(alpha) and alpha > 0):
        raise CertificationError(f"Corollary 2 needs a certified rate alpha > 0, got {alpha}")
    d = envelope.disturbance_bound(K)
    gain = float(kappa / alpha)
    return Corollary2Bound(
        value=float(gain * d),
        disturbance_bound=d,
        gain=gain,
        inputs={"kappa": kappa, "alpha": alpha, "K": K, **asdict(envelope)},
    )
