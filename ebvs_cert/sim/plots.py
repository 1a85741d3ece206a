"""Figures of a closed-loop run, and the axis helpers the package's figures share.

:func:`plot_simulation` draws a :class:`~ebvs_cert.sim.closed_loop.SimulationResult`: the
position against the target orbit over the whole run, the phase portrait of the last 10 s,
the two estimates against the true values over a stated zoom, and the command. The helpers
(:func:`robust_limits`, :func:`clip_axis`, :func:`legend_outside`) keep outliers from
flattening a panel and legends off the data; the runtime's run-log and the paper's figures
use them too.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..setup import paper_setup

__all__ = ["plot_simulation", "robust_limits", "clip_axis", "legend_outside", "ZOOM_SECONDS",
           "PORTRAIT_SECONDS"]

#: Length of the estimates' zoom [s] (the last part of the run; the whole run when shorter).
ZOOM_SECONDS = 6.0
#: Length of the phase portrait's tail [s].
PORTRAIT_SECONDS = 10.0


def robust_limits(values: Sequence[float] | np.ndarray, fence: float = 1.0, pad: float = 0.05,
                  quantile: float = 1.0) -> tuple[float, float, int]:
    """Axis limits that hold the bulk of ``values``: outliers beyond a fence are left out.

    The bulk spans the ``quantile`` and ``100 - quantile`` percentiles; a value more than
    ``fence`` times that span beyond it is an outlier (a start-up transient, a jump of the
    target). The limits are the extremes of the other values, padded by ``pad`` of their span.
    Meant for plotted series (a hundred samples or more: with a handful, the percentiles are
    the extremes themselves).

    Parameters
    ----------
    values : array_like
        The data of the panel (NaN and inf are ignored).
    fence : float
        How far beyond the bulk a value still counts, in bulk spans.
    pad : float
        Margin on each side, as a fraction of the span.
    quantile : float
        Percentile [%] that bounds the bulk on each side.

    Returns
    -------
    tuple of (float, float, int)
        Lower limit, upper limit and the number of finite values outside them. ``(-1, 1, 0)``
        when there is no finite value.

    Examples
    --------
    >>> v = np.r_[250.0, np.sin(np.linspace(0.0, 20.0, 500))]  # a start-up outlier, then the signal
    >>> lo, hi, n_out = robust_limits(v)
    >>> n_out, bool(-1.2 < lo < -1.0 < 1.0 < hi < 1.2)
    (1, True)
    """
    v = np.asarray(values, dtype=float).ravel()
    v = v[np.isfinite(v)]
    if not len(v):
        return -1.0, 1.0, 0
    q_lo, q_hi = np.percentile(v, [quantile, 100.0 - quantile])
    span = q_hi - q_lo
    inside = v[(v >= q_lo - fence * span) & (v <= q_hi + fence * span)]
    lo, hi = float(inside.min()), float(inside.max())
    margin = pad * (hi - lo) if hi > lo else max(abs(hi), 1.0) * pad
    lo, hi = lo - margin, hi + margin
    # counted against the padded limits: a value past the fence but within the padding is drawn
    return lo, hi, int(np.count_nonzero((v < lo) | (v > hi)))


def clip_axis(ax: Any, t: np.ndarray, values: Sequence[np.ndarray], unit: str = "",
              what: str = "samples") -> int:
    """Set the y-limits of ``ax`` to the bulk of ``values`` and mark what lies beyond.

    Points off the scale are drawn as triangles on the edge they cross, and a note in the
    note beside the panel says how many there are and the largest of them (so nothing is hidden).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The panel, already drawn.
    t : numpy.ndarray
        The abscissa of every series.
    values : sequence of numpy.ndarray
        The series drawn, each the length of ``t``, in the units of the axis.
    unit : str
        Unit of the values for the note, e.g. ``"ms"``.
    what : str
        What a value is, for the note (``"windows"``, ``"samples"``).

    Returns
    -------
    int
        The number of values off the scale (0: the limits hold every value).
    """
    data = np.concatenate([np.asarray(v, dtype=float).ravel() for v in values]) if len(values) else np.empty(0)
    lo, hi, n_out = robust_limits(data)
    ax.set_ylim(lo, hi)
    if not n_out:
        return 0
    tt = np.concatenate([np.asarray(t, dtype=float)] * len(values))
    finite = np.isfinite(data)
    above, below = finite & (data > hi), finite & (data < lo)
    for sel, edge, marker in ((above, hi, "^"), (below, lo, "v")):
        if sel.any():
            ax.plot(tt[sel], np.full(int(sel.sum()), edge), marker, color="r", ms=6, clip_on=False, zorder=6,
                    label=None)
    k = int(np.nanargmax(np.abs(np.where(finite & (above | below), data, np.nan))))
    value = f"{data[k]:.3g} {unit}".strip()
    ax.annotate(f"{n_out} {what}\noff scale (red\ntriangles); largest\n{value} at\nt = {tt[k]:.3g} s",
                xy=(1.01, 0.0), xycoords="axes fraction", va="bottom", ha="left", fontsize=8, color="r",
                annotation_clip=False)
    return n_out


def legend_outside(ax: Any, **kw: Any) -> Any:
    """A legend to the right of the panel, off the data.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The panel.
    **kw
        Passed to :meth:`matplotlib.axes.Axes.legend` (font size 8 unless given).

    Returns
    -------
    matplotlib.legend.Legend
        The legend.
    """
    kw.setdefault("fontsize", 8)
    return ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, **kw)


def plot_simulation(res: Any, path: str | None = None, a: float | None = None,
                    omega: float | None = None, title: str = "") -> Any:
    """Position against the target orbit, phase portrait, estimates against truth, command.

    The position and the command cover the whole run; the phase portrait its last 10 s
    (:data:`PORTRAIT_SECONDS`); the estimates the last 6 s (:data:`ZOOM_SECONDS`), marked
    on the position panel. Each panel's title states its time range.

    Parameters
    ----------
    res : SimulationResult
        The run (:func:`ebvs_cert.sim.closed_loop.simulate`).
    path : str, optional
        Save the figure here; None: not saved.
    a, omega : float, optional
        The target orbit's amplitude [m] and angular frequency [rad/s]; the paper's by default.
    title : str
        The figure's title (default: what is fed back, the run's length and the orbit).

    Returns
    -------
    matplotlib.figure.Figure
        Five panels: position, phase portrait, x xdot and xdot with their estimates, command.
    """
    import matplotlib.pyplot as plt

    s = paper_setup()
    a = s.orbit.a if a is None else a
    omega = s.orbit.omega if omega is None else omega
    t, xr = res.t, res.x - res.target
    t0, t1 = float(t[0]), float(t[-1])
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    fed = "exact x xdot and xdot fed back (no camera)" if res.ideal else "estimates from the event camera fed back"
    fig = plt.figure(figsize=(14, 9.5), constrained_layout=True)
    fig.suptitle(title or f"Closed-loop simulation, {t1 - t0 + dt:.4g} s: {fed}; target orbit a = {a:.4g} m, "
                 f"omega = {omega:.4g} rad/s")
    grid = fig.add_gridspec(3, 2)
    ax_x, ax_p = fig.add_subplot(grid[0, 0]), fig.add_subplot(grid[0, 1])
    ax_xv, ax_v = fig.add_subplot(grid[1, 0]), fig.add_subplot(grid[1, 1])
    ax_u = fig.add_subplot(grid[2, :])
    z0 = max(t0, t1 - ZOOM_SECONDS)
    zoom = t >= z0
    span = f"t = {z0:.1f}-{t1:.1f} s"

    ax_x.plot(t, res.x, lw=1, label="x (robot)")
    ax_x.plot(t, res.target + a * np.sin(omega * t), "k--", lw=0.8, label="target orbit")
    if np.any(res.target):
        ax_x.plot(t, res.target, "r", lw=1, label="target (centre)")
    if z0 > t0:
        ax_x.axvspan(z0, t1, color="0.9", zorder=0, label="zoom of the estimates")
    ax_x.set(xlabel="t [s]", ylabel="x [m]", xlim=(t0, t1),
             title=f"position against the target orbit, whole run (t = {t0:.0f}-{t1:.1f} s)")
    legend_outside(ax_x)

    p0 = max(t0, t1 - PORTRAIT_SECONDS)
    tail = t >= p0
    ax_p.plot(xr[tail], res.v[tail], lw=1, label="robot")
    th = np.linspace(0, 2 * np.pi, 200)
    ax_p.plot(a * np.sin(th), a * omega * np.cos(th), "k--", lw=1, label="target orbit")
    ax_p.set(xlabel="x - target [m]", ylabel="xdot [m/s]",
             title=f"phase portrait, t = {p0:.1f}-{t1:.1f} s")
    legend_outside(ax_p)

    est = "events in K1" if not res.ideal else "fed back"
    ax_xv.plot(t[zoom], xr[zoom] * res.v[zoom], lw=1, color="k", label="x xdot (true)")
    ax_xv.plot(t[zoom], res.xv_hat[zoom], lw=0.9, color="C1", alpha=0.9, label=f"xv_hat ({est})")
    ax_xv.set(xlabel="t [s]", ylabel="x xdot [m^2/s]", xlim=(z0, t1),
              title=f"estimate of x xdot against the truth, {span}")
    clip_axis(ax_xv, t[zoom], [xr[zoom] * res.v[zoom], res.xv_hat[zoom]], "m^2/s")
    legend_outside(ax_xv)
    est = "events in K2" if not res.ideal else "fed back"
    ax_v.plot(t[zoom], res.v[zoom], lw=1, color="k", label="xdot (true)")
    ax_v.plot(t[zoom], res.v_hat[zoom], lw=0.9, color="C3", alpha=0.9, label=f"v_hat ({est})")
    ax_v.set(xlabel="t [s]", ylabel="xdot [m/s]", xlim=(z0, t1),
             title=f"estimate of xdot against the truth, {span}")
    clip_axis(ax_v, t[zoom], [res.v[zoom], res.v_hat[zoom]], "m/s")
    legend_outside(ax_v)

    ax_u.plot(t, res.u, lw=0.8, label="u (generated C law)")
    ax_u.set(xlabel="t [s]", ylabel="u [-] (PWM duty cycle)", xlim=(t0, t1),
             title=f"command of the generated C controller, whole run (t = {t0:.0f}-{t1:.1f} s)")
    legend_outside(ax_u)
    if path:
        fig.savefig(path, dpi=110)
    return fig
