"""Fig. 5A / 5B in the paper's plot form: position and velocity with the amplitude dashed, phase portrait.

Computing is :func:`ebvs_cert.sim.closed_loop.simulate`; this module only draws its result
(matplotlib; the ``paper_checks`` scripts select the Agg backend).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..sim.closed_loop import SimulationResult
from ..sim.plots import legend_outside

__all__ = ["plot_fig5"]

#: Colours of the phase portrait's start and end markers (the paper's).
START_COLOUR, END_COLOUR = "green", "red"


def plot_fig5(res: SimulationResult, a: float, omega: float, path: str | None = None, title: str = "") -> Any:
    """Position and velocity against time with +-a (+-a omega) dashed, and the phase portrait.

    Where the target moves (Fig. 5B) the dashed lines follow it: target +- a, and the
    portrait is drawn relative to the target. The portrait marks the first sample green
    and the last red, as the paper does.

    Parameters
    ----------
    res : SimulationResult
        The closed-loop run.
    a : float
        The orbit's amplitude [m].
    omega : float
        The orbit's angular frequency [rad/s].
    path : str, optional
        Save the figure here (PNG); None: not saved.
    title : str
        The figure's title (default: fixed or switched target, and the orbit).

    Returns
    -------
    matplotlib.figure.Figure
        Three panels: x(t), xdot(t), the phase portrait.
    """
    import matplotlib.pyplot as plt

    t, x, v, tgt = res.t, res.x, res.v, res.target
    moving = bool(np.any(tgt))
    span = f"t = {t[0]:.0f}-{t[-1]:.1f} s"
    fig = plt.figure(figsize=(13, 6.5), constrained_layout=True)
    fig.suptitle(title or ("Closed loop with a switched target" if moving else "Closed loop, fixed target")
                 + f": a = {a:.4g} m, omega = {omega:.4g} rad/s")
    grid = fig.add_gridspec(2, 2, width_ratios=(1.6, 1))
    ax_x, ax_v, ax_p = fig.add_subplot(grid[0, 0]), fig.add_subplot(grid[1, 0]), fig.add_subplot(grid[:, 1])
    ax_x.plot(t, x, lw=1, label="x")
    ax_x.plot(t, tgt + a, "k--", lw=0.9, label="target +- a" if moving else "+- a")
    ax_x.plot(t, tgt - a, "k--", lw=0.9)
    if moving:
        ax_x.plot(t, tgt, "r:", lw=0.9, label="target")
    ax_x.set(xlabel="t [s]", ylabel="x [m]", xlim=(t[0], t[-1]), title=f"position, {span}")
    legend_outside(ax_x)
    ax_v.plot(t, v, lw=1, color="C1", label="xdot")
    for s in (1, -1):
        ax_v.axhline(s * a * omega, color="k", ls="--", lw=0.9, label="+- a omega" if s > 0 else None)
    ax_v.set(xlabel="t [s]", ylabel="xdot [m/s]", xlim=(t[0], t[-1]), title=f"velocity, {span}")
    legend_outside(ax_v)
    xr = x - tgt
    ax_p.plot(xr, v, lw=0.6, color="C0", label="robot")
    th = np.linspace(0, 2 * np.pi, 200)
    ax_p.plot(a * np.sin(th), a * omega * np.cos(th), "k--", lw=0.9, label="orbit (a, a omega)")
    ax_p.plot(xr[0], v[0], "o", color=START_COLOUR, ms=8, label=f"start (t = {t[0]:.0f} s)")
    ax_p.plot(xr[-1], v[-1], "o", color=END_COLOUR, ms=8, label=f"end (t = {t[-1]:.1f} s)")
    ax_p.set(xlabel="x - target [m]" if moving else "x [m]", ylabel="xdot [m/s]",
             title=f"phase portrait, {span}" + (" (relative to the target)" if moving else ""))
    ax_p.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=2)
    if path:
        fig.savefig(path, dpi=110)
    return fig
