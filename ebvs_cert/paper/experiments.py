"""The paper's experiments in simulation: the Table 1 estimator study, Fig. 5A and Fig. 5B."""

from __future__ import annotations

import dataclasses

import numpy as np

from ..setup import paper_setup
from ..sim.closed_loop import SimConfig, plot_simulation, simulate
from ..sim.study import table1_grid
from .printed import FIG5A, FIG5B, TABLE1_GRID
from .registry import Claim, numeric_claim, qualitative_claim

__all__ = ["table1_claims", "fig5a_claims", "fig5b_claims", "simulation_claims"]


def table1_claims(duration: float = 20.0, out_dir: str | None = None) -> list[Claim]:
    """Table 1's estimator study in simulation, with the paper's qualitative claims.

    Parameters
    ----------
    duration : float
        Length of each open-loop run [s].
    out_dir : str, optional
        Unused here (no figure); accepted so every experiment has the same call.

    Returns
    -------
    list of Claim
    """
    rows = table1_grid(duration=duration)
    print(f"{'v_max':>6} {'sigma':>6} {'k':>9} {'||e_q||':>9} {'eps_q':>8} {'||e_l||':>9} {'eps_l':>8}"
          "   (paper's printed values: not available to this project)")
    for r in rows:
        print(f"{r.v_max:6.2f} {r.sigma:6.0f} {r.k:9.3e} {r.e_q:9.5f} {r.eps_q:8.5f} {r.e_l:9.5f} {r.eps_l:8.5f}")
    by = {(r.v_max, r.sigma, r.k): r for r in rows}
    grow = all(by[(0.65, s, k)].e_q > by[(0.45, s, k)].e_q and by[(0.65, s, k)].e_l > by[(0.45, s, k)].e_l
               for s in TABLE1_GRID["sigma"] for k in TABLE1_GRID["k"])

    def spread(attr, key_index):
        worst = 0.0
        for r in rows:
            key = [r.v_max, r.sigma, r.k]
            alt = list(key)
            vals = TABLE1_GRID[["v_max", "sigma", "k"][key_index]]
            alt[key_index] = vals[1] if key[key_index] == vals[0] else vals[0]
            o = by[tuple(alt)]
            worst = max(worst, abs(getattr(r, attr) - getattr(o, attr)) / max(getattr(r, attr), getattr(o, attr)))
        return worst

    sq, sk = spread("e_q", 1), spread("e_l", 2)
    within = all(r.e_q <= r.eps_q and r.e_l <= r.eps_l for r in rows)
    return [
        qualitative_claim("table1.errors_grow_with_vmax", "errors grow with v_max and a_max", grow,
                     "both ||e_q|| and ||e_l|| grow from v_max = 0.45 to 0.65 in every cell"),
        qualitative_claim(
            "table1.independent_of_sigma_k", "errors nearly independent of sigma and k",
            sq < 0.2 and sk < 0.2, f"largest relative change: e_q with sigma {sq:.2f}, e_l with k {sk:.2f}",
            f"in simulation e_q changes by {sq:.0%} between sigma = 330 and 430 and e_l by {sk:.0%} "
            "between the two k: the DVS threshold quantisation and its hysteresis after each "
            "reversal scale with the pattern's contrast, which the ideal event model of Theorem 1 "
            "does not contain",
        ),
        qualitative_claim(
            "table1.within_theorem1", "estimation errors within the Theorem 1 bounds", within,
            "every calibrated error is below eps",
            "calibrated simulated-DVS errors exceed eps in some cells (e_l up to "
            f"{max(r.e_l / r.eps_l for r in rows):.1f} eps_l): Theorem 1 bounds the ideal event "
            "count (tests check that bound on every window); integer events, mismatch, noise and "
            "the median filter add errors it does not model",
        ),
    ]


def _with_switch(setup, switch):
    return dataclasses.replace(setup, control=dataclasses.replace(setup.control, switch=switch))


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
        Folder for the figures (``fig5a.png``, ``fig5a_reference_switch.png``).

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
        Folder for the figures (``fig5b.png``, ``fig5b_reference_switch.png``).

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


def simulation_claims(out_dir: str | None = None) -> list[Claim]:
    """Every simulated experiment: Table 1, Fig. 5A, Fig. 5B.

    Parameters
    ----------
    out_dir : str, optional
        Folder for the figures.

    Returns
    -------
    list of Claim
    """
    return table1_claims(out_dir=out_dir) + fig5a_claims(out_dir) + fig5b_claims(out_dir)
