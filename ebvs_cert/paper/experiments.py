"""The paper's experiments in simulation: the Table 1 estimator study, Fig. 5A and Fig. 5B."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from ..setup import paper_setup
from ..sim.closed_loop import SimConfig, plot_simulation, simulate
from .figures import plot_fig5
from .printed import FIG5A, FIG5B
from .registry import Claim, numeric_claim, qualitative_claim
from .table1 import table1_claims

__all__ = ["table1_claims", "fig5a_claims", "fig5b_claims", "simulation_claims"]


def _with_switch(setup, switch):
    return dataclasses.replace(setup, control=dataclasses.replace(setup.control, switch=switch))


def _save_fig5(res, setup, path, title):
    import matplotlib.pyplot as plt

    plt.close(plot_fig5(res, setup.orbit.a, setup.orbit.omega, path, title))


def _v_hat_switch_explain(printed: float, reproduced: float) -> str | None:
    if reproduced < printed:
        return ("law (8) switched on sign(v_hat), as printed: after each reversal the pixels need 2C "
                "of contrast before firing again, v_hat stays near 0 and the friction constant p3 is "
                "blended away, so the loop drives less; switched on the orbit's velocity (the switching "
                "the linearisation assumes) the amplitude matches, see fig5a.amplitude_reference_switch")
    return None


def fig5a_claims(out_dir: str | None = None) -> list[Claim]:
    """Fig. 5A in simulation: the closed loop with events settles on the orbit.

    Parameters
    ----------
    out_dir : str, optional
        Folder for the figures: the paper's plot form ``fig5a_paper.png`` (law (8) switched on
        v_hat) and ``fig5a_paper_reference_switch.png``, and the diagnostics ``fig5a.png``,
        ``fig5a_reference_switch.png``.

    Returns
    -------
    list of Claim
        Amplitude and period, for law (8) switched on v_hat and on the reference.
    """
    s = paper_setup()
    runs = {sw: simulate(_with_switch(s, sw), SimConfig(duration=30.0)) for sw in ("v_hat", "reference")}
    if out_dir:
        plot_simulation(runs["v_hat"], f"{out_dir}/fig5a.png", title="Fig. 5A: fixed target, events in the loop")
        plot_simulation(runs["reference"], f"{out_dir}/fig5a_reference_switch.png",
                        title="Fig. 5A, law switched on the orbit's velocity")
        for sw, name in (("v_hat", "fig5a_paper"), ("reference", "fig5a_paper_reference_switch")):
            _save_fig5(runs[sw], s, f"{out_dir}/{name}.png", f"Fig. 5A: fixed target, law (8) switched on {sw}")
    for sw, r in runs.items():
        m = r.metrics
        print(f"Fig. 5A ({sw} switch): amplitude {m['amplitude']:.4f} m (a = {FIG5A['a']}), centre "
              f"{m['center']:+.4f} m, period {m['period']:.4f} s, orbit error rms {m['orbit_error_rms']:.4f} m, "
              f"{r.events_total} events, {r.realtime_factor:.1f}x real time")
    m, mr = runs["v_hat"].metrics, runs["reference"].metrics
    return [
        numeric_claim("fig5a.amplitude", "the robot settles on the orbit: amplitude a", FIG5A["a"],
                      m["amplitude"], tol=FIG5A["amplitude_tol"], explain=_v_hat_switch_explain),
        numeric_claim("fig5a.period", "the robot settles on the orbit: period 2 pi / omega",
                      FIG5A["period"], m["period"], tol=FIG5A["period_tol"]),
        numeric_claim("fig5a.amplitude_reference_switch",
                      "amplitude a, law (8) switched on the orbit's velocity", FIG5A["a"], mr["amplitude"],
                      tol=FIG5A["amplitude_tol"]),
        numeric_claim("fig5a.period_reference_switch",
                      "period 2 pi / omega, law (8) switched on the orbit's velocity", FIG5A["period"],
                      mr["period"], tol=FIG5A["period_tol"]),
    ]


def fig5b_claims(out_dir: str | None = None) -> list[Claim]:
    """Fig. 5B in simulation: the orbit follows a target switched by +-0.085 m.

    Parameters
    ----------
    out_dir : str, optional
        Folder for the figures: the paper's plot form ``fig5b_paper.png`` and
        ``fig5b_paper_reference_switch.png``, and the diagnostics ``fig5b.png``,
        ``fig5b_reference_switch.png``.

    Returns
    -------
    list of Claim
    """
    s = paper_setup()
    wide = dataclasses.replace(s, pattern_q=dataclasses.replace(s.pattern_q, u_range=(-2000, 2000)),
                               pattern_l=dataclasses.replace(s.pattern_l, u_range=(-2000, 2000)))
    claims = []
    for sw, cid in (("v_hat", "fig5b.follows_target"), ("reference", "fig5b.follows_target_reference_switch")):
        r = simulate(_with_switch(wide, sw), SimConfig(duration=60.0, target_switch=20.0,
                                                      target_offset=FIG5B["offset"]))
        if out_dir:
            name = "fig5b" if sw == "v_hat" else "fig5b_reference_switch"
            plot_simulation(r, f"{out_dir}/{name}.png",
                            title=f"Fig. 5B: target switched between -0.085 and +0.085 m ({sw} switch)")
            _save_fig5(r, s, f"{out_dir}/{name.replace('fig5b', 'fig5b_paper')}.png",
                       f"Fig. 5B: target switched between -0.085 and +0.085 m, law (8) switched on {sw}")
        centres = []
        for k in range(3):
            sel = (r.t > 20 * k + 12) & (r.t < 20 * (k + 1))
            centres.append(0.5 * (r.x[sel].max() + r.x[sel].min()))
        print(f"Fig. 5B ({sw} switch): orbit centres in the last 8 s of each 20 s segment:",
              ", ".join(f"{c:+.3f}" for c in centres), "m (targets +0.085, -0.085, +0.085)")
        follows = centres[0] - centres[1] > 0.08 and centres[2] - centres[1] > 0.08
        bias = float(np.mean([centres[0] - 0.085, centres[1] + 0.085, centres[2] - 0.085]))
        claims.append(qualitative_claim(
            cid, "the orbit follows the switched target" + ("" if sw == "v_hat" else
                                                           ", law (8) switched on the orbit's velocity"),
            follows and abs(bias) < 0.02,
            f"centres {', '.join(f'{c:+.3f}' for c in centres)}",
            f"the centre moves with the target (jumps {centres[0] - centres[1]:+.3f}, "
            f"{centres[2] - centres[1]:+.3f} m) but with a mean bias of {bias:+.3f} m: "
            + ("switched on sign(v_hat), law (8) loses its friction compensation near each reversal "
               "(see fig5a.amplitude); " if sw == "v_hat" else "")
            + "sensing errors act as an acceleration disturbance on a loop whose position stiffness is only about "
            "delta omega^2 / 2 (the exact peak-to-peak gain is 2.4 m per m/s^2 of disturbance, see "
            "ebvs-cert certify), and 20 s segments are short for its rate of about 0.18/s"
            if follows else "the centre does not follow the target",
        ))
    return claims


def simulation_claims(out_dir: str | None = None, seeds: int | None = None, repeats: int | None = None,
                      table1_seconds: float | None = None) -> list[Claim]:
    """Every simulated experiment: Table 1, Fig. 5A, Fig. 5B.

    Parameters
    ----------
    out_dir : str, optional
        Folder for the figures.
    seeds : int, optional
        Camera seeds per Table 1 trial (default :data:`.table1.TABLE1_SEEDS`).
    repeats : int, optional
        Motion repetitions per camera seed (default :data:`.table1.TABLE1_REPEATS`).
    table1_seconds : float, optional
        Length of each Table 1 run [s] (default :data:`.table1.TABLE1_SECONDS`).

    Returns
    -------
    list of Claim
    """
    opts: dict[str, Any] = {k: v for k, v in (("seeds", seeds), ("repeats", repeats),
                                              ("duration", table1_seconds)) if v is not None}
    return table1_claims(out_dir=out_dir, **opts) + fig5a_claims(out_dir) + fig5b_claims(out_dir)
