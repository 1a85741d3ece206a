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
    """Counts, estimates, command and latency of a run log.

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
    t = (log["t_end_us"] - (log["t_end_us"][0] if len(log["t_end_us"]) else 0)) * 1e-6
    fig, ax = plt.subplots(3, 1, figsize=(10, 7), sharex=True, constrained_layout=True)
    ax[0].plot(t, log["n_q"], lw=0.8, label="K1 net count")
    ax[0].plot(t, log["n_l"], lw=0.8, label="K2 net count")
    ax[0].legend(fontsize=8)
    ax[1].plot(t, log["xv_hat"], lw=0.8, label="xv_hat")
    ax[1].plot(t, log["v_hat"], lw=0.8, label="v_hat")
    ax[1].plot(t, log["u"], lw=0.8, label="u")
    stops = log["flags"] > 0
    if stops.any():
        ax[1].axvline(t[stops][0], color="r", ls="--", label="safe stop")
    ax[1].legend(fontsize=8)
    ax[2].plot(t, log["latency_us"], lw=0.8)
    ax[2].set(xlabel="t [s]", ylabel="window-to-command latency [us]")
    if out:
        fig.savefig(out, dpi=110)
    return fig
