"""Certificates of the loop that runs: the switched plant (``plant``) and the sampled loop (``sampled``).

Both reduce to a periodic discrete-time linear system over one orbit period:

- ``plant``: the continuous loop's transition matrices between G instants of the period
  (saltation jumps included), Phi(t_{k+1}, t_k);
- ``sampled``: the window maps of the loop as it runs (window averages, median, held
  command), one per window.

The exact rate is that of the lifted monodromy; the certificate is a periodic sequence
of Lyapunov matrices (:mod:`ebvs_cert.certify.discrete`), verified independently of its
construction. The sampled loop's rate depends on the phase of the window grid relative to
the orbit (the robot's grid starts at its first event): it is computed on a grid of
phases, refined around the worst, and the certificate is given for each phase computed.

The ISS part: the errors of the two estimates, |e_q| <= eps_q and |e_l| <= eps_l per
window (``setup.iss``), drive the lifted system through B_k; the exact asymptotic
worst case of the position and of ||(x, v)|| is a sum over the past (the worst error
is bang-bang), computed over enough periods, with the remainder bounded by the
certificate's kappa: ``lower <= exact <= upper``.

Examples
--------
>>> from ebvs_cert.setup import paper_setup
>>> c = certify_sampled_loop(paper_setup().replace(control={"switch": "reference"}), phases=1, refine=False,
...                          iss=False)
>>> c.certified, c.certified_rate >= 0.97 * c.floquet_rate
(True, True)
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.optimize

from ..exceptions import CertificationError
from ..setup import Setup
from .discrete import DiscreteCertificate, max_discrete_rate
from .hybrid import PlantLoop
from .sampled import SampledLoop, SampledOrbit

__all__ = ["LoopCertificate", "certify_plant_loop", "certify_sampled_loop", "discrete_peak_gain",
           "PeakGain", "DEFAULT_PHASES", "PLANT_GRID"]

#: Phases of the window grid computed by default (equally spaced in [0, dt)).
DEFAULT_PHASES = 8
#: Instants per period of the plant model's lifting.
PLANT_GRID = 240
#: Relative size of the past's remainder at which the worst-case sums stop.
TAIL_TOL = 1e-5
#: Directions of the state plane for the worst case of ||(x, v)||.
DIRECTIONS = 8
#: At most this many past periods are summed exactly.
MAX_PERIODS = 2000


@dataclass(frozen=True)
class PeakGain:
    """Asymptotic worst case of a periodic discrete system's output under bounded inputs."""

    position_lower: float
    """sup |x| from the exact sum over the past periods computed [m] (attained by bang-bang errors)."""
    position_upper: float
    """That plus the certified bound on the remainder [m]."""
    state_lower: float
    """sup ||(x, v)|| over the directions computed (a lower bound of the exact)."""
    state_upper: float
    """Upper bound of sup ||(x, v)||: the direction grid's factor 1 / cos(pi / D) and the remainder."""
    periods: int
    """Past periods summed exactly."""

    def to_dict(self) -> dict[str, Any]:
        """Plain data.

        Returns
        -------
        dict
        """
        return dict(self.__dict__)


def discrete_peak_gain(A: np.ndarray, B: np.ndarray, d: np.ndarray, kappa: float, r: float,
                       directions: int = DIRECTIONS) -> PeakGain:
    """Worst-case peak of x and ||(x, v)|| of z_{k+1} = A_k z_k + B_k e_k with |e_k,i| <= d_i.

    Parameters
    ----------
    A : numpy.ndarray
        (N, n, n) the period's matrices.
    B : numpy.ndarray
        (N, n, p) the input matrices.
    d : numpy.ndarray
        (p,) the input bounds.
    kappa : float
        ||Phi(k, j)|| <= kappa r^(k - j) (from a certificate), for the remainder.
    r : float
        Contraction factor per step of that bound.
    directions : int
        Directions c of the (x, v) plane for the norm (x alone is exact).

    Returns
    -------
    PeakGain
    """
    N, n, _ = A.shape
    d = np.asarray(d, float)
    # G[k, j]: the response at step k to the input of step k - N + j (the last period before k)
    G = np.zeros((N, N, n, B.shape[2]))
    Phi = np.eye(n)
    for s in range(N):
        j = (N - 1 - s) % N
        G[0, N - 1 - s] = Phi @ B[j]
        Phi = Phi @ A[j]
    for k in range(1, N):
        G[k, :-1] = np.einsum("ab,jbp->jap", A[k - 1], G[k - 1, 1:])
        G[k, -1] = B[k - 1]
    Ms = np.array([_monodromy_at(A, k) for k in range(N)])  # Phi(k, k - N)
    angles = np.pi * np.arange(directions) / directions
    C = np.zeros((directions + 1, n))
    C[:directions, 0], C[:directions, 1] = np.cos(angles), np.sin(angles)
    C[directions, 0] = 1.0
    W = np.repeat(C[None], N, 0)  # (N, D + 1, n): c^T Phi(k, k - p N)
    total = np.zeros((N, directions + 1))
    bmax = float(max(np.abs(B[j]).sum(1).max() for j in range(N))) * float(d.sum())
    p_in = B.shape[2]
    Gt = np.ascontiguousarray(G.transpose(0, 2, 1, 3).reshape(N, n, N * p_in))  # batched-matmul layout
    dw = np.tile(d, N)
    periods = 0
    while True:
        total += np.abs(W @ Gt) @ dw
        W = W @ Ms
        periods += 1
        if float(np.max(np.linalg.norm(W, axis=2))) < TAIL_TOL or periods >= MAX_PERIODS:
            break
    # remainder: sum over s >= periods N of kappa r^s max_j ||B_j d|| (||c|| = 1)
    tail = kappa * r ** (periods * N) / (1 - r) * bmax * math.sqrt(n) if r < 1 else math.inf
    pos = float(total[:, directions].max())
    st = float(total[:, :directions].max())
    return PeakGain(pos, pos + tail, st, st / math.cos(math.pi / (2 * directions)) + tail, periods)


def _monodromy_at(A: np.ndarray, k: int) -> np.ndarray:
    """Phi(k, k - N) = A_{k-1} ... A_{k-N} of the periodic sequence."""
    N, n, _ = A.shape
    M = np.eye(n)
    for s in range(N):
        M = A[(k + s) % N] @ M  # A_k ... equals A_{k-N} ... by periodicity
    return M


@dataclass(frozen=True)
class LoopCertificate:
    """The certificate of a loop model (``plant`` or ``sampled``): exact rate, proof, kappa, ISS."""

    model: str
    """``plant`` or ``sampled``."""
    floquet_rate: float
    """Exact rate [1/s] (sampled: the smallest over the phases computed)."""
    certified: bool
    """True when every case computed carries a verified certificate."""
    certified_rate: float | None
    """The smallest proved rate over the cases [1/s], never above ``floquet_rate``."""
    kappa: float | None
    """Transient constant of the certificate at ``certified_rate``."""
    status: str
    """What was proved and what it covers, or why not."""
    covers: str
    """The cases the certificate covers (phases, switches, what is not covered)."""
    cases: tuple[dict[str, Any], ...] = field(default=())
    """Per phase (sampled) or the one orbit (plant): rate, certified rate, orbit metrics."""
    iss: dict[str, Any] | None = None
    """Worst-case radii for the error bound of ``setup.iss`` (lower <= exact <= upper)."""
    notes: tuple[str, ...] = field(default=())
    """What the model does not cover on the orbit (ties, stiction, high-gain switch)."""
    seconds: dict[str, float] = field(default_factory=dict)
    """Time of each step [s]."""

    def to_dict(self) -> dict[str, Any]:
        """The certificate as plain data (the CLI's JSON).

        Returns
        -------
        dict
        """
        return {"model": self.model, "floquet_rate": self.floquet_rate, "certified": self.certified,
                "certified_rate": self.certified_rate,
                "certified_fraction_of_floquet": (self.certified_rate / self.floquet_rate)
                if self.certified and self.certified_rate is not None else None,
                "kappa": self.kappa, "status": self.status, "covers": self.covers, "cases": list(self.cases),
                "iss": self.iss, "notes": list(self.notes), "seconds": self.seconds}


def _iss(setup: Setup, A: np.ndarray, B: np.ndarray, cert: DiscreteCertificate) -> dict[str, Any] | None:
    if not cert.certified:
        return None
    env = setup.iss
    d = np.array([env.eps_q, env.eps_l])
    r = math.exp(-cert.alpha * cert.dt)
    g = discrete_peak_gain(A, B, d, cert.kappa, r)
    return {"error_bound": {"eps_q": env.eps_q, "eps_l": env.eps_l}, **g.to_dict(),
            "note": "per-window errors of (xv_hat, v_hat) bounded by setup.iss; the exact worst case "
                    "is attained by bang-bang errors, the upper bound adds the certified remainder"}


def _sampled_case(loop: SampledLoop, phase: float, iss: bool, z0: np.ndarray | None = None
                  ) -> tuple[SampledOrbit, DiscreteCertificate, dict[str, Any] | None]:
    orb = loop.analyse(phase, z0=z0)
    dt = loop.setup.control.dt
    cert = max_discrete_rate(list(orb.A), dt, orb.rate)
    return orb, cert, (_iss(loop.setup, orb.A, orb.B, cert) if iss else None)


def certify_sampled_loop(setup: Setup, phases: int = DEFAULT_PHASES, median: int = 3, refine: bool = True,
                         iss: bool = True, progress: Any = None) -> LoopCertificate:
    """Exact rate and certificate of the sampled loop, over the phase of the window grid.

    Parameters
    ----------
    setup : Setup
        The loop (window ``control.dt``, ``control.switch``, plant, orbit, gain).
    phases : int
        Equally spaced phases of the grid in [0, dt) to compute.
    median : int
        Windows in the median.
    refine : bool
        Refine the worst phase by a bounded scalar search between its grid neighbours.
    iss : bool
        Also compute the worst-case radii at the worst phase.
    progress : callable, optional
        Called with a short text after each phase.

    Returns
    -------
    LoopCertificate
    """
    t0 = time.perf_counter()
    loop = SampledLoop(setup, median=median)
    _ = loop.steps  # raises when dt does not divide the period
    dt = setup.control.dt
    grid = [dt * i / phases for i in range(phases)]
    results: dict[float, tuple[SampledOrbit, DiscreteCertificate, Any]] = {}
    z0 = None
    for ph in grid:  # continuation: each phase starts from the previous phase's orbit
        results[ph] = _sampled_case(loop, ph, False, z0)
        z0 = results[ph][0].z[0].copy()  # the next phase's first instant is less than dt later
        if progress:
            progress(f"phase {ph * 1e3:.3f} ms: rate {results[ph][0].rate:.5f}/s")
    if refine and phases > 1:
        worst = min(grid, key=lambda p: results[p][0].rate)
        lo, hi = worst - dt / phases, worst + dt / phases
        opt = scipy.optimize.minimize_scalar(lambda p: loop.analyse(p % dt).rate, bounds=(lo, hi),
                                             method="bounded", options={"xatol": dt / phases / 20, "maxiter": 8})
        ph = float(opt.x) % dt
        if ph not in results:
            results[ph] = _sampled_case(loop, ph, False)
    worst_phase = min(results, key=lambda p: results[p][0].rate)
    sec = {"phases": time.perf_counter() - t0}
    iss_out = None
    if iss:
        t1 = time.perf_counter()
        orb, cert, _ = results[worst_phase]
        iss_out = _iss(setup, orb.A, orb.B, cert)
        sec["iss"] = time.perf_counter() - t1
    cases, notes = [], []
    for ph in sorted(results):
        orb, cert, _ = results[ph]
        cases.append({**orb.to_dict(), "certified": cert.certified, "certified_rate": cert.alpha if cert.certified
                      else None, "kappa": cert.kappa if cert.certified else None, "status": cert.status})
        notes += list(orb.notes)
    exact = min(c["rate"] for c in cases)
    all_ok = all(c["certified"] for c in cases)
    cert_rate = min(c["certified_rate"] for c in cases) if all_ok else None
    kappa = max(c["kappa"] for c in cases) if all_ok else None
    covers = (f"the {len(cases)} phases of the window grid computed in [0, {dt * 1e3:g} ms) "
              f"({phases} equally spaced{', plus the refined worst' if len(cases) > phases else ''}); "
              "between them the rate is not proved")
    if notes:
        covers += "; the linearisation is not valid where the notes say (ties, stiction, high-gain switch)"
    if all_ok:
        status = (f"certified: rate {cert_rate:.6g}/s proved at each phase computed "
                  f"({cert_rate / exact:.4f} of the worst exact rate {exact:.6g}/s, at phase "
                  f"{worst_phase * 1e3:.3f} ms)")
    else:
        bad = [c for c in cases if not c["certified"]]
        status = f"not certified at {len(bad)} of {len(cases)} phases: {bad[0]['status']}"
    if notes:
        status += f"; {len(set(notes))} note(s) on what the model does not cover"
    sec["total"] = time.perf_counter() - t0
    return LoopCertificate("sampled", exact, all_ok and not notes, cert_rate if not notes else None, kappa,
                           status, covers, tuple(cases), iss_out, tuple(dict.fromkeys(notes)), sec)


def certify_plant_loop(setup: Setup, grid: int = PLANT_GRID, iss: bool = True) -> LoopCertificate:
    """Exact rate and certificate of the continuous loop on the switched plant.

    Parameters
    ----------
    setup : Setup
        The loop (``control.switch``, plant, orbit, gain).
    grid : int
        Instants per period of the lifting the certificate is proved on.
    iss : bool
        Also the worst-case radii, for an error bound held over each grid interval.

    Returns
    -------
    LoopCertificate
    """
    t0 = time.perf_counter()
    orb = PlantLoop(setup).analyse(grid=grid)
    T = setup.orbit.period
    dt = T / grid
    Phis = [np.eye(2)] + [p for _, p in orb.transitions]
    if len(Phis) != grid + 1:
        raise CertificationError(f"the lifting has {len(Phis) - 1} of {grid} instants")
    A = np.array([Phis[k + 1] @ np.linalg.inv(Phis[k]) for k in range(grid)])
    cert = max_discrete_rate(list(A), dt, orb.rate)
    sec = {"orbit": time.perf_counter() - t0}
    case = {**orb.to_dict(), "certified": cert.certified, "certified_rate": cert.alpha if cert.certified else None,
            "kappa": cert.kappa if cert.certified else None, "status": cert.status}
    covers = (f"the transition matrices between {grid} instants of the period (saltation jumps included); "
              "the rate is proved at those instants, between them the growth is that of one interval "
              f"of {dt * 1e3:.3g} ms")
    status = (f"certified: rate {cert.alpha:.6g}/s ({cert.alpha / orb.rate:.4f} of the exact {orb.rate:.6g}/s)"
              if cert.certified else cert.status)
    return LoopCertificate("plant", orb.rate, cert.certified, cert.alpha if cert.certified else None,
                           cert.kappa if cert.certified else None, status, covers, (case,), None, (), sec)
