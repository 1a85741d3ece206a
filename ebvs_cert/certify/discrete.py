"""Discrete-time periodic systems z_{k+1} = A_k z_k: exact rate and a tight Lyapunov certificate.

The lifted monodromy M = A_{N-1} ... A_0 gives the exact rate per period. A certificate
at a contraction factor r per step (rate alpha = -ln r / dt) is a periodic sequence
P_0 .. P_{N-1} (P_N = P_0) with P_k > 0 and A_k^T P_{k+1} A_k <= r^2 P_k. One exists
if and only if rho(M) < r^N, and the sequence

    P_k = sum_{j >= 0} Phi~(k + j, k)^T Q Phi~(k + j, k),   A~_k = A_k / r,

is one (tight by construction): P_0 solves the discrete Lyapunov equation of the
scaled monodromy, the others follow by the backward recursion
P_k = A~_k^T P_{k+1} A~_k + Q. Nothing is called certified on the construction's
word: :func:`verify_discrete_certificate` re-evaluates every inequality and demands
a smallest eigenvalue above a bound on the floating-point error of the check itself.

Examples
--------
>>> A = [np.array([[0.5, 1.0], [0.0, 0.5]])] * 4
>>> round(discrete_rate(A, dt=1.0), 6)    # rho(M) = 0.5^4
0.693147
>>> c = discrete_certificate(A, dt=1.0, alpha=0.6)
>>> c.certified
True
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..ckernels import address
from ..exceptions import CertificationError, ConfigError
from .kernels import library

__all__ = ["solve_stein", "discrete_monodromy", "discrete_rate", "DiscreteCertificate", "discrete_certificate",
           "verify_discrete_certificate", "max_discrete_rate"]

#: Unit round-off of float64.
EPS = float(np.finfo(float).eps)
#: Safety factor on the floating-point error bound of a checked inequality.
ERROR_FACTOR = 64.0
#: Fractions of the exact rate tried, largest first, by :func:`max_discrete_rate`.
RATE_FRACTIONS = (0.999, 0.995, 0.99, 0.98, 0.97, 0.95, 0.9, 0.8, 0.5)


def discrete_monodromy(As: Sequence[np.ndarray]) -> np.ndarray:
    """The product A_{N-1} ... A_1 A_0 over one period.

    Parameters
    ----------
    As : sequence of numpy.ndarray
        The N matrices of one period, in time order.

    Returns
    -------
    numpy.ndarray
    """
    return _monodromy(_stack(As), 1.0)


def _stack(As: Sequence[np.ndarray]) -> np.ndarray:
    """The period's matrices as one C-contiguous (N, n, n) float64 array."""
    try:
        raw = np.asarray(As)
    except ValueError as exc:  # matrices of different sizes
        raise ConfigError(f"expected N >= 1 square matrices of one size ({exc})") from exc
    if np.iscomplexobj(raw):
        raise ConfigError("expected real matrices, got complex ones")
    try:
        A = np.require(raw, dtype=float, requirements=["C", "A"])
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"expected N >= 1 square matrices of one size ({exc})") from exc
    if A.ndim != 3 or A.shape[1] != A.shape[2] or A.shape[0] < 1:
        raise ConfigError(f"expected N >= 1 square matrices of one size, got an array of shape {A.shape}")
    return A


def _monodromy(A: np.ndarray, r: float) -> np.ndarray:
    """A_{N-1} ... A_0 / r^N (compiled: :file:`kernels.c`)."""
    N, n, _ = A.shape
    M = np.empty((n, n))
    work = np.empty(n * n)  # held until the call returns: C writes into it
    library().ebvs_monodromy(address(A, "A", np.float64), N, n, float(r), int(M.ctypes.data), int(work.ctypes.data))
    return M


def discrete_rate(As: Sequence[np.ndarray], dt: float) -> float:
    """Exact exponential rate -ln rho(M) / (N dt) of the periodic system.

    Parameters
    ----------
    As : sequence of numpy.ndarray
        The N matrices of one period.
    dt : float
        Time of one step [s].

    Returns
    -------
    float
        The rate [1/s]; +inf when the monodromy is nilpotent, negative when unstable.
    """
    rho = float(np.max(np.abs(np.linalg.eigvals(discrete_monodromy(As)))))
    return math.inf if rho == 0 else -math.log(rho) / (len(As) * dt)


@dataclass(frozen=True)
class DiscreteCertificate:
    """A periodic sequence P_k proving A_k^T P_{k+1} A_k <= r^2 P_k, or the reason there is none."""

    certified: bool
    """True only when every inequality was re-checked with a positive margin."""
    alpha: float
    """The rate [1/s] the sequence proves (r = exp(-alpha dt))."""
    dt: float
    """Time of one step [s]."""
    P: np.ndarray | None
    """(N, n, n) the sequence P_0 .. P_{N-1}, normalised to min eigenvalue 1."""
    margin: float
    """Smallest (eigenvalue - floating-point error bound) over all checks, relative."""
    kappa: float
    """sqrt(max lambda_max(P_k) / min lambda_min(P_k)): ||z_k|| <= kappa r^(k-j) ||z_j||."""
    status: str
    """What was proved, or why not."""

    def P_at(self, k: int) -> np.ndarray:
        """The certificate's matrix at step k (periodic in k).

        Parameters
        ----------
        k : int
            Step index.

        Returns
        -------
        numpy.ndarray
        """
        if self.P is None:
            raise CertificationError(f"no certificate: {self.status}")
        return self.P[k % len(self.P)]

    def to_dict(self) -> dict[str, Any]:
        """The certificate as plain data (the P sequence left out: see ``P``).

        Returns
        -------
        dict
        """
        return {"certified": self.certified, "alpha": self.alpha, "dt": self.dt, "margin": self.margin,
                "kappa": self.kappa, "steps": None if self.P is None else len(self.P), "status": self.status}


def verify_discrete_certificate(As: Sequence[np.ndarray], P: np.ndarray, r: float,
                                enclosure: np.ndarray | None = None) -> float:
    """Re-check every inequality of a discrete periodic certificate.

    Parameters
    ----------
    As : sequence of numpy.ndarray
        The N matrices of one period.
    P : numpy.ndarray
        (N, n, n) the candidate sequence.
    r : float
        Contraction factor per step.
    enclosure : numpy.ndarray, optional
        (N,) bounds E_k on ||A_true,k - A_k||_2 (validated transition matrices): each inequality
        is then checked for every matrix within E_k of A_k, by the perturbation bound
        ||X^T P X - A^T P A|| <= (2 ||A|| + E) E ||P||.

    Returns
    -------
    float
        The smallest margin, relative to the size of the matrices checked: for each k,
        lambda_min(P_k) and lambda_min(r^2 P_k - A_k^T P_{k+1} A_k) minus a bound on the
        floating-point error of forming and checking them (and on the enclosure's
        perturbation). Positive means proved.
    """
    A = np.asarray(As, float)
    n = A.shape[1]
    Pk = np.asarray(P, float)
    Pk = 0.5 * (Pk + Pk.transpose(0, 2, 1))
    Pn = np.roll(Pk, -1, axis=0)  # P_{k+1}, P_N = P_0
    R = r * r * Pk - A.transpose(0, 2, 1) @ Pn @ A
    R = 0.5 * (R + R.transpose(0, 2, 1))
    # Frobenius norms bound the spectral ones: a valid (if larger) floating-point error bound
    fro = lambda M: np.sqrt(np.sum(M * M, axis=(1, 2)))  # noqa: E731
    scale = fro(A) ** 2 * fro(Pn) + r * r * fro(Pk)
    err = ERROR_FACTOR * n * EPS * scale
    if enclosure is not None:
        E = np.asarray(enclosure, float)
        perturb = (2 * fro(A) + E) * E * fro(Pn)
    else:
        perturb = 0.0
    lam_P = np.linalg.eigvalsh(Pk)[:, 0]
    lam_R = np.linalg.eigvalsh(R)[:, 0]
    return float(min(np.min((lam_P - err) / fro(Pk)), np.min((lam_R - err - perturb) / scale)))


def discrete_certificate(As: Sequence[np.ndarray], dt: float, alpha: float, Q: np.ndarray | None = None
                         ) -> DiscreteCertificate:
    """The tight periodic Lyapunov sequence at rate ``alpha``, verified.

    Parameters
    ----------
    As : sequence of numpy.ndarray
        The N matrices of one period.
    dt : float
        Time of one step [s].
    alpha : float
        The rate to prove [1/s]; must be below the exact rate.
    Q : numpy.ndarray, optional
        The weight of the construction (identity by default).

    Returns
    -------
    DiscreteCertificate
        ``certified`` is True only with a positive verified margin.
    """
    if not (math.isfinite(alpha) and math.isfinite(dt) and dt > 0):
        raise CertificationError(f"alpha and dt must be finite (dt > 0), got {alpha}, {dt}")
    A = _stack(As)
    N, n, _ = A.shape
    Q = np.eye(n) if Q is None else np.ascontiguousarray(Q, dtype=float)
    address(Q, "Q", np.float64, shape=(n, n))
    r = math.exp(-alpha * dt)
    M = _monodromy(A, r)  # of the scaled matrices A_k / r
    rho = float(np.max(np.abs(np.linalg.eigvals(M))))

    def fail(why: str) -> DiscreteCertificate:
        return DiscreteCertificate(False, alpha, dt, None, -math.inf, math.inf, f"not certified at {alpha:.6g}/s: {why}")

    if not rho < 1.0:
        return fail(f"the scaled monodromy has spectral radius {rho:.6g} >= 1 (alpha is not below the exact rate)")
    # the construction (compiled; its proof is verify_discrete_certificate's re-check in numpy):
    # W = sum_k Phi~_k^T Q Phi~_k over the period, P_0 from the Stein equation of the scaled
    # monodromy, then P_k = A~_k^T P_{k+1} A~_k + Q backwards
    lib, work = library(), np.empty(4 * n * n)
    W = np.empty((n, n))
    lib.ebvs_gramian(int(A.ctypes.data), N, n, r, int(Q.ctypes.data), int(W.ctypes.data), int(work.ctypes.data))
    try:
        P0 = np.ascontiguousarray(solve_stein(M.T, W))
    except (np.linalg.LinAlgError, ValueError) as exc:
        return fail(f"the discrete Lyapunov equation could not be solved ({exc})")
    P = np.empty((N, n, n))
    lib.ebvs_backward_sequence(int(A.ctypes.data), N, n, r, int(Q.ctypes.data), int(P0.ctypes.data),
                               int(P.ctypes.data), int(work.ctypes.data))
    if not np.all(np.isfinite(P)):
        return fail("the sequence overflowed")
    lam = np.linalg.eigvalsh(P)  # (N, n), ascending per step: one stacked call
    lo, hi = float(lam[:, 0].min()), float(lam[:, -1].max())
    if not lo > 0:
        return fail("the constructed sequence is not positive definite (ill-conditioned monodromy)")
    P /= lo
    margin = verify_discrete_certificate(As, P, r)
    kappa = math.sqrt(hi / lo)
    if not margin > 0:
        return DiscreteCertificate(False, alpha, dt, None, margin, kappa,
                                   f"not certified at {alpha:.6g}/s: the re-check left margin {margin:.3g} <= 0")
    return DiscreteCertificate(True, alpha, dt, P, margin, kappa,
                               f"certified: rate {alpha:.6g}/s proved at all {N} steps of the period "
                               f"(verified margin {margin:.2g}, kappa {kappa:.4g})")


def solve_stein(a: np.ndarray, q: np.ndarray) -> np.ndarray:
    """X with a X a^T - X + q = 0 (the discrete Lyapunov equation).

    By the Kronecker form (I - a (x) a) vec X = vec q: what scipy's ``solve_discrete_lyapunov``
    does for small n, without its import.

    Parameters
    ----------
    a : numpy.ndarray
        (n, n), spectral radius below 1.
    q : numpy.ndarray
        (n, n) right-hand side.

    Returns
    -------
    numpy.ndarray
        The (n, n) solution X.
    """
    n = a.shape[0]
    x = np.linalg.solve(np.eye(n * n) - np.kron(a, a), q.reshape(-1))
    return x.reshape(n, n)


def max_discrete_rate(As: Sequence[np.ndarray], dt: float, exact: float | None = None,
                      fractions: Sequence[float] = RATE_FRACTIONS) -> DiscreteCertificate:
    """The largest rate certified among fractions of the exact rate.

    Parameters
    ----------
    As : sequence of numpy.ndarray
        The N matrices of one period.
    dt : float
        Time of one step [s].
    exact : float, optional
        The exact rate (computed when not given).
    fractions : sequence of float
        Fractions of the exact rate to try, largest first.

    Returns
    -------
    DiscreteCertificate
        The first verified one, or the last failure.
    """
    if not fractions:
        raise ConfigError("fractions must name at least one fraction of the exact rate")
    exact = discrete_rate(As, dt) if exact is None else exact
    if not exact > 0:
        return DiscreteCertificate(False, exact, dt, None, -math.inf, math.inf,
                                   f"not certified: the system is not exponentially stable (exact rate {exact:.6g}/s)")
    if not math.isfinite(exact):
        exact = 1.0 / dt
    tried = [discrete_certificate(As, dt, f * exact) for f in fractions[:1]]
    for f in fractions[1:]:
        if tried[-1].certified:
            break
        tried.append(discrete_certificate(As, dt, f * exact))
    return tried[-1]
