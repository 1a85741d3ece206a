"""The runtime's per-window log: one CSV row per window, read back as columns and plotted.

Columns (:data:`LOG_FIELDS`): window index, window end [us of sensor time], net counts of
K1 and K2, events in the window, the estimates xv_hat [m^2/s] and v_hat [m/s] (Theorem 1), the
command u, the window-to-command latency [us], the packet flags and the watchdog's status
(``ok`` or the reason of the safe stop).
"""

from __future__ import annotations

import csv
import os
from typing import IO, Any

import numpy as np

from ..sim.plots import clip_axis, legend_outside

__all__ = ["LOG_FIELDS", "open_run_log", "read_run_log", "plot_run_log"]

#: The log's columns, in order.
LOG_FIELDS = ("window", "t_end_us", "n_q", "n_l", "events", "xv_hat", "v_hat", "u", "latency_us", "flags",
              "status")


def open_run_log(path: str | os.PathLike) -> tuple[IO[str], Any]:
    """Create a run log with its header row.

    Parameters
    ----------
    path : str or os.PathLike
        The CSV file (overwritten).

    Returns
    -------
    tuple
        The open file (the caller closes it) and a :func:`csv.writer` on it.
    """
    fh = open(path, "w", newline="")
    writer = csv.writer(fh)
    writer.writerow(LOG_FIELDS)
    return fh, writer


def read_run_log(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """The per-window log as columns.

    Parameters
    ----------
    path : str or os.PathLike
        A log written by :func:`ebvs_cert.runtime.loop.run`.

    Returns
    -------
    dict of str to numpy.ndarray
        One array per :data:`LOG_FIELDS` name; floats, except ``status`` (strings).
    """
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        return {k: np.empty(0) for k in LOG_FIELDS}
    out = {k: np.array([r[k] for r in rows]) for k in LOG_FIELDS}
    for k in LOG_FIELDS[:-1]:
        out[k] = out[k].astype(float)
    return out


def plot_run_log(path: str | os.PathLike, out: str | os.PathLike | None = None) -> Any:
    """Counts, estimates and command, and latency of a run log, against sensor time.

    The latency panel holds the bulk of the windows: an outlier such as the first window's
    (the law's and the counter's first call) is drawn as a triangle on the panel's edge and
    noted with its value, so it does not flatten the rest.

    Parameters
    ----------
    path : str or os.PathLike
        A log written by :func:`ebvs_cert.runtime.loop.run`.
    out : str or os.PathLike, optional
        Where to save the figure (PNG, PDF, ...); None: not saved.

    Returns
    -------
    matplotlib.figure.Figure
        Three panels: net counts, estimates and command (with the safe stop), latency.
    """
    import matplotlib.pyplot as plt

    log = read_run_log(path)
    n = len(log["t_end_us"])
    t = (log["t_end_us"] - (log["t_end_us"][0] if n else 0)) * 1e-6
    dt_ms = float(np.median(np.diff(log["t_end_us"]))) * 1e-3 if n > 1 else float("nan")
    fig, ax = plt.subplots(3, 1, figsize=(11, 8), sharex=True, constrained_layout=True)
    stops = log["flags"] > 0
    head = f"Run log {os.path.basename(os.fspath(path))}: {n} windows"
    if n > 1:
        head += f" of {dt_ms:.3g} ms, t = 0-{t[-1]:.2f} s"
    if stops.any():
        head += f"; safe stop at t = {t[stops][0]:.3g} s ({log['status'][stops][0]})"
    fig.suptitle(head)
    ax[0].plot(t, log["n_q"], lw=0.8, label="K1 net count")
    ax[0].plot(t, log["n_l"], lw=0.8, label="K2 net count")
    ax[0].set(ylabel="net count [events / window]", title="net event counts of the two kernels per window")
    ax[1].plot(t, log["xv_hat"], lw=0.8, label="xv_hat [m^2/s]")
    ax[1].plot(t, log["v_hat"], lw=0.8, label="v_hat [m/s]")
    ax[1].plot(t, log["u"], lw=0.8, label="u [-] (duty cycle)")
    ax[1].set(ylabel="xv_hat [m^2/s], v_hat [m/s], u [-]", title="estimates (Theorem 1) and the command sent")
    lat = log["latency_us"] * 1e-3
    ax[2].plot(t, lat, lw=0.8, label="per window")
    if np.isfinite(lat).any():
        for q, ls in ((50, ":"), (99, "--")):
            ax[2].axhline(np.nanpercentile(lat, q), color="k", ls=ls, lw=0.8,
                          label=f"{'median' if q == 50 else 'p99'}: {np.nanpercentile(lat, q):.3g} ms")
    clip_axis(ax[2], t, [lat], "ms", what="windows")
    ax[2].set(xlabel="t [s] (sensor time since the first window's end)",
              ylabel="latency [ms]", title="latency from the window's end to its command")
    if n:
        ax[2].set_xlim(t[0], t[-1] if n > 1 else t[0] + 1e-3)
    for k, a in enumerate(ax):
        if stops.any():
            a.axvline(t[stops][0], color="r", ls="--", label="safe stop" if k < 2 else None)
        legend_outside(a)
    if out:
        fig.savefig(out, dpi=110)
    return fig
