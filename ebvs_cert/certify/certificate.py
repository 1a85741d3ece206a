"""The periodic Lyapunov certificate P(t) and its verification, independent of the solver.

A :class:`LyapunovCertificate` is what :mod:`ebvs_cert.certify.lyapunov`'s SDP returns
after :func:`verify_lyapunov` has checked it: (1) on a dense theta grid against A(t)
evaluated from the system itself, and (2) for every t, by the Gram residual
lambda_min(L) >= margin + (1 + m) lambda_min(X) - sum ||R_q|| (or, for a P from
elsewhere, a Lipschitz bound between grid points). ``cert.P(t)`` takes seconds.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import cvxpy as cp
import numpy as np

from ..exceptions import CertificationError
from .fourier import TrigMatrix
from .ltv import PeriodicSystem, require_trig
from .trigsdp import TrigPoly, gram_lower_bound

__all__ = ["LyapunovCertificate", "periodic_matrix", "solve_status", "decay_poly", "verify_lyapunov",
           "VERIFY_GRID", "SOLVER", "SOLVER_OPTIONS", "system_on_grid"]

#: Points per period of the independent grid verification.
VERIFY_GRID = 4096
#: The SDP solver cvxpy calls.
SOLVER = "CLARABEL"
#: Its options: one thread. Our SDPs are small (Gram sides up to ~50); on them clarabel's
#: two-thread factorisation was 10-20 % slower than one thread on this 2-core machine and no
#: faster on the largest allowed, and parallel maps run one solve per core anyway.
SOLVER_OPTIONS: dict[str, Any] = {"max_threads": 1}


def periodic_matrix(P: TrigMatrix | None, period: float, t: Any) -> np.ndarray:
    """P at times t [s] of a polynomial P(theta) in theta = 2 pi t / T.

    Parameters
    ----------
    P : TrigMatrix or None
        The polynomial in theta (None: no certificate).
    period : float
        T [s] (pi / omega for the paper's orbit, so theta = 2 omega t).
    t : float or array_like
        Times [s].

    Returns
    -------
    numpy.ndarray
        P(t), shape (n, n) for a scalar t, (len(t), n, n) for an array.

    Raises
    ------
    CertificationError
        If ``P`` is None.
    """
    if P is None:
        raise CertificationError("no P(t): the SDP returned no solution")
    return P(2 * math.pi * np.asarray(t, dtype=float) / period)


def _optional(v: Any) -> float | None:
    return None if v is None else float(v)


@dataclass(frozen=True)
class LyapunovCertificate:
    """Result of one periodic-Lyapunov SDP at a fixed rate, after verification.

    ``cert.P(t)`` is the certified P at time t [s]; ``P_theta`` holds its coefficients in
    theta = 2 pi t / T. Along every solution, ||x(t)|| <= kappa e^{-rate (t - s)} ||x(s)||.

    Attributes
    ----------
    certified : bool
        True only when the solver said optimal and both independent checks passed.
    rate : float
        The rate alpha [1/s] asked for.
    degree : int
        Degree of P(theta).
    kappa, gamma : float or None
        Transient constant sqrt(p_max / p_min) and the SDP's bound P <= gamma I.
    solver_status : str
        cvxpy's status ("optimal", "infeasible", ...) or "given" / "skipped".
    margin_grid, margin_gram, margin_lipschitz : float or None
        Verified lower bounds of the decay inequality (grid; Gram proof; Lipschitz proof).
    p_min, p_max : float or None
        Proved bounds on the eigenvalues of P(t).
    solve_seconds, verify_seconds : float
        Times taken.
    status : str
        The verdict in words.
    P_theta : TrigMatrix or None
        P as a polynomial in theta.
    period : float
        T [s] of the system.
    """

    certified: bool
    rate: float
    degree: int
    kappa: float | None
    gamma: float | None
    solver_status: str
    margin_grid: float | None
    margin_gram: float | None
    p_min: float | None
    p_max: float | None
    solve_seconds: float
    verify_seconds: float
    status: str
    P_theta: TrigMatrix | None = field(default=None, repr=False)
    period: float = 1.0
    margin_lipschitz: float | None = None

    def P(self, t: Any) -> np.ndarray:
        """The certified P(t) at times t in seconds.

        Parameters
        ----------
        t : float or array_like
            Times [s].

        Returns
        -------
        numpy.ndarray
            Shape (n, n) for a scalar t, (len(t), n, n) for an array.

        Raises
        ------
        CertificationError
            If the SDP returned no P.
        """
        return periodic_matrix(self.P_theta, self.period, t)

    def P_of_t(self, t: Any) -> np.ndarray:
        """Same as :meth:`P` (kept for existing callers).

        Parameters
        ----------
        t : float or array_like
            Times [s].

        Returns
        -------
        numpy.ndarray
            P(t), shape (..., n, n).
        """
        return self.P(t)

    def to_dict(self) -> dict[str, Any]:
        """The certificate as plain numbers and lists, JSON-ready.

        Returns
        -------
        dict
            Every field; ``P_theta`` as coefficient lists (None without a solution).
        """
        return {
            "certified": self.certified,
            "rate": self.rate,
            "degree": self.degree,
            "kappa": self.kappa,
            "gamma": self.gamma,
            "solver_status": self.solver_status,
            "margin_grid": self.margin_grid,
            "margin_gram": self.margin_gram,
            "margin_lipschitz": self.margin_lipschitz,
            "p_min": self.p_min,
            "p_max": self.p_max,
            "solve_seconds": self.solve_seconds,
            "verify_seconds": self.verify_seconds,
            "status": self.status,
            "period": self.period,
            "P_theta": None if self.P_theta is None else self.P_theta.to_dict(),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> LyapunovCertificate:
        """Read back :meth:`to_dict`.

        Parameters
        ----------
        data : mapping
            As :meth:`to_dict` returns it.

        Returns
        -------
        LyapunovCertificate
            Equal to the one written.
        """
        P = data.get("P_theta")
        return cls(
            certified=bool(data["certified"]), rate=float(data["rate"]), degree=int(data["degree"]),
            kappa=_optional(data["kappa"]), gamma=_optional(data["gamma"]),
            solver_status=str(data["solver_status"]), margin_grid=_optional(data["margin_grid"]),
            margin_gram=_optional(data["margin_gram"]), p_min=_optional(data["p_min"]),
            p_max=_optional(data["p_max"]), solve_seconds=float(data["solve_seconds"]),
            verify_seconds=float(data["verify_seconds"]), status=str(data["status"]),
            P_theta=None if P is None else TrigMatrix.from_dict(P), period=float(data.get("period", 1.0)),
            margin_lipschitz=_optional(data.get("margin_lipschitz")),
        )


def solve_status(problem: cp.Problem, options: Mapping[str, Any] | None = None) -> str:
    """Solve with clarabel and report the status as text.

    cvxpy's warning on inaccurate solutions is silenced: the status says it, and the
    callers turn anything but "optimal" into "not certified".

    Parameters
    ----------
    problem : cvxpy.Problem
        The compiled problem.
    options : mapping, optional
        clarabel's settings (default :data:`SOLVER_OPTIONS`).

    Returns
    -------
    str
        "optimal", "infeasible", "optimal_inaccurate", "solver_error: ...".
    """
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Solution may be inaccurate")
            problem.solve(solver=SOLVER, **(SOLVER_OPTIONS if options is None else options))
        return str(problem.status)
    except cp.error.SolverError as exc:
        return f"solver_error: {exc}"


def decay_poly(A: TrigPoly, P: TrigPoly, w: float, alpha: Any) -> TrigPoly:
    """-(A^T P + P A + w dP/dtheta + 2 alpha P): the decay inequality's left side.

    Parameters
    ----------
    A, P : TrigPoly
        A(theta) and P(theta).
    w : float
        d theta / dt = 2 pi / T.
    alpha : float or cvxpy.Parameter
        The rate.

    Returns
    -------
    TrigPoly
        L(theta); the certificate needs L >= margin I for every theta.
    """
    return -(A.T() @ P + P @ A + P.derivative().scale(w) + P.scale(2 * alpha))


#: Times at which a vectorised evaluation of A(t) is compared with one-at-a-time calls.
_SPOT_CHECKS = 5
#: Agreement asked of those comparisons (relative to the size of A).
_SPOT_RTOL = 1e-12


def system_on_grid(sys: PeriodicSystem, times: np.ndarray) -> np.ndarray:
    """A(t) at ``times`` from the system's own callable ``sys.A``, never from its trig coefficients.

    One call on the whole array when the callable broadcasts (shape (len(times), n, n), equal to
    one-at-a-time calls at a few spread times); otherwise, or if anything differs, point by point.
    The independent side of every grid verification (``PeriodicSystem.A_grid`` uses the
    Fourier coefficients when the system has them).

    Parameters
    ----------
    sys : PeriodicSystem
        The system.
    times : numpy.ndarray
        Times [s].

    Returns
    -------
    numpy.ndarray
        Shape (len(times), n, n).
    """
    n, N = sys.n, len(times)
    evaluate: Callable[[Any], Any] = sys.A  # documented for one time; tried on the whole array
    Ag: np.ndarray | None = None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            probe = times[:2]  # a cheap first try: most callables that fail, fail here
            if np.shape(evaluate(probe)) == (len(probe), n, n):
                Ag = np.asarray(evaluate(times), dtype=np.float64)
    except Exception:  # a callable written for one time at a time: evaluate it that way
        Ag = None
    if Ag is not None and Ag.shape == (N, n, n) and np.all(np.isfinite(Ag)):
        spots = np.unique(np.linspace(0, N - 1, _SPOT_CHECKS).astype(int))
        ref = np.stack([sys.A(times[i]) for i in spots])
        scale = 1.0 + float(np.abs(ref).max())
        if np.allclose(Ag[spots], ref, rtol=0.0, atol=_SPOT_RTOL * scale):
            return Ag
    return np.stack([sys.A(tt) for tt in times])


def verify_lyapunov(
    sys: PeriodicSystem, P: TrigPoly, alpha: float, degree: int | None = None,
    margin: float = 0.0, gamma: float | None = None,
    grams: Mapping[str, tuple[np.ndarray, int]] | None = None,
    solver_status: str = "given", solve_seconds: float = 0.0, n_grid: int = VERIFY_GRID,
) -> LyapunovCertificate:
    """Check a periodic P(theta) independently of the solver.

    Two routes, both must give a positive margin:

    * grid: A(t) evaluated from ``sys.A`` itself (not from the trig coefficients
      the SDP used) at ``n_grid`` points per period; ``margin_grid`` is the
      minimum eigenvalue of -(Pdot + A^T P + P A + 2 alpha P) there;
    * proof for every t: with the solver's Gram matrices X, lambda_min(L(theta))
      >= margin + (1 + m) lambda_min(X) - sum_q ||L_q - G_q(X)||_2 (``margin_gram``);
      without them (a P from elsewhere), the grid minimum less a Lipschitz bound
      times half the grid spacing (``margin_lipschitz``) stands in for it.

    kappa = sqrt(p_max / p_min) uses the proved bounds on the eigenvalues of P.

    Parameters
    ----------
    sys : PeriodicSystem
        The system (with exact Fourier coefficients).
    P : TrigPoly
        Numeric P(theta).
    alpha : float
        The rate [1/s].
    degree : int, optional
        Reported degree (P's own by default).
    margin : float
        The margin the SDP asked for.
    gamma : float, optional
        The SDP's bound P <= gamma I (needed with ``grams``).
    grams : mapping, optional
        ``{"dec": (X, m), "low": (X, m), "up": (X, m)}``: the solver's Gram matrices.
    solver_status : str
        The solver's status ("given" for a P from elsewhere).
    solve_seconds : float
        Reported solve time.
    n_grid : int
        Points per period of the grid check.

    Returns
    -------
    LyapunovCertificate
        ``certified`` when every margin is positive and P is positive definite.
    """
    t0 = time.perf_counter()
    n = sys.n
    Pm = P.to_trig_matrix()
    w = 2 * math.pi / sys.period
    theta = np.arange(n_grid) * (2 * math.pi / n_grid)
    Pg = Pm(theta)
    dPg = P.derivative().to_trig_matrix()(theta) * w
    Ag = system_on_grid(sys, theta / w)
    Lg = -(np.transpose(Ag, (0, 2, 1)) @ Pg + Pg @ Ag + dPg + 2 * alpha * Pg)
    Lg = 0.5 * (Lg + np.transpose(Lg, (0, 2, 1)))
    margin_grid = float(np.linalg.eigvalsh(Lg)[:, 0].min())
    lam_P = np.linalg.eigvalsh(0.5 * (Pg + np.transpose(Pg, (0, 2, 1))))
    A_trig = TrigPoly.from_trig_matrix(require_trig(sys))
    L = decay_poly(A_trig, P, w, alpha)
    h = math.pi / n_grid  # half spacing in theta
    margin_lip = margin_grid - L.to_trig_matrix().derivative_norm_bound() * h
    lipP = Pm.derivative_norm_bound() * h
    p_min = float(lam_P[:, 0].min() - lipP)
    p_max = float(lam_P[:, -1].max() + lipP)
    margin_gram = None
    if grams is not None:
        if gamma is None:
            raise CertificationError("verify_lyapunov: Gram matrices need the SDP's gamma")
        I = np.eye(n)
        polys = {"dec": L.add_constant(-margin * I), "low": P.add_constant(-I),
                 "up": (-P).add_constant(gamma * I)}
        lb = {}
        for key, (X, m) in grams.items():
            lb[key] = gram_lower_bound(polys[key], X, m, n)
        margin_gram = margin + lb["dec"]
        p_min = max(p_min, 1.0 + lb["low"])   # P - I >= lb["low"] for every theta
        p_max = min(p_max, gamma - lb["up"])  # gamma I - P >= lb["up"] for every theta
    verify_s = time.perf_counter() - t0
    proof = margin_gram if margin_gram is not None else margin_lip
    ok_grid = math.isfinite(margin_grid) and margin_grid > 0
    ok_proof = math.isfinite(proof) and proof > 0
    ok_P = p_min > 0
    certified = ok_grid and ok_proof and ok_P and solver_status in (cp.OPTIMAL, "given")
    kappa = math.sqrt(p_max / p_min) if ok_P else None
    proof_name = "Gram" if margin_gram is not None else "Lipschitz"
    if certified:
        status = (f"certified: rate alpha = {alpha:.6g} with P(t) of degree {degree}, verified "
                  f"margins: grid {margin_grid:.3g} > 0, {proof_name} (every t) {proof:.3g} > 0; "
                  f"kappa = {kappa:.6g}")
    else:
        reasons = []
        if solver_status not in (cp.OPTIMAL, "given"):
            reasons.append(f"solver status {solver_status}")
        if not ok_grid:
            reasons.append(f"grid margin {margin_grid:.3g} <= 0")
        if not ok_proof:
            reasons.append(f"{proof_name} margin {proof:.3g} <= 0")
        if not ok_P:
            reasons.append("P(t) not verified positive definite")
        status = f"not certified at alpha = {alpha:.6g}: verification failed ({', '.join(reasons)})"
    return LyapunovCertificate(
        certified=certified, rate=float(alpha), degree=degree if degree is not None else P.degree,
        kappa=kappa, gamma=gamma, solver_status=solver_status, margin_grid=margin_grid,
        margin_gram=margin_gram, p_min=p_min, p_max=p_max, solve_seconds=solve_seconds,
        verify_seconds=verify_s, status=status, P_theta=Pm, period=sys.period,
        margin_lipschitz=float(margin_lip),
    )
