"""Lifted certificate of a periodic linear system: validated transition matrices over short
steps, and a periodic Lyapunov sequence of the lifted (discrete-time) system, re-checked with
the enclosures' errors.

The period is cut into N steps of length h. On each step, the transition matrix
Phi_i = Phi(t_i + h, t_i) is the Taylor series of the variational equation Phi' = A(t) Phi
about t_i, computed from A's Fourier coefficients (exact derivatives of a trigonometric
polynomial), with a proved bound E_i on everything it leaves out: the series' truncation,
the Taylor remainder of A, and the floating-point error of forming it (a majorant series of
the absolute values). The lifted system x_{i+1} = Phi_i x_i then gets the tight periodic
Lyapunov sequence of :func:`~ebvs_cert.certify.discrete.discrete_certificate` at the rate asked,
and every inequality r^2 P_i - Phi^T P_{i+1} Phi > 0 is re-checked for every Phi within E_i
of the computed one (a perturbation bound), in floating point with its own error bound.

What it proves: ||x(t)|| <= kappa exp(-alpha (t - s)) ||x(s)|| for all t >= s, with
kappa = sqrt(cond P) exp(2 (a + alpha) h), a = sup ||A(t)|| (the steps bound the motion
between step instants). Unlike a smooth P(t), a sequence P_i may span many orders of magnitude
within a period without losing the proof: each step is checked relative to its own matrices.
That is what strongly time-varying systems need (their P(t) spans 8 orders of magnitude, where
the Lyapunov-ODE route runs out of sub-intervals).

Examples
--------
>>> import sympy as sp
>>> from ebvs_cert.certify.ltv import PeriodicSystem
>>> t = sp.Symbol("t")
>>> sys = PeriodicSystem.from_sympy(sp.Matrix([[-0.1 + 3 * sp.cos(t)]]), 2 * sp.pi, t=t)
>>> c = certify_lifted(sys)
>>> c.certified, round(c.alpha / c.exact, 2)
(True, 0.98)
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..exceptions import CertificationError
from .discrete import EPS, discrete_certificate, verify_discrete_certificate
from .discrete import ERROR_FACTOR as ROUNDING
from .fourier import TrigMatrix
from .ltv import FloquetResult, PeriodicSystem, floquet

__all__ = ["LiftedCertificate", "certify_lifted", "validated_transitions"]

#: First rate tried, as a fraction of the exact rate.
DEFAULT_FRACTION = 0.98
#: Smaller fractions tried when the first fails (ill-conditioned monodromies).
FALLBACK_FRACTIONS = (0.96, 0.95, 0.9, 0.8, 0.6)
#: Bound on a h and on (highest harmonic) omega h per step: the series converge fast.
STEP_SIZE = 0.5
#: Terms of the transition matrix's Taylor series per step.
TAYLOR_TERMS = 30
#: Most steps per period.
MAX_STEPS = 20_000


@dataclass(frozen=True)
class LiftedCertificate:
    """The outcome of :func:`certify_lifted`."""

    certified: bool
    """True only with a positive verified margin at every step, enclosure errors included."""
    alpha: float
    """The proved rate [1/s] (NaN when not certified)."""
    exact: float
    """The exact (Floquet) rate [1/s]."""
    kappa: float | None
    """||x(t)|| <= kappa exp(-alpha (t - s)) ||x(s)|| for all t >= s."""
    steps: int
    """Steps of the period (N)."""
    margin: float
    """Smallest verified margin, relative to each step's matrices (> 0 when certified)."""
    enclosure: float
    """Largest proved error bound of a step's transition matrix (2-norm)."""
    status: str
    """What was proved, or why not."""
    P: np.ndarray | None = field(default=None, repr=False, compare=False)
    """(N, n, n) the Lyapunov sequence at the step instants (None when not certified)."""
    seconds: dict[str, float] = field(default_factory=dict, compare=False)
    """Time of each step of the computation [s]."""

    def to_dict(self) -> dict[str, Any]:
        """The certificate's numbers as plain data (without the matrices).

        Returns
        -------
        dict
        """
        return {"route": "lifted", "certified": self.certified, "alpha": self.alpha, "exact": self.exact,
                "fraction": self.alpha / self.exact if self.certified else None, "kappa": self.kappa,
                "steps": self.steps, "margin": self.margin, "enclosure": self.enclosure,
                "status": self.status, "seconds": self.seconds}


def _a_taylor(trig: TrigMatrix, w: float, t0: np.ndarray, J: int) -> np.ndarray:
    """A_j = A^(j)(t0) / j!, j < J, at each start t0 of A(t) = trig(w t): (len(t0), J, n, n)
    (the derivatives of cos and sin in closed form)."""
    d = trig.degree
    out = np.zeros((len(t0), J, *trig.c0.shape))
    out[:, 0] = trig.c0
    if d == 0:
        return out
    k = np.arange(1, d + 1)
    c, s = np.cos(np.outer(t0, k * w)), np.sin(np.outer(t0, k * w))  # (N, d)
    # d^j/dt^j of cos(k w t) is (k w)^j times cos, -sin, -cos, sin (j mod 4); of sin: sin, cos, -sin, -cos
    cyc_c = (c, -s, -c, s)
    cyc_s = (s, c, -s, -c)
    fact = 1.0
    for j in range(J):
        if j > 0:
            fact *= j
        scale = (k * w) ** j / fact
        out[:, j] += np.einsum("Nk,kij->Nij", scale * cyc_c[j % 4], trig.cos)
        out[:, j] += np.einsum("Nk,kij->Nij", scale * cyc_s[j % 4], trig.sin)
    return out


def _steps(trig: TrigMatrix, w: float, t0: np.ndarray, h: float, a_sup: float, K: int
           ) -> tuple[np.ndarray, np.ndarray]:
    """Phi(t0 + h, t0) for every start t0 by its Taylor series, and a proved bound on each
    one's error (2-norm)."""
    n = trig.c0.shape[0]
    N = len(t0)
    J = K
    Aj = _a_taylor(trig, w, t0, J)
    absA = np.abs(Aj)
    Phi = np.zeros((N, K + 1, n, n))
    maj = np.zeros((N, K + 1, n, n))  # entrywise majorants |A_j| |Phi_m| (the rounding's scale)
    Phi[:, 0] = np.eye(n)
    maj[:, 0] = np.eye(n)
    for k in range(K):  # (k + 1) Phi_{k+1} = sum_{j <= k} A_j Phi_{k-j}
        top = min(k, J - 1) + 1
        Phi[:, k + 1] = np.einsum("Njab,Njbc->Nac", Aj[:, :top], Phi[:, k::-1][:, :top]) / (k + 1)
        maj[:, k + 1] = np.einsum("Njab,Njbc->Nac", absA[:, :top], maj[:, k::-1][:, :top]) / (k + 1)
    hp = h ** np.arange(K + 1)
    out = np.einsum("k,Nkij->Nij", hp, Phi)
    fro = np.sqrt(np.sum(Phi * Phi, axis=(2, 3)))  # (N, K + 1)
    a_n = np.sqrt(np.sum(Aj * Aj, axis=(2, 3)))    # (N, J)
    # defect of the truncated series: the products A_j Phi_m with j + m >= K, and A's remainder
    jj, mm = np.meshgrid(np.arange(J), np.arange(K + 1), indexing="ij")
    weight = np.where(jj + mm >= K, h ** (jj + mm), 0.0)
    defect = np.einsum("Nj,Nm,jm->N", a_n, fro, weight)
    d = trig.degree
    size = fro @ hp  # >= ||Phi(s)|| of the series for s <= h
    if d:
        amp = np.abs(trig.cos).sum(axis=(1, 2)) + np.abs(trig.sin).sum(axis=(1, 2))  # per harmonic, >= Fro
        x = np.arange(1, d + 1) * w * h
        tail = float(np.sum(amp * x ** J / math.factorial(J) * np.exp(x)))
        # the computed A_j carry rounding errors: a perturbed A, bounded by the same majorant
        a_round = ROUNDING * (d + 4) * EPS * float(np.sum(amp * np.exp(x)))
        defect = defect + (tail + a_round) * size
    grow = math.exp(a_sup * h)  # ||R(s)|| <= int_0^s exp(a (s - tau)) ||defect(tau)|| dtau
    trunc = h * grow * defect
    # rounding of the recursion and of the sum: residuals of each Phi_k, integrated as above
    scale = np.sqrt(np.sum(np.einsum("k,Nkij->Nij", hp, maj) ** 2, axis=(1, 2)))
    rounding = grow * ROUNDING * (n + K + 2) * EPS * scale
    return out, trunc + rounding


def validated_transitions(sys: PeriodicSystem, steps: int | None = None, terms: int = TAYLOR_TERMS
                          ) -> tuple[np.ndarray, np.ndarray, float]:
    """The period's step transition matrices with proved error bounds.

    Parameters
    ----------
    sys : PeriodicSystem
        A(t) must be a trigonometric polynomial (``sys.trig``), without breakpoints.
    steps : int, optional
        Steps N of the period (default: a h and the highest harmonic's omega h below
        :data:`STEP_SIZE`).
    terms : int
        Terms of each step's Taylor series.

    Returns
    -------
    tuple
        (Phi (N, n, n), E (N,) the proved bounds ||Phi_true - Phi||_2 <= E_i, a the bound on
        sup_t ||A(t)||_2).

    Raises
    ------
    CertificationError
        If A(t) is not a trigonometric polynomial or the step count is out of range.
    """
    if sys.trig is None or sys.breakpoints:
        raise CertificationError("the lifted route needs A(t) as a trigonometric polynomial without breakpoints")
    trig, T = sys.trig, sys.period
    w = 2 * math.pi / T
    absA = np.abs(trig.c0) + np.abs(trig.cos).sum(axis=0) + np.abs(trig.sin).sum(axis=0)
    a_sup = float(np.linalg.norm(absA, 2)) * (1 + 1e-12)  # ||A(t)||_2 <= || |A(t)| ||_2 <= this
    if steps is None:
        h_max = STEP_SIZE / max(a_sup, trig.degree * w, 1e-12)
        steps = max(4, math.ceil(T / h_max))
    if not 1 <= steps <= MAX_STEPS:
        raise CertificationError(f"steps must be in [1, {MAX_STEPS}], got {steps}")
    h = T / steps
    Phi, E = _steps(trig, w, h * np.arange(steps), h, a_sup, terms)
    return Phi, E, a_sup


def _attempt(Phi: np.ndarray, E: np.ndarray, h: float, a_sup: float, target: float, exact: float
             ) -> tuple[bool, float, float | None, np.ndarray | None, str]:
    dc = discrete_certificate(list(Phi), h, target)
    if dc.P is None:
        return False, -math.inf, None, None, dc.status
    r = math.exp(-target * h)
    margin = verify_discrete_certificate(list(Phi), dc.P, r, enclosure=E)
    if not margin > 0:
        return False, margin, None, None, (f"the re-check with the enclosures left margin {margin:.3g} <= 0 "
                                           f"(largest enclosure {float(E.max()):.3g})")
    lam = np.linalg.eigvalsh(dc.P)
    kappa = math.sqrt(float(lam[:, -1].max()) / float(lam[:, 0].min())) * math.exp(2 * (a_sup + target) * h)
    return True, margin, kappa, dc.P, ""


def certify_lifted(sys: PeriodicSystem, alpha: float | None = None, fraction: float = DEFAULT_FRACTION,
                   floquet_result: FloquetResult | None = None, steps: int | None = None,
                   progress: Callable[[str], None] | None = None) -> LiftedCertificate:
    """Prove exponential stability through the lifted system, with validated transition matrices.

    Parameters
    ----------
    sys : PeriodicSystem
        The system; A(t) must be a trigonometric polynomial (``sys.trig``).
    alpha : float, optional
        The rate to prove [1/s]; by default ``fraction`` of the exact rate, then the smaller
        :data:`FALLBACK_FRACTIONS`.
    fraction : float
        The first rate tried, as a fraction of the exact rate, in (0, 1).
    floquet_result : FloquetResult, optional
        The system's Floquet analysis, if already computed.
    steps : int, optional
        Steps of the period (see :func:`validated_transitions`).
    progress : callable, optional
        Called with a short text after each attempt.

    Returns
    -------
    LiftedCertificate
        ``certified`` only with a positive margin at every step, the enclosures included.

    Raises
    ------
    CertificationError
        If ``fraction`` is not in (0, 1).
    """
    t0 = time.perf_counter()
    if not 0.0 < fraction < 1.0:
        raise CertificationError(f"fraction must be in (0, 1), got {fraction}")
    fl = floquet_result or floquet(sys)
    exact = fl.rate

    def refused(why: str, n: int = 0, enc: float = math.nan, margin: float = -math.inf) -> LiftedCertificate:
        return LiftedCertificate(False, math.nan, exact, None, n, margin, enc, f"not certified: {why}",
                                 seconds={"total": time.perf_counter() - t0})

    if sys.trig is None or sys.breakpoints:
        return refused("the lifted route needs A(t) as a trigonometric polynomial without breakpoints "
                       "(its Taylor series come from the Fourier coefficients)")
    if not (math.isfinite(exact) and exact > 0):
        return refused(f"the system is not exponentially stable (exact rate {exact:.6g}/s)")
    Phi, E, a_sup = validated_transitions(sys, steps)
    N = Phi.shape[0]
    h = sys.period / N
    enc = float(E.max())
    sec = {"floquet": fl.seconds, "transitions": time.perf_counter() - t0}
    if alpha is not None:
        if not (math.isfinite(alpha) and 0 < alpha < exact):
            return refused(f"alpha = {alpha:.6g}/s is not in (0, exact rate {exact:.6g}/s)", N, enc)
        targets = [float(alpha)]
    else:
        targets = [f * exact for f in (fraction, *FALLBACK_FRACTIONS) if f <= fraction]
    failed: list[str] = []
    why, margin = "", -math.inf
    for target in targets:
        ok, margin, kappa, P, why = _attempt(Phi, E, h, a_sup, target, exact)
        if progress:
            progress(f"alpha {target:.6g}/s: {'proved' if ok else why}")
        if ok:
            tried = f" (not provable at {', '.join(failed)} of the exact rate)" if failed else ""
            status = (f"certified: rate {target:.6g}/s for every t ({target / exact:.4f} of the exact rate "
                      f"{exact:.6g}/s), kappa {kappa:.4g}; lifted over {N} steps with validated transition "
                      f"matrices (largest enclosure {enc:.2g}), verified margin {margin:.2g}{tried}")
            return LiftedCertificate(True, target, exact, kappa, N, margin, enc, status, P,
                                     {**sec, "total": time.perf_counter() - t0})
        failed.append(f"{target / exact:.2f}")
    out = refused(f"at {', '.join(failed)} of the exact rate: {why}", N, enc, margin)
    return dataclasses.replace(out, seconds={**sec, "total": time.perf_counter() - t0})
