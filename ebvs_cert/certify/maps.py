"""Stability maps over (omega, delta) and (omega, a): Floquet rate, certified region, delta_dagger.

Computing (:func:`stability_map`) and plotting (:func:`plot_stability_map`) are
separate; the CLI's ``stability-map`` does both and saves a PNG. The map's rows and SDP
points run on any executor of :mod:`ebvs_cert.executor` and can be stored and resumed.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..executor import ExecutorSpec, ProgressCallback, as_progress, map_tasks
from ..setup import Setup
from .corollaries import corollary1, delta_dagger
from .ltv import floquet
from .lyapunov import PeriodicLyapunovProblem
from .orbit import orbit_system

__all__ = ["StabilityMap", "stability_map", "plot_stability_map"]


@dataclass(frozen=True)
class StabilityMap:
    """Floquet rate on an (omega, delta) grid and an (omega, a) grid at the setup's K.

    Attributes
    ----------
    omega, delta, amplitude : numpy.ndarray
        The grid axes [rad/s], [-], [m].
    rate : numpy.ndarray
        alpha_star, shape (len(delta), len(omega)).
    corollary1 : numpy.ndarray
        Where Corollary 1 certifies (bool, same shape).
    rate_a : numpy.ndarray
        alpha_star over (amplitude, omega) at the setup's K.
    sdp_points : numpy.ndarray
        (m, 3): omega, delta, certified rate (nan: not certified).
    K, p1 : float
        Gain and damping used.
    seconds : float
        Time taken.
    """

    omega: np.ndarray
    delta: np.ndarray
    rate: np.ndarray            # (len(delta), len(omega))
    corollary1: np.ndarray      # bool, Corollary 1 certifies
    amplitude: np.ndarray
    rate_a: np.ndarray          # (len(amplitude), len(omega))
    sdp_points: np.ndarray      # (m, 3): omega, delta, certified rate (nan: not certified)
    K: float
    p1: float
    seconds: float

    def to_dict(self) -> dict[str, Any]:
        """The map as nested lists, JSON-ready.

        Returns
        -------
        dict
            One key per field; :meth:`from_dict` reads it back.
        """
        return {
            "omega": self.omega.tolist(), "delta": self.delta.tolist(),
            "floquet_rate": self.rate.tolist(), "corollary1_certified": self.corollary1.tolist(),
            "amplitude": self.amplitude.tolist(), "floquet_rate_amplitude": self.rate_a.tolist(),
            "sdp_points": self.sdp_points.tolist(), "K": self.K, "p1": self.p1,
            "seconds": self.seconds,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> StabilityMap:
        """Read back :meth:`to_dict`.

        Parameters
        ----------
        data : mapping
            As :meth:`to_dict` returns it.

        Returns
        -------
        StabilityMap
            Equal to the one written.
        """
        return cls(
            omega=np.asarray(data["omega"], dtype=float), delta=np.asarray(data["delta"], dtype=float),
            rate=np.asarray(data["floquet_rate"], dtype=float),
            corollary1=np.asarray(data["corollary1_certified"], dtype=bool),
            amplitude=np.asarray(data["amplitude"], dtype=float),
            rate_a=np.asarray(data["floquet_rate_amplitude"], dtype=float),
            sdp_points=np.asarray(data["sdp_points"], dtype=float).reshape(-1, 3),
            K=float(data["K"]), p1=float(data["p1"]), seconds=float(data["seconds"]),
        )

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, StabilityMap):
            return NotImplemented
        return all(np.array_equal(getattr(self, f.name), getattr(other, f.name), equal_nan=True)
                   for f in dataclasses.fields(self))

    __hash__ = None  # type: ignore[assignment]  # arrays are not hashable


def _rate(setup: Setup, omega: float, delta: float) -> float:
    s = dataclasses.replace(setup, orbit=dataclasses.replace(setup.orbit, omega=omega))
    return floquet(orbit_system(s, delta=delta, fast=True)).rate


def _map_task(task: tuple[Any, ...]) -> Any:
    """One task of :func:`stability_map` (top-level, for worker processes).

    ``("row", setup, W, delta, delta_a, a_eq)``: row j of the three grids, the (omega, delta)
    panel at ``delta`` and the (omega, a) panel at ``delta_a = K a_j^2``;
    ``("sdp", setup, omega, delta, degree)``: one SDP-certified point (nan: not certified).
    """
    if task[0] == "row":
        _, setup, W, d, d_a, a_eq = task
        p1, K = setup.plant.p1_fwd, setup.control.K
        return ([_rate(setup, w, d) for w in W], [corollary1(p1, a_eq, w, K).certified for w in W],
                [_rate(setup, w, d_a) for w in W])
    _, setup, w, d, degree = task
    s = dataclasses.replace(setup, orbit=dataclasses.replace(setup.orbit, omega=w))
    sys = orbit_system(s, delta=d, fast=True)
    fl = floquet(sys)
    if not fl.stable:
        return math.nan
    c = PeriodicLyapunovProblem(sys, degree).solve(0.9 * fl.rate)
    return c.rate if c.certified else math.nan


def stability_map(
    setup: Setup, omega: tuple[float, float] = (1.0, 12.0), delta: tuple[float, float] = (0.005, 1.5),
    amplitude: tuple[float, float] = (0.02, 0.5), n: int = 30, sdp_n: int = 6, degree: int = 4,
    progress: bool | ProgressCallback | None = None, executor: ExecutorSpec = None,
    store: str | os.PathLike[str] | None = None,
) -> StabilityMap:
    """Floquet rate alpha_star over the grids, Corollary 1's region and SDP-certified points.

    ``sdp_n`` x ``sdp_n`` points of the (omega, delta) grid also get a periodic
    certificate at 0.9 alpha_star (markers in the plot); 0 skips them. The work is
    ``n`` rows and ``sdp_n**2`` SDP points, run where ``executor`` says (see
    :mod:`ebvs_cert.executor`); the map is the same wherever it runs.

    Parameters
    ----------
    setup : Setup
        Plant (forward p1) and gain K.
    omega, delta, amplitude : tuple of float
        Ranges of the axes (delta on a log scale).
    n : int
        Points per axis.
    sdp_n : int
        Points per axis of the SDP sub-grid (0: none).
    degree : int
        Degree of P(theta) for those points.
    progress : bool or callable, optional
        ``progress(done, total)`` after each row or SDP point, or True for a progress bar.
    executor : str, concurrent.futures.Executor, dask.distributed.Client or Runner, optional
        Where the rows and points are computed: serial by default, ``"processes[:N]"``,
        ``"dask-local[:N]"``, ``"dask:ADDRESS"``, or an executor or client.
    store : str or pathlib.Path, optional
        Directory of finished rows and points: a rerun (or an interrupted run resumed)
        computes only the missing ones.

    Returns
    -------
    StabilityMap
        The grids of alpha_star and the certified points.

    Raises
    ------
    ConfigError
        If the SDP of this degree is too large to solve here.
    ExecutorError
        If the executor cannot be used.
    """
    t0 = time.perf_counter()
    W = np.linspace(*omega, n)
    D = np.geomspace(*delta, n)
    A = np.linspace(*amplitude, n)
    p1 = setup.plant.p1_fwd
    K = setup.control.K
    sdp = [(float(w), float(d)) for w in np.linspace(*omega, sdp_n) for d in np.geomspace(*delta, sdp_n)]
    # the SDP points first: they are the longest tasks, started first they balance the workers
    tasks: list[tuple[Any, ...]] = [("sdp", setup, w, d, degree) for w, d in sdp]
    tasks += [("row", setup, W, D[j], K * A[j] ** 2, math.sqrt(D[j] / K)) for j in range(n)]
    out = map_tasks(_map_task, tasks, executor=executor, progress=as_progress(progress, "stability map"),
                    store=store)
    vals, rows = out[:len(sdp)], out[len(sdp):]
    rate = np.array([r[0] for r in rows], dtype=float).reshape(n, n)
    cor = np.array([r[1] for r in rows], dtype=bool).reshape(n, n)
    rate_a = np.array([r[2] for r in rows], dtype=float).reshape(n, n)
    pts = np.array([(w, d, v) for (w, d), v in zip(sdp, vals)], dtype=float).reshape(-1, 3)
    return StabilityMap(W, D, rate, cor, A, rate_a, pts, K, p1, time.perf_counter() - t0)


def _corollary1_over_amplitude(m: StabilityMap) -> np.ndarray:
    """Where Corollary 1 certifies on the (a, omega) grid of ``m`` (bool, shape of ``m.rate_a``).

    Beyond delta_dagger the corollary does not apply (its first condition, checked here
    without the integral); below it :func:`corollary1` decides (mu > 0).
    """
    out = np.zeros((len(m.amplitude), len(m.omega)), dtype=bool)
    for i, w in enumerate(m.omega):
        d_dag = delta_dagger(m.p1, float(w))
        for j, a in enumerate(m.amplitude):
            if 0 < m.K * a**2 <= d_dag:
                out[j, i] = corollary1(m.p1, float(a), float(w), m.K).certified
    return out


def _points(k: int) -> str:
    return f"{k} point" + ("" if k == 1 else "s")


def plot_stability_map(m: StabilityMap, path: str | None = None, setup: Setup | None = None) -> Any:
    """Two panels: delta vs omega and a vs omega, coloured by alpha_star.

    Both panels carry the stability boundary (alpha* = 0), Corollary 1's region (hatched)
    and bound (dashed), and the SDP-certified points (the right panel at a = sqrt(delta / K));
    one legend below them.

    Parameters
    ----------
    m : StabilityMap
        The computed map.
    path : str, optional
        Where to save a PNG (nothing saved by default).
    setup : Setup, optional
        Marked with a star when given.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """

    import matplotlib.pyplot as plt
    from matplotlib.colors import Normalize, TwoSlopeNorm
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    fig, axes = plt.subplots(1, 2, figsize=(12.5, 5.6), layout="constrained")
    lo = float(np.nanmin([m.rate.min(), m.rate_a.min()]))
    hi = float(np.nanmax([m.rate.max(), m.rate_a.max()]))
    # diverging at 0 when some orbits are unstable, otherwise a plain sequential scale
    norm = TwoSlopeNorm(vmin=lo, vcenter=0.0, vmax=hi) if lo < 0 < hi else Normalize(lo, hi)
    cmap = "RdYlGn" if lo < 0 < hi else "viridis"
    sdp_ok = np.isfinite(m.sdp_points[:, 2]) if len(m.sdp_points) else np.zeros(0, dtype=bool)
    panels = (
        (axes[0], m.delta, m.rate, m.corollary1, [delta_dagger(m.p1, w) for w in m.omega],
         m.sdp_points[:, 1] if len(m.sdp_points) else np.zeros(0),
         None if setup is None else setup.delta, "delta = K a^2 [-]",
         f"over (omega, delta) at p1 = {m.p1:g} 1/s"),
        (axes[1], m.amplitude, m.rate_a, _corollary1_over_amplitude(m),
         [math.sqrt(delta_dagger(m.p1, w) / m.K) for w in m.omega],
         np.sqrt(m.sdp_points[:, 1] / m.K) if len(m.sdp_points) else np.zeros(0),
         None if setup is None else setup.orbit.a, "orbit amplitude a [m]",
         f"over (omega, a) at K = {m.K:g}"),
    )
    for ax, y, rate, cor, bound, sdp_y, setup_y, ylabel, where in panels:
        pc = ax.pcolormesh(m.omega, y, rate, cmap=cmap, norm=norm, shading="auto")
        if ax is axes[0]:
            ax.set_yscale("log")
        # the grid's range (the edge cells show half): curves beyond are cut, markers on the edge are not
        ax.set(xlim=(m.omega[0], m.omega[-1]), ylim=(y[0], y[-1]))
        if rate.min() < 0 < rate.max():
            ax.contour(m.omega, y, rate, levels=[0.0], colors="k", linewidths=1.5)
        if cor.any():
            ax.contourf(m.omega, y, cor.astype(float), levels=[0.5, 1.5], colors="none", hatches=["//"])
        ax.plot(m.omega, bound, "b--", lw=2)
        if len(sdp_y):
            inside = (sdp_y >= y[0]) & (sdp_y <= y[-1])
            for sel, style in ((sdp_ok & inside, {"marker": "o", "mfc": "none", "mec": "k"}),
                               (~sdp_ok & inside, {"marker": "x", "color": "k"})):
                if sel.any():  # an empty unclipped line would stretch the layout to the origin
                    ax.plot(m.sdp_points[sel, 0], sdp_y[sel], ls="none", ms=7, clip_on=False, zorder=5, **style)
        if setup is not None and setup_y is not None:
            ax.plot(setup.orbit.omega, setup_y, "*", ms=14, color="m", mec="w")
        ax.set_xlabel("orbit frequency omega [rad/s]")
        ax.set_ylabel(ylabel)
        ax.set_title(f"Floquet rate alpha* {where}")
        fig.colorbar(pc, ax=ax, label="Floquet rate alpha* [1/s]")
    handles = [Patch(facecolor="none", edgecolor="k", hatch="//", label="Corollary 1 certifies (hatched)"),
               Line2D([], [], color="b", ls="--", lw=2,
                      label="Corollary 1 bound: delta_dagger, a_dagger = sqrt(delta_dagger / K)")]
    if lo < 0 < hi:
        handles.append(Line2D([], [], color="k", lw=1.5, label="stability boundary alpha* = 0"))
    if len(m.sdp_points):
        handles += [Line2D([], [], ls="none", marker="o", mfc="none", mec="k",
                           label=f"SDP certifies 0.9 alpha* with a periodic P(t) ({_points(int(sdp_ok.sum()))})"),
                    Line2D([], [], ls="none", marker="x", color="k",
                           label=f"SDP does not certify ({_points(int((~sdp_ok).sum()))})")]
    if setup is not None:
        handles.append(Line2D([], [], ls="none", marker="*", ms=12, color="m", label="this setup"))
    fig.legend(handles=handles, loc="outside lower center", ncol=3, fontsize=8)
    fig.suptitle("Stability map of the orbit: Floquet rate alpha*, Corollary 1's region and SDP certificates")
    if path:
        fig.savefig(path, dpi=120)
    return fig
