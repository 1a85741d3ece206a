"""The sampled loop's rate against the window grid's phase, drawn.

One panel: the exact rate (the spectral radius of each phase's lifted monodromy) and the
certified rate at every phase computed, the phase the simulator and the runtime run, the worst
phase, and the worst-case exact rate as a line. Between the computed phases nothing is drawn
as proved: the markers are the certificates, the thin line only joins them.

Examples
--------
>>> from ebvs_cert.setup import paper_setup
>>> from ebvs_cert.certify.loop_models import certify_sampled_loop
>>> c = certify_sampled_loop(paper_setup(), phases=4, refine=False, iss=False)
>>> fig = plot_phase_rates(c)
>>> len(fig.axes)
1
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..exceptions import ConfigError
from .loop_models import LoopCertificate

__all__ = ["plot_phase_rates"]

#: Above this many phases the markers are drawn small.
DENSE_PHASES = 100


def plot_phase_rates(cert: LoopCertificate | dict[str, Any], path: str | Path | None = None) -> Any:
    """Draw a sampled certificate's exact and certified rate against the grid's phase.

    Parameters
    ----------
    cert : LoopCertificate or dict
        A ``sampled`` certificate (:func:`~ebvs_cert.certify.loop_models.certify_sampled_loop`),
        or its ``to_dict()``.
    path : str or Path, optional
        Write the figure there (PNG).

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    ConfigError
        If the certificate is not the sampled model's.
    """
    # a bare Figure draws with Agg whatever pyplot's backend is, and leaves that backend alone
    from matplotlib.figure import Figure

    out = cert.to_dict() if isinstance(cert, LoopCertificate) else cert
    if out.get("model") != "sampled":
        raise ConfigError(f"the rate against the grid's phase is the sampled model's, not {out.get('model')!r}'s")
    cases = sorted(out["cases"], key=lambda c: c["phase"])
    ph = [c["phase"] * 1e3 for c in cases]
    exact = [c["rate"] for c in cases]
    certified = [c["certified_rate"] for c in cases]
    fig = Figure(figsize=(8.0, 4.2), layout="constrained")
    ax = fig.subplots()
    dense = len(cases) > DENSE_PHASES  # thousands of phases (--phases us): small markers
    ax.plot(ph, exact, "-", color="0.75", lw=1, zorder=1)
    ax.plot(ph, exact, "o", color="tab:blue", ms=2 if dense else 6, label="exact rate (lifted monodromy)", zorder=3)
    ok = [(p, r) for p, r in zip(ph, certified) if r is not None]
    if ok:
        ax.plot([p for p, _ in ok], [r for _, r in ok], "x", color="tab:green", ms=2 if dense else 7,
                mew=0.6 if dense else 1.8, label="certified rate (verified Lyapunov sequence)", zorder=4)
    refused = [p for p, r in zip(ph, certified) if r is None]
    if refused:
        ax.plot(refused, [min(exact)] * len(refused), "v", color="tab:red", ms=7, label="not certified")
    ax.axhline(out["floquet_rate"], color="tab:blue", ls="--", lw=1,
               label=f"worst exact rate {out['floquet_rate']:.5g} /s")
    run = out.get("running_phase") or {}
    if run.get("phase") is not None and run.get("rate") is not None:
        ax.plot([run["phase"] * 1e3], [run["rate"]], "*", color="tab:orange", ms=16, zorder=5, clip_on=False,
                label=f"the simulator's and the runtime's phase ({run['rate']:.5g} /s)")
    if out.get("certified_rate") is not None:
        ax.axhline(out["certified_rate"], color="tab:green", ls=":", lw=1,
                   label=f"certified {out['certified_rate']:.5g} /s")
    setup = out.get("setup") or {}
    dt = setup.get("dt")
    ax.set_xlim(0.0, dt * 1e3 if dt else max(ph) * 1.05 + 1e-9)
    ax.set_xlabel("phase of the window grid [ms]")
    ax.set_ylabel("decay rate [1/s]")
    what = (f"switch {setup['switch']}, window {setup['dt'] * 1e3:g} ms, median {setup['median']}"
            if {"switch", "dt", "median"} <= set(setup) else "")
    ax.set_title("sampled loop: rate against the grid's phase" + (f" ({what})" if what else "")
                 + "\nproved at the markers only, not between them", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    if path is not None:
        fig.savefig(str(path), dpi=120)
    return fig
