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

from .. import model as estimator_pkg  # Theorem 1 (sympy) loads on first use: error_bound="theorem1"
from ..exceptions import CertificationError, ConfigError
from ..executor import ExecutorSpec
from ..setup import Plant, Setup
from .between import between_instants
from .discrete import DiscreteCertificate, max_discrete_rate
from .hybrid import PlantLoop
from .peak_sums import peak_sums
from .phase_cover import proved_cover, stored_cover
from .phase_scan import (
    PHASE_QUANTUM,
    RUNNING_PHASE,
    PhaseResult,
    phase_grid,
    phase_result,
    scan_phases,
)
from .sampled import SampledLoop, SampledOrbit

__all__ = ["LoopCertificate", "certify_plant_loop", "certify_sampled_loop", "discrete_peak_gain",
           "window_error_bounds", "PeakGain", "DEFAULT_PHASES", "PLANT_GRID", "ERROR_BOUNDS"]

#: Phases of the window grid computed by default (equally spaced in [0, dt)).
DEFAULT_PHASES = 8
#: Instants per period of the plant model's lifting.
PLANT_GRID = 240
#: The worst-case sums stop when the bound on the rest is below this fraction of the sum.
TAIL_TOL = 1e-3
#: Directions of the state plane for the worst case of ||(x, v)||.
DIRECTIONS = 8
#: Factor on the orbit's position range, speed and acceleration for Theorem 1's envelope.
ENVELOPE_MARGIN = 1.25
#: Where the sampled model's ISS error bound comes from.
ERROR_BOUNDS = ("setup", "theorem1")
#: Evaluations of the golden-section refinement of the worst phase.
REFINE_STEPS = 8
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
    velocity_lower: float
    """sup |v| from the exact sum [m/s] (the direction (0, 1) of the grid)."""
    velocity_upper: float
    """That plus the certified bound on the remainder [m/s]."""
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
    if directions < 2 or directions % 2:
        raise ConfigError(f"directions must be even and >= 2 (the grid holds (0, 1)), got {directions}")
    A = np.ascontiguousarray(A, dtype=float)
    B = np.ascontiguousarray(B, dtype=float)
    d = np.asarray(d, float)
    angles = np.pi * np.arange(directions) / directions
    C = np.zeros((directions + 1, n))
    C[:directions, 0], C[:directions, 1] = np.cos(angles), np.sin(angles)
    C[directions, 0] = 1.0
    total, tail, periods = peak_sums(A, B, d, C, TAIL_TOL, MAX_PERIODS)
    if not np.all(np.isfinite(tail)):  # a monodromy whose powers did not fall: the certificate's bound
        bmax = float(max(np.abs(B[j]).sum(1).max() for j in range(N))) * float(d.sum())
        rest = kappa * r ** (periods * N) / (1 - r) * bmax * math.sqrt(n) if r < 1 else math.inf
        tail = np.where(np.isfinite(tail), tail, rest)
    pos, st = float(total[:, directions].max()), float(total[:, :directions].max())
    pos_up = float((total + tail)[:, directions].max())
    st_up = float((total / math.cos(math.pi / (2 * directions)) + tail)[:, :directions].max())
    iv = directions // 2  # angle pi / 2: the row (0, 1, 0, ...)
    vel, vel_up = float(total[:, iv].max()), float((total + tail)[:, iv].max())
    return PeakGain(pos, pos_up, st, st_up, vel, vel_up, int(periods))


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
    running_phase: dict[str, Any] | None = None
    """Sampled: the grid phase the simulator and the runtime run (their reference clock starts
    at the first window, so phi = 0), its exact and certified rate, and why."""
    between: dict[str, Any] | None = None
    """Sampled: the motion inside the windows (:func:`~ebvs_cert.certify.between.between_instants`):
    the transient constant for every t (worst over the phases) and the worst-case |x| at every
    instant (at the phase of the radii)."""
    phase_cover: dict[str, Any] | None = None
    """Sampled with ``phases="all"``, or with the proof of it stored for this setup and code: the
    cells that prove every phase (:meth:`~ebvs_cert.certify.phase_cover.PhaseCover.summary`: counts,
    the rates, the cells left unproved and why) and ``claimed_rate``."""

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
                "iss": self.iss, "notes": list(self.notes), "seconds": self.seconds,
                "running_phase": self.running_phase, "between_instants": self.between,
                "phase_cover": self.phase_cover}


def _iss(setup: Setup, A: np.ndarray, B: np.ndarray, cert: DiscreteCertificate) -> dict[str, Any] | None:
    if not cert.certified:
        return None
    env = setup.iss
    d = np.array([env.eps_q, env.eps_l])
    r = math.exp(-cert.alpha * cert.dt)
    g = discrete_peak_gain(A, B, d, cert.kappa, r)
    return {"error_bound": {"eps_q": env.eps_q, "eps_l": env.eps_l, "source": "setup.iss"}, **g.to_dict(),
            "note": "per-window errors of (xv_hat, v_hat) bounded by setup.iss; the exact worst case "
                    "is attained by bang-bang errors, the upper bound adds the bound on the rest"}


def window_error_bounds(setup: Setup, orb: SampledOrbit, margin: float = ENVELOPE_MARGIN) -> dict[str, Any]:
    """Theorem 1's bound per window and the count quantisation, over the sampled orbit's motion.

    The net count of a window is sum_p (Delta L_p - Delta rho_p) / C: Theorem 1 bounds the
    first part against the isolated quantity (``bound(dt)`` counts: L_time dt^2 + L_space dt),
    and the residuals rho_p (|rho_p| < C per pixel) give the quantisation, a difference
    R_{k-1} - R_k of one bounded sequence |R_k| <= sum |w| (counts). A pattern whose estimate
    only approximates what the law takes it for (x xdot, xdot; a Gaussian bump, a tanh ramp)
    adds the approximation error over the envelope (``EstimatorBounds.approx``, 0 for the paper's).

    Parameters
    ----------
    setup : Setup
        Camera, patterns, kernels and window.
    orb : SampledOrbit
        The orbit whose motion (times ``margin``) the bounds hold for.
    margin : float
        Factor on the orbit's position range, speed and acceleration.

    Returns
    -------
    dict
        ``eps_q``, ``eps_l`` (Theorem 1 plus the approximation error ``approx_q``, ``approx_l``,
        estimate units per window), ``counts_q``, ``counts_l``
        (the bound on R), ``per_count_q``, ``per_count_l`` (estimate per count) and the envelope.
    """
    dt, pl = setup.control.dt, setup.plant
    x, v = orb.z[:, 0], orb.z[:, 1]
    fwd = v > 0
    acc = np.where(fwd, -pl.p1_fwd * v + pl.p2_fwd * orb.u - pl.p3_fwd, -pl.p1_bwd * v + pl.p2_bwd * orb.u - pl.p3_bwd)
    half = 0.5 * float(x.max() - x.min())
    mid = 0.5 * float(x.max() + x.min())
    env = estimator_pkg.MotionEnvelope(mid - margin * half, mid + margin * half, margin * float(np.abs(v).max()),
                                       margin * float(np.abs(acc).max()))
    out: dict[str, Any] = {"envelope": {"x_min": env.x_min, "x_max": env.x_max, "v_max": env.v_max,
                                        "a_max": env.a_max, "margin": margin}}
    for key, pattern, kernel in (("q", setup.pattern_q, setup.kernel_q), ("l", setup.pattern_l, setup.kernel_l)):
        b = estimator_pkg.estimator_bounds(pattern, kernel, setup.camera, env, dt)
        per = 1.0 / (abs(b.constant) * dt)
        out[f"eps_{key}"] = b.bound(dt) * per + b.approx  # plus sup |estimate - x xdot (xdot)| over env
        out[f"approx_{key}"] = b.approx
        out[f"counts_{key}"] = float(np.abs(kernel.weight_array()).sum())
        out[f"per_count_{key}"] = per
    return out


def _with_quantisation(A: np.ndarray, B: np.ndarray, sel: np.ndarray, cq: float, cl: float
                       ) -> tuple[np.ndarray, np.ndarray]:
    """The lifted system with the quantisation sequences R^q, R^l as inputs.

    State (z_k, R^q_{k-1..k-m}, R^l_{k-1..k-m}), inputs (theta_q, theta_l, R^q_k, R^l_k): the error
    fed back at step k is theta + c (R_{k-i-1} - R_{k-i}) for the window i the median selected.
    """
    N, n, _ = A.shape
    m = n - 2
    n2 = n + 2 * m
    A2 = np.zeros((N, n2, n2))
    B2 = np.zeros((N, n2, 4))
    for k in range(N):
        A2[k, :n, :n] = A[k]
        B2[k, :n, 0], B2[k, :n, 1] = B[k, :, 0], B[k, :, 1]
        for col, c, base in ((0, cq, n), (1, cl, n + m)):
            i = int(sel[k, col])
            for lag, sign in ((i + 1, 1.0), (i, -1.0)):  # c (R_{k-i-1} - R_{k-i})
                if lag == 0:
                    B2[k, :n, 2 + col] += sign * c * B[k, :, col]
                else:
                    A2[k, :n, base + lag - 1] += sign * c * B[k, :, col]
            B2[k, base, 2 + col] = 1.0  # the register takes R_k
            for j in range(1, m):
                A2[k, base + j, base + j - 1] = 1.0
    return A2, B2


def _iss_theorem1(setup: Setup, orb: SampledOrbit, cert: DiscreteCertificate) -> dict[str, Any] | None:
    if not cert.certified or orb.selected is None:
        return None
    w = window_error_bounds(setup, orb)
    A2, B2 = _with_quantisation(orb.A, orb.B, orb.selected, w["per_count_q"], w["per_count_l"])
    d = np.array([w["eps_q"], w["eps_l"], w["counts_q"], w["counts_l"]])
    g = discrete_peak_gain(A2, B2, d, math.inf, math.exp(-cert.alpha * cert.dt))
    return {"error_bound": {**w, "source": "theorem1+quantisation"}, **g.to_dict(),
            "note": "Theorem 1's bound per window over the orbit's envelope (x margin) plus the count "
                    "quantisation as the difference of one bounded residual sequence; lower: attained by "
                    "bang-bang errors and residuals, upper: plus the bound on the rest"}


def _golden_min(f: Any, lo: float, hi: float, steps: int) -> float:
    """Golden-section search for a minimum of f on [lo, hi] in ``steps`` evaluations."""
    g = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = lo, hi
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = f(c), f(d)
    for _ in range(max(steps - 2, 0)):
        if fc <= fd:
            b, d, fd = d, c, fc
            c = b - g * (b - a)
            fc = f(c)
        else:
            a, c, fc = c, d, fd
            d = a + g * (b - a)
            fd = f(d)
    return c if fc <= fd else d


def certify_sampled_loop(setup: Setup, phases: int | str = DEFAULT_PHASES, median: int | None = None,
                         refine: bool = True, iss: bool = True, progress: Any = None, error_bound: str = "setup",
                         law_plant: Plant | None = None, executor: ExecutorSpec = None) -> LoopCertificate:
    """Exact rate and certificate of the sampled loop, over the phase of the window grid.

    Parameters
    ----------
    setup : Setup
        The loop (window ``control.dt``, ``control.switch``, plant, orbit, gain).
    phases : int, "us" or "all"
        Equally spaced phases of the grid in [0, dt) to compute, or ``"us"``: every whole
        microsecond of [0, dt), the phases a runtime on the camera's microsecond time base can
        run (:func:`~ebvs_cert.certify.phase_scan.phase_grid`); or ``"all"``: those, and every
        phase between them proved by cells (:func:`~ebvs_cert.certify.phase_cover.cover_claim`).
    median : int, optional
        Windows in the median; ``setup.control.median`` by default.
    refine : bool
        Refine the worst phase by a bounded scalar search between its grid neighbours.
    iss : bool
        Also compute the worst-case radii at the worst phase.
    progress : callable, optional
        Called with a short text after each phase.
    error_bound : str
        The per-window error bound of the radii: ``setup`` (``setup.iss``'s eps_q, eps_l, e.g.
        measured by ``calibrate``) or ``theorem1`` (Theorem 1 over the orbit's envelope plus the
        count quantisation, :func:`window_error_bounds`).
    law_plant : Plant, optional
        The constants law (8) is built with when they differ from the plant's (a plant-parameter
        error: ``setup.plant`` is the true plant, whose motion also sets Theorem 1's envelope);
        None (default): the law uses ``setup.plant``.
    executor : str, Executor or Runner, optional
        Where blocks of phases run (:func:`~ebvs_cert.executor.map_tasks`, e.g. ``"processes"``);
        None: this process, one continuation over the grid.

    Returns
    -------
    LoopCertificate

    Raises
    ------
    ConfigError
        If ``error_bound`` or ``phases`` is not one of the choices, or ``phases="us"`` with a
        window that is not a whole number of microseconds.
    """
    if error_bound not in ERROR_BOUNDS:
        raise ConfigError(f"error_bound must be one of {ERROR_BOUNDS}, got {error_bound!r}")
    t0 = time.perf_counter()
    loop = SampledLoop(setup, median=setup.control.median if median is None else median, law_plant=law_plant)
    try:
        _ = loop.steps
    except CertificationError as exc:  # dt does not divide the period: no periodic system to certify
        return LoopCertificate("sampled", math.nan, False, None, None, f"not certified: {exc}",
                               "nothing: the sampled loop is not periodic at this window", (), None, (),
                               {"total": time.perf_counter() - t0})
    dt = setup.control.dt
    grid = phase_grid(dt, phases)
    results, failure = scan_phases(loop, grid, executor, progress)
    try:
        if failure is not None:
            raise CertificationError(failure)
        if refine and len(grid) > 1:
            step = PHASE_QUANTUM if phases in ("us", "all") else dt / len(grid)
            worst = min(results, key=lambda p: results[p].rate)
            lo, hi = worst - step, worst + step
            zw = results[worst].orbit.z  # type: ignore[union-attr]  # a block's worst keeps its orbit
            seen: dict[float, SampledOrbit] = {}

            def rate_at(p: float) -> float:
                # warm start from the worst grid phase's orbit, at the instant nearest t_0 = p
                # (a phase below 0 or from dt on wraps: its first instant is one window off)
                q = p % dt
                seen[q] = loop.analyse(q, z0=zw[0 if 0 <= p < dt else (1 if p < 0 else -1)].copy())
                return seen[q].rate

            ph = _golden_min(rate_at, lo, hi, REFINE_STEPS) % dt
            if ph not in results:  # the search evaluated it: its orbit is in seen
                results[ph] = phase_result(loop, seen[ph], max_discrete_rate(list(seen[ph].A), dt, seen[ph].rate))
    except CertificationError as exc:  # a phase without a periodic orbit the model covers
        done = _phases_done(sorted(results))
        return LoopCertificate("sampled", math.nan, False, None, None, f"not certified: {exc}",
                               f"nothing: a phase of the window grid has no orbit the model covers (phases done [ms]: "
                               f"{done})", (), None, (), {"total": time.perf_counter() - t0})
    worst_phase = min(results, key=lambda p: results[p].rate)
    sec = {"phases": time.perf_counter() - t0}
    iss_out = None
    if iss:
        t1 = time.perf_counter()
        orb, cert = results[worst_phase].orbit, results[worst_phase].cert
        assert orb is not None and cert is not None  # the worst phase keeps its orbit
        if error_bound == "theorem1":
            iss_out = _iss_theorem1(setup, orb, cert)
        else:
            iss_out = _iss(setup, orb.A, orb.B, cert)
        if iss_out is not None:
            iss_out["phase"] = worst_phase
            iss_out["note"] += "; at the phase of the worst rate"
        sec["iss"] = time.perf_counter() - t1
    between = _between(loop, results, worst_phase, iss_out)
    cases = [results[ph].case for ph in sorted(results)]
    notes = [n for c in cases for n in c["notes"]]
    exact = min(c["rate"] for c in cases)
    all_ok = all(c["certified"] for c in cases)
    cert_rate = min(c["certified_rate"] for c in cases) if all_ok else None
    kappa = max(c["kappa"] for c in cases) if all_ok else None
    extra = ", plus the refined worst" if len(cases) > len(grid) else ""
    if phases in ("us", "all"):
        covers = (f"every whole-microsecond phase of the window grid in [0, {dt * 1e3:g} ms) ({len(grid)}{extra}): "
                  "every phase a runtime can run whose windows and reference are on the camera's microsecond time "
                  "base; among them phase 0, the one the simulator and the runtime run; between them the rate is "
                  "not proved (a runtime whose reference clock is finer than, or not tied to, the events' time "
                  "stamps runs such a phase; --phases all proves those too)")
    else:
        covers = (f"the {len(cases)} phases of the window grid computed in [0, {dt * 1e3:g} ms) "
                  f"({len(grid)} equally spaced{extra}); "
                  "among them phase 0, the one the simulator and the runtime run; between grid phases the rate is "
                  "not proved (a runtime whose reference clock is not its window grid's runs such a phase; "
                  "phases='us', --phases us in the CLI, certifies every whole-microsecond phase; phases='all', "
                  "--phases all, proves every phase, once in a few minutes, stored for the runs after it)")
    if notes:
        covers += "; the linearisation is not valid where the notes say (ties, stiction, high-gain switch)"
    if all_ok:
        where = (f"every whole-microsecond phase ({len(grid)}{extra})" if phases in ("us", "all") else
                 "each phase computed")
        status = (f"certified: rate {cert_rate:.6g}/s proved at {where} "
                  f"({cert_rate / exact:.4f} of the worst exact rate {exact:.6g}/s, at phase "
                  f"{worst_phase * 1e3:.3f} ms)")
    else:
        bad = [c for c in cases if not c["certified"]]
        status = f"not certified at {len(bad)} of {len(cases)} phases: {bad[0]['status']}"
    if notes and all_ok:
        status = (f"not certified: the linearisation does not hold everywhere on the orbit "
                  f"({len(set(notes))} note(s): ties, saturation, stiction or the switch's high-gain zone); "
                  f"the linearised loop alone would be: {status}")
    elif notes:
        status += f"; {len(set(notes))} note(s) on what the model does not cover"
    got = None  # the proof of every phase between the grid's: computed (phases="all") or stored by one
    if all_ok and not notes:
        t2 = time.perf_counter()
        if phases == "all":
            got = proved_cover(loop, exact, executor, progress)
        else:  # a stored proof only adds to the grid's claim: one that does not cover is not read
            got = stored_cover(loop)
            got = {**got, "covers": got["covers"] + " (the proof of --phases all, stored for this setup and "
                   "code)"} if got is not None and got["ok"] else None
        sec["cover"] = time.perf_counter() - t2
    cover = None
    if got is not None:
        all_ok = bool(got["ok"])
        cover = {**got["summary"], "claimed_rate": got["rate"]}
        covers = got["covers"]
        assert cert_rate is not None and kappa is not None  # the grid's phases were all certified
        cert_rate, kappa = (min(cert_rate, got["rate"]), max(kappa, got["summary"]["kappa"])) if all_ok else (None, None)
        # the rate claimed is the grid's and the cells' least: the status says that one
        said = str(got["status"])
        tail = said.split(" proved for ", 1)[1] if " proved for " in said else f"every phase ({said})"
        status = (f"certified: rate {cert_rate:.6g}/s proved for {tail} ({cert_rate / exact:.4f} of the worst exact "
                  f"rate {exact:.6g}/s, at phase {worst_phase * 1e3:.3f} ms)" if all_ok and cert_rate is not None
                  else f"not certified: {said}")
    sec["total"] = time.perf_counter() - t0
    return LoopCertificate("sampled", exact, all_ok and not notes, cert_rate if not notes else None, kappa,
                           status, covers, tuple(cases), iss_out, tuple(dict.fromkeys(notes)), sec,
                           _running_phase(loop, results), between, cover)


def _phases_done(done: list[float]) -> str:
    """The phases computed before a failure [ms]: each, or for many their count and range."""
    if len(done) <= 20:
        return ", ".join(f"{p * 1e3:.3f}" for p in done) or "none"
    return f"{len(done)} from {done[0] * 1e3:.3f} to {done[-1] * 1e3:.3f}"


def _between(loop: SampledLoop, results: dict[float, PhaseResult], worst_phase: float,
             iss_out: dict[str, Any] | None) -> dict[str, Any] | None:
    """The motion inside the windows: the transient constant for every t (the worst over the
    certified phases) and, at the phase of the radii, the worst-case |x| at every instant."""
    radii: dict[str, Any] = {}
    if iss_out is not None and "velocity_upper" in iss_out:
        eb = iss_out["error_bound"]
        if eb.get("source") == "setup.iss":
            d = np.array([eb["eps_q"], eb["eps_l"]])
        else:  # the error fed back: Theorem 1's bound plus twice the bounded residual sequence's
            d = np.array([eb["eps_q"] + 2 * eb["per_count_q"] * eb["counts_q"],
                          eb["eps_l"] + 2 * eb["per_count_l"] * eb["counts_l"]])
        radii = {"x_peak": iss_out["position_upper"], "v_peak": iss_out["velocity_upper"], "d": d}
    if not all(r.case["certified"] for r in results.values()):
        return None
    kappas = [r.between_kappa for r in results.values()]
    gains = [r.between_gain for r in results.values()]
    at_radii = None
    if radii:
        w = results[worst_phase]
        assert w.orbit is not None and w.cert is not None  # the worst phase keeps its orbit
        at_radii = between_instants(loop, w.orbit, w.cert.kappa, w.cert.alpha, **radii)
    out: dict[str, Any] = {"kappa": max(kappas), "gain": max(gains), "position_upper": None,
                           "note": "||(x, v)(t) - orbit|| <= kappa e^{-alpha (t - t0)} ||z(t0) - z*|| for a window instant t0 "
                                   "and every t >= t0, inside the windows too (alpha: the certified rate; gain: the "
                                   "largest ||d(x, v)(t_k + tau)|| / ||dz_k||)"}
    if radii and at_radii is not None:
        out["position_upper"] = at_radii.position_upper
        out["dx_dv0_max"], out["dx_du_max"] = at_radii.dx_dv0_max, at_radii.dx_du_max
        out["phase"] = worst_phase
        out["note"] += ("; position_upper: |x - x*| at every instant, from the worst cases of |dx| and |dv| at "
                        "the window instants and the command's deviation, at the phase of the radii")
    return out


def _running_phase(loop: SampledLoop, results: dict[float, PhaseResult]) -> dict[str, Any]:
    """The phase the simulator and the runtime run, with its rate and what decides it."""
    orb, cert = results[RUNNING_PHASE].orbit, results[RUNNING_PHASE].cert
    assert orb is not None and cert is not None  # phase 0 keeps its orbit
    setup = loop.setup
    quarter = setup.orbit.period / 4.0 / setup.control.dt
    on_zero = setup.control.switch == "reference" and abs(quarter - round(quarter)) < 1e-9
    why = ("the simulator and the runtime evaluate the reference at t_k = k dt from their first window "
           "(the runtime's clock starts at the first event), so their grid has phase 0 relative to the "
           "orbit the law imposes")
    if on_zero:
        why += ("; dt divides a quarter period, so window instants fall on the zeros of cos(omega t) and "
                "floating-point rounding picks the switch's side: the phases just above 0 and just below dt "
                "in the grid cover both sides, and the certified rate is the worst over all phases computed")
    return {"phase": RUNNING_PHASE, "rate": orb.rate, "certified": cert.certified,
            "certified_rate": cert.alpha if cert.certified else None, "window_on_switch": on_zero, "why": why}


def certify_plant_loop(setup: Setup, grid: int = PLANT_GRID, iss: bool = True) -> LoopCertificate:
    """Exact rate and certificate of the continuous loop on the switched plant.

    Parameters
    ----------
    setup : Setup
        The loop (``control.switch``, plant, orbit, gain).
    grid : int
        Instants per period of the lifting the certificate is proved on.
    iss : bool
        Also the worst-case radii, for ``setup.iss``'s error bound held over each grid interval
        (the input's effect integrated with the variational equation, across the reversals).

    Returns
    -------
    LoopCertificate
    """
    t0 = time.perf_counter()
    orb = PlantLoop(setup).analyse(grid=grid)
    T = setup.orbit.period
    dt = T / grid
    Phis = [np.eye(2)] + [p for _, p in orb.transitions]
    Gs = [np.zeros((2, 2))] + list(orb.input_integrals)
    if len(Phis) != grid + 1 or len(Gs) != grid + 1:
        raise CertificationError(f"the lifting has {len(Phis) - 1} of {grid} instants")
    A = np.array([Phis[k + 1] @ np.linalg.inv(Phis[k]) for k in range(grid)])
    cert = max_discrete_rate(list(A), dt, orb.rate)
    sec = {"orbit": time.perf_counter() - t0}
    iss_out = None
    if iss and cert.certified:
        t1 = time.perf_counter()
        B = np.array([Phis[k + 1] @ (Gs[k + 1] - Gs[k]) for k in range(grid)])
        env = setup.iss
        g = discrete_peak_gain(A, B, np.array([env.eps_q, env.eps_l]), cert.kappa, math.exp(-cert.alpha * dt))
        iss_out = {"error_bound": {"eps_q": env.eps_q, "eps_l": env.eps_l, "source": "setup.iss"}, **g.to_dict(),
                   "note": f"errors of the fed-back (x xdot, xdot) bounded by setup.iss and held over each of the "
                           f"{grid} intervals of the period ({dt * 1e3:.3g} ms); the worst case at the instants, "
                           "attained by bang-bang errors (lower) and plus the bound on the rest (upper)"}
        sec["iss"] = time.perf_counter() - t1
    case = {**orb.to_dict(), "certified": cert.certified, "certified_rate": cert.alpha if cert.certified else None,
            "kappa": cert.kappa if cert.certified else None, "status": cert.status}
    covers = (f"the transition matrices between {grid} instants of the period (saltation jumps included); "
              "the rate is proved at those instants, between them the growth is that of one interval "
              f"of {dt * 1e3:.3g} ms")
    status = (f"certified: rate {cert.alpha:.6g}/s ({cert.alpha / orb.rate:.4f} of the exact {orb.rate:.6g}/s)"
              if cert.certified else cert.status)
    return LoopCertificate("plant", orb.rate, cert.certified, cert.alpha if cert.certified else None,
                           cert.kappa if cert.certified else None, status, covers, (case,), iss_out, (), sec)
