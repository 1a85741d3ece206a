"""Periodic Lyapunov certificates P(t) by SDP, proved for every t and verified independently.

P(theta), theta = 2 pi t / T, is a real symmetric trigonometric polynomial of
degree N. The SDP asks, for every theta (exactly, by the Gram constraints of
:mod:`ebvs_cert.trigsdp`),

    -(Pdot + A^T P + P A + 2 alpha P) >= margin I,    I <= P <= gamma I,

and minimises gamma, so kappa = sqrt(gamma) bounds the transient:
||x(t)|| <= kappa e^{-alpha (t - s)} ||x(s)||. A constant P cannot certify
any positive rate for the paper's system (A(t) e1 = 0 where cos(wt) = 0);
a periodic P(t) reaches any alpha < alpha_star = -ln rho(M) / T as N grows.

Nothing is called certified on the solver's word. The returned P is checked
(1) on a dense theta grid against A(t) evaluated from the system itself, with
a Lipschitz bound on the minimum eigenvalue between grid points, and (2) by
the Gram residual: lambda_min(L) >= margin + (1 + m) lambda_min(X) - sum ||R_q||.
Both lower bounds must be positive.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
import scipy.sparse as sps

from ..exceptions import CertificationError
from .certificate import (
    SOLVER_OPTIONS,
    VERIFY_GRID,
    LyapunovCertificate,
    periodic_matrix,
    solve_status,
    verify_lyapunov,
)
from .conic import BACKENDS, GramSDP, GramSolution
from .ltv import FloquetResult, PeriodicSystem, floquet, require_trig
from .trigsdp import (
    MAX_SDP_COST,
    TrigPoly,
    basis_size,
    check_sdp_size,
    gram_operator,
    gram_side,
    gram_terms,
    product_rule,
    sdp_cost,
    sym_index,
)

__all__ = [
    "LyapunovCertificate",
    "PeriodicLyapunovProblem",
    "RateSearch",
    "certify_rate",
    "max_certified_rate",
    "verify_lyapunov",
    "solve_status",
    "periodic_matrix",
    "check_lyapunov_size",
    "DEFAULT_DEGREE",
    "VERIFY_GRID",
]

#: Degree of P(theta) by default: certifies the paper's setup at 0.99 of the Floquet rate.
DEFAULT_DEGREE = 4
#: The decay inequality is asked with this margin times I.
DEFAULT_MARGIN = 1e-5


def check_lyapunov_size(n: int, degree: int, a_degree: int = 1, n_systems: int = 1) -> None:
    """Refuse a periodic-Lyapunov SDP too large to solve here (before building it).

    Parameters
    ----------
    n : int
        State dimension.
    degree : int
        Degree of P(theta).
    a_degree : int
        Degree of A(theta) (1 for the paper's linearisation).
    n_systems : int
        Systems sharing one P(t) (vertices of a box).

    Raises
    ------
    ConfigError
        If the estimated size exceeds :data:`~ebvs_cert.certify.trigsdp.MAX_SDP_COST`.
    """
    def sides(d: int) -> list[int]:
        return [gram_side(d + a_degree, n)] * n_systems + [gram_side(d, n)] * 2

    what = f"a periodic Lyapunov SDP of degree {degree} on {n} states" + (
        f" ({n_systems} systems)" if n_systems > 1 else "")
    if sdp_cost(sides(degree), n) > MAX_SDP_COST:
        fits = max((d for d in range(degree) if sdp_cost(sides(d), n) <= MAX_SDP_COST), default=None)
        what += f" (degree <= {fits} fits here)" if fits is not None else " (no degree fits here)"
    check_sdp_size(sides(degree), n, what)


@lru_cache(maxsize=64)
def _sym_expand(n: int, copies: int) -> Any:
    """Sparse E: E @ p = [vec P_0, vec P_1, ...] (column-major) from their upper triangles p."""
    tri = sym_index(n)
    a, b = tri % n, tri // n
    rows = np.concatenate([tri, (a * n + b)[a != b]])
    cols = np.concatenate([np.arange(len(tri)), np.flatnonzero(a != b)])
    E1 = sps.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n * n, len(tri)))
    return sps.block_diag([E1] * copies, format="csr")


def _rows(m: int, n: int) -> np.ndarray:
    """The upper-triangle rows, within the full stack of :func:`gram_terms` (m) vec(L_q)."""
    return (np.arange(gram_terms(m))[:, None] * (n * n) + sym_index(n)[None, :]).ravel()


@lru_cache(maxsize=64)
def _bound_maps(degree: int, n: int) -> tuple[Any, np.ndarray, int]:
    """P(theta) on full vec(P_j) and I at theta^0, on the upper-triangle rows of its Gram basis.

    Returns (S, e, m): S @ [vec P_j]_j gives the coefficients of P, e those of the constant I.
    """
    m = math.ceil(degree / 2)
    nn, nq, nP = n * n, gram_terms(m), 2 * degree + 1
    full = sps.csr_matrix((np.ones(nP * nn), (np.arange(nP * nn), np.arange(nP * nn))),
                          shape=(nq * nn, nP * nn))
    e = np.zeros(nq * nn)
    e[:nn] = np.eye(n).reshape(-1, order="F")
    rows = _rows(m, n)
    return full[rows], e[rows], m


def _decay_maps(A: TrigPoly, degree: int, n: int, w: float,
                margin: float) -> tuple[Any, Any, np.ndarray, int]:
    """L = -(A^T P + P A + w dP/dtheta + 2 alpha P) - margin I as K0 v + alpha K1 v + c.

    v = [vec P_0, vec P_1, ...] (column-major). The same coefficients as
    :func:`~ebvs_cert.certify.certificate.decay_poly`, by the product rule on vecs
    (vec(A^T P) = (I kron A^T) vec P, vec(P A) = (A^T kron I) vec P), on the upper-triangle
    rows of the Gram basis of half-degree m; returns (K0, K1, c, m).
    """
    nP, nn = 2 * degree + 1, n * n
    keys = {0} | set(range(nP))
    for i in A.coeffs:
        for j in range(nP):
            keys |= {k for k, _ in product_rule(i, j)} | {k for k, _ in product_rule(j, i)}
    m = math.ceil(max((k + 1) // 2 for k in keys) / 2)
    nq = gram_terms(m)
    I, Inn = np.eye(n), np.eye(nn)
    K0 = np.zeros((nq, nn, nP, nn))
    for i, Ai in A.coeffs.items():
        left, right = np.kron(I, Ai.T), np.kron(Ai.T, I)
        for j in range(nP):
            for k, wt in product_rule(i, j):  # A^T P
                K0[k, :, j, :] -= wt * left
            for k, wt in product_rule(j, i):  # P A
                K0[k, :, j, :] -= wt * right
    for j in range(1, nP):  # w dP/dtheta: cos k -> -k sin k, sin k -> k cos k
        k = (j + 1) // 2
        if j % 2 == 1:
            K0[2 * k, :, j, :] -= w * (-k) * Inn
        else:
            K0[2 * k - 1, :, j, :] -= w * k * Inn
    S, _, _ = _bound_maps(degree, n)
    c = np.zeros(nq * nn)
    c[:nn] = -margin * I.reshape(-1, order="F")
    rows = _rows(m, n)
    # -2 P: the first rows of this stack are those of P's own Gram basis (q-major order)
    K1 = sps.vstack([-2.0 * S, sps.csr_matrix((len(rows) - S.shape[0], nP * nn))])
    return sps.csr_matrix(K0.reshape(nq * nn, nP * nn)[rows]), sps.csr_matrix(K1), c[rows], m


class PeriodicLyapunovProblem:
    """One SDP for (system(s), degree), set up once; the rate alpha is given at each solve.

    Re-solving at a new alpha reuses the set-up (only the alpha term of the equality is
    rebuilt), so a rate search costs one set-up and a few clarabel solves. Given several
    systems of the same period and size (the vertices of a parameter box), one common P(t)
    is sought for all of them.

    The variables are the PSD Gram matrices (one per system for the decay inequality, one
    each for P - I and gamma I - P), the upper triangles of P_0, P_1, ... stacked in one
    vector (:meth:`P_coefficients` gives the matrices) and gamma. All coefficient equalities
    phi^T X phi = L are ONE sparse affine equality built from
    :func:`~ebvs_cert.certify.trigsdp.product_rule` (the upper-triangle rows; the lower ones
    repeat them), handed to clarabel as it stands (:class:`~ebvs_cert.certify.conic.GramSDP`;
    through cvxpy its compilation cost as much as the solve). Verification recomputes every L
    with :class:`TrigPoly` arithmetic, independently of these matrices.

    Parameters
    ----------
    sys : PeriodicSystem or sequence of PeriodicSystem
        The system(s), each with exact Fourier coefficients.
    degree : int
        Degree N of P(theta).
    margin : float
        The decay inequality is asked with ``margin`` I.
    backend : {"clarabel", "cvxpy"}
        How the SDP reaches clarabel: written out directly (default), or stated in cvxpy and
        compiled by it (the same program; the tests hold the two to the same certificates).

    Raises
    ------
    CertificationError
        If the degree, margin or backend is invalid, no system is given, the systems differ in
        size or period, or one is not a trigonometric polynomial.
    ConfigError
        If the SDP would be too large to solve here (see
        :func:`~ebvs_cert.certify.trigsdp.check_sdp_size`); checked before the SDP is built.
    """

    def __init__(self, sys: PeriodicSystem | Sequence[PeriodicSystem], degree: int = DEFAULT_DEGREE,
                 margin: float = DEFAULT_MARGIN, backend: str = "clarabel") -> None:
        if not isinstance(degree, (int, np.integer)) or degree < 0:
            raise CertificationError(f"degree must be a non-negative integer, got {degree!r}")
        if backend not in BACKENDS:
            raise CertificationError(f"backend must be one of {BACKENDS}, got {backend!r}")
        if not margin > 0:
            raise CertificationError("margin must be positive")
        systems = [sys] if isinstance(sys, PeriodicSystem) else list(sys)
        if not systems:
            raise CertificationError("no system given")
        ref = systems[0]
        for other in systems[1:]:
            if other.n != ref.n or not math.isclose(other.period, ref.period, rel_tol=1e-12):
                raise CertificationError("a common P(t) needs systems of one size and one period")
        trigs = [require_trig(s) for s in systems]
        n = ref.n
        a_deg = max(t.degree for t in trigs)
        check_lyapunov_size(n, int(degree), a_deg, len(systems))
        self.systems = systems
        self.sys = ref
        self.degree = int(degree)
        self.margin = float(margin)
        self.w = 2 * math.pi / ref.period
        # P_0, P_1, ... (2 N + 1 symmetric coefficients) as one vector of their upper triangles
        nP = 2 * self.degree + 1
        self.n_p = nP * n * (n + 1) // 2
        self._expand = _sym_expand(n, nP)
        # every coefficient equality phi^T X phi = L of every Gram matrix X is a row of ONE sparse
        # affine equality G [vec X]_X = K0 p + alpha K1 p + c + gamma e; upper-triangle rows only
        # (L and X are symmetric, the lower rows repeat them)
        grams, K0s, K1s, cs, es = [], [], [], [], []
        self.m_dec: list[int] = []
        for tm in trigs:
            K0, K1, c, m = _decay_maps(TrigPoly.from_trig_matrix(tm), self.degree, n, self.w, self.margin)
            self.m_dec.append(m)
            grams.append(m)
            K0s.append(K0)
            K1s.append(K1)
            cs.append(c)
            es.append(np.zeros_like(c))
        S, e, self.m_low = _bound_maps(self.degree, n)
        self.m_up = self.m_low
        grams += [self.m_low, self.m_up]
        zero = sps.csr_matrix(S.shape)
        K0s += [S, -S]        # P - I, gamma I - P
        K1s += [zero, zero]
        cs += [-e, np.zeros_like(e)]
        es += [np.zeros_like(e), e]
        G = sps.block_diag([gram_operator(m, n, upper=True) for m in grams], format="csr")
        E = self._expand
        # the variables of the SDP: the Gram matrices, then w = [p, gamma]; minimise gamma.
        # G x = K0 p + alpha K1 p + c + gamma e  <=>  G x + (F0 + alpha F1) w = c
        e_col = sps.csc_matrix(np.concatenate(es)[:, None])
        F0 = sps.hstack([-(sps.vstack(K0s) @ E), -e_col], format="csc")
        F1 = sps.hstack([-(sps.vstack(K1s) @ E), sps.csc_matrix(e_col.shape)], format="csc")
        q = np.zeros(self.n_p + 1)
        q[-1] = 1.0
        #: the conic program, set up once for every alpha
        self.sdp = GramSDP([n * basis_size(m) for m in grams], G, F0, F1, np.concatenate(cs), q,
                           SOLVER_OPTIONS, backend)
        self._solution: GramSolution | None = None

    def P_coefficients(self) -> dict[int, np.ndarray]:
        """The solver's P_0, P_1, ... (basis index 0 -> 1, 2k-1 -> cos k theta, 2k -> sin k theta).

        Returns
        -------
        dict of int to numpy.ndarray
            Symmetric (n, n) coefficients from the last solve.

        Raises
        ------
        CertificationError
            If no solve has given a value yet.
        """
        sol = self._solution
        if sol is None or sol.free is None:
            raise CertificationError("no P(theta) yet: solve the problem first")
        n = self.sys.n
        full = self._expand @ sol.free[:self.n_p]
        return {j: full[j * n * n:(j + 1) * n * n].reshape((n, n), order="F")
                for j in range(2 * self.degree + 1)}

    def solve(self, alpha: float, verify_grid: int = VERIFY_GRID) -> LyapunovCertificate:
        """Solve at rate ``alpha`` and verify the result independently.

        Parameters
        ----------
        alpha : float
            The exponential rate [1/s] to certify.
        verify_grid : int
            Points per period of the grid check.

        Returns
        -------
        LyapunovCertificate
            ``certified`` only when the solver says optimal and both checks pass; with
            several systems, the worst of their verifications.
        """
        sol = self._solution = self.sdp.solve(float(alpha))
        status, solve_s = sol.status, sol.seconds
        if status != "optimal" or sol.free is None:
            why = ("infeasible at this rate and degree" if status.startswith("infeasible") else
                   "inaccurate solution is not a certificate" if "inaccurate" in status else status)
            return LyapunovCertificate(
                certified=False, rate=float(alpha), degree=self.degree, kappa=None, gamma=None,
                solver_status=status, margin_grid=None, margin_gram=None, p_min=None, p_max=None,
                solve_seconds=solve_s, verify_seconds=0.0,
                status=f"not certified at alpha = {alpha:.6g}: solver status '{status}' ({why})",
                period=self.sys.period,
            )
        P = TrigPoly(self.P_coefficients(), (self.sys.n, self.sys.n)).value()
        certs = []
        gamma = float(sol.free[-1])
        *X_dec, X_low, X_up = sol.grams
        for s, X, m in zip(self.systems, X_dec, self.m_dec):
            grams = {"dec": (X, m), "low": (X_low, self.m_low), "up": (X_up, self.m_up)}
            certs.append(verify_lyapunov(
                s, P, float(alpha), degree=self.degree, margin=self.margin,
                gamma=gamma, grams=grams, solver_status=status,
                solve_seconds=solve_s, n_grid=verify_grid,
            ))
        worst = min(certs, key=lambda c: (c.certified, c.margin_gram or -math.inf))
        if len(certs) > 1 and worst.certified:
            return dataclasses.replace(
                worst, status=worst.status + f"; common P(t) for all {len(certs)} vertex systems")
        return worst


def certify_rate(sys: PeriodicSystem, alpha: float, degree: int = DEFAULT_DEGREE,
                 margin: float = DEFAULT_MARGIN) -> LyapunovCertificate:
    """Smallest-kappa periodic certificate of rate ``alpha`` (one SDP, verified).

    Parameters
    ----------
    sys : PeriodicSystem
        The system.
    alpha : float
        The rate [1/s].
    degree : int
        Degree of P(theta).
    margin : float
        Margin of the decay inequality.

    Returns
    -------
    LyapunovCertificate
        The verified result.

    Raises
    ------
    CertificationError
        If alpha is not finite or the system has no Fourier coefficients.
    """
    if not math.isfinite(alpha):
        raise CertificationError(f"alpha must be finite, got {alpha}")
    return PeriodicLyapunovProblem(sys, degree, margin).solve(alpha)


@dataclass(frozen=True)
class RateSearch:
    """Largest certified rate found by :func:`max_certified_rate`.

    Attributes
    ----------
    best : LyapunovCertificate or None
        The certificate of the largest rate that passed (None if none did).
    floquet : FloquetResult
        The Floquet analysis the search started from.
    tried : tuple of (float, bool)
        Every rate tried and whether it was certified, in order.
    seconds : float
        Time taken.
    """

    best: LyapunovCertificate | None
    floquet: FloquetResult
    tried: tuple[tuple[float, bool], ...]
    seconds: float

    @property
    def certified(self) -> bool:
        """True when some rate was certified."""
        return self.best is not None and self.best.certified

    @property
    def rate(self) -> float | None:
        """The largest certified rate [1/s], None if none."""
        return self.best.rate if self.best is not None and self.best.certified else None

    def P(self, t: Any) -> np.ndarray:
        """P(t) of the best certificate, at times t in seconds.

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
            If no rate was certified.
        """
        if self.best is None:
            raise CertificationError(f"no P(t): {self.status}")
        return self.best.P(t)

    @property
    def status(self) -> str:
        """The verdict in words."""
        if self.best is not None and self.best.certified:
            return (f"{self.best.status}; {self.best.rate / self.floquet.rate:.4f} of the Floquet "
                    f"rate {self.floquet.rate:.6g}")
        if not self.floquet.stable:
            return f"not certified: {self.floquet.status} (no Lyapunov certificate can exist)"
        return "not certified: no rate in (0, alpha_star) passed the SDP and its verification"

    def to_dict(self) -> dict[str, Any]:
        """The search as plain numbers and lists, JSON-ready.

        Returns
        -------
        dict
            ``certified``, ``rate``, ``status``, the best certificate, the Floquet result and
            the rates tried; :meth:`from_dict` reads it back.
        """
        return {
            "certified": self.certified,
            "rate": self.rate,
            "status": self.status,
            "best": None if self.best is None else self.best.to_dict(),
            "floquet": self.floquet.to_dict(),
            "tried": [[a, ok] for a, ok in self.tried],
            "seconds": self.seconds,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RateSearch:
        """Read back :meth:`to_dict`.

        Parameters
        ----------
        data : mapping
            As :meth:`to_dict` returns it.

        Returns
        -------
        RateSearch
            Equal to the one written.
        """
        best = data.get("best")
        return cls(
            best=None if best is None else LyapunovCertificate.from_dict(best),
            floquet=FloquetResult.from_dict(data["floquet"]),
            tried=tuple((float(a), bool(ok)) for a, ok in data["tried"]),
            seconds=float(data["seconds"]),
        )


def max_certified_rate(
    sys: PeriodicSystem, degree: int = DEFAULT_DEGREE,
    fractions: Iterable[float] = (0.999, 0.99, 0.95, 0.8, 0.5, 0.2, 0.0),
    refine: int = 3, fl: FloquetResult | None = None, margin: float = DEFAULT_MARGIN,
) -> RateSearch:
    """Largest certifiable rate, searching down from the Floquet rate alpha_star.

    Tries alpha = f * alpha_star for the ``fractions`` (first success wins), then
    ``refine`` bisection steps between the best success and the failure above it.
    An unstable or marginal system (rho(M) >= 1) gets no SDP at all.

    Parameters
    ----------
    sys : PeriodicSystem
        The system (with exact Fourier coefficients).
    degree : int
        Degree of P(theta).
    fractions : iterable of float
        Fractions of alpha_star to try, largest first.
    refine : int
        Bisection steps after the first success.
    fl : FloquetResult, optional
        Floquet analysis of ``sys``, if already done.
    margin : float
        Margin of the decay inequality.

    Returns
    -------
    RateSearch
        The best certificate (``best.P(t)``), the Floquet result and every rate tried.

    Raises
    ------
    ConfigError
        If the SDP of this degree is too large to solve here.
    """
    t0 = time.perf_counter()
    fl = fl or floquet(sys)
    tried: list[tuple[float, bool]] = []
    if not fl.stable or not fl.rate > 0:
        return RateSearch(None, fl, (), time.perf_counter() - t0)
    prob = PeriodicLyapunovProblem(sys, degree, margin)
    best = None
    hi = fl.rate
    for f in fractions:
        a = f * fl.rate
        cert = prob.solve(a)
        tried.append((a, cert.certified))
        if cert.certified:
            best = cert
            break
        hi = a
    if best is not None:
        lo = best.rate
        for _ in range(refine if hi > lo else 0):
            mid = 0.5 * (lo + hi)
            cert = prob.solve(mid)
            tried.append((mid, cert.certified))
            if cert.certified:
                best, lo = cert, mid
            else:
                hi = mid
    return RateSearch(best, fl, tuple(tried), time.perf_counter() - t0)
