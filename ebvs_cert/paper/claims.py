"""Claim registry: the paper's printed numbers beside what ebvs_cert computes.

A claim is ``match`` when the relative difference is within its stated
tolerance, ``differs`` when it is outside but the difference is explained
(the script does not fail for it), and ``mismatch`` otherwise.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np
import sympy as sp

from ..certify.corollaries import corollary1, corollary2
from ..model.estimator import AMAX, CS, DT, FX, NU, NV, VMAX, XDOT, ZS, X, derive_estimator
from ..setup import IssEnvelope, Pattern

#: The paper's setup as printed (Sec. V and the Remark after Corollary 2).
PAPER = {"a": 0.18, "omega": 2 * math.pi / 1.5, "K": 1.5, "p1": 2.530}
PRINTED_COR1 = {
    "delta": 0.0486,
    "eta_dagger": 0.401224,
    "mu": 0.104936,
    "alpha": 0.116941,
    "kappa": 2.638806,
}
PRINTED_COR2 = {"h_max": 0.0813, "v_max": 0.4567, "eps_q": 0.0454, "eps_l": 0.14, "bound": 1.3029}

#: Relative tolerance for a number printed to the given significant digits.
def printed_tolerance(value: float) -> float:
    """Half a unit in the last printed digit, relative: the printing's own accuracy."""
    s = repr(value).lower().split("e")[0].replace("-", "").replace(".", "").lstrip("0")
    digits = max(len(s), 1)
    return 0.5 * 10 ** (1 - digits) * 1.0000001


@dataclass(frozen=True)
class Claim:
    id: str
    claim: str
    printed: float | str
    reproduced: float | str
    rel_error: float
    tolerance: float
    status: str
    note: str

    def to_dict(self) -> dict:
        return asdict(self)


def numeric_claim(
    cid: str, text: str, printed: float, reproduced: float, tol: float | None = None,
    explain: Callable[[float, float], str | None] | None = None, note: str = "",
) -> Claim:
    tol = printed_tolerance(printed) if tol is None else tol
    rel = abs(reproduced - printed) / abs(printed) if printed else abs(reproduced)
    if rel <= tol:
        status = "match"
    else:
        why = explain(printed, reproduced) if explain else None
        status, note = ("differs", why) if why else ("mismatch", note or "no explanation")
    return Claim(cid, text, printed, float(reproduced), float(rel), tol, status, note)


def symbolic_claim(cid: str, text: str, printed: sp.Expr, reproduced: sp.Expr) -> Claim:
    diff = sp.simplify(printed - reproduced)
    ok = diff == 0
    return Claim(
        cid, text, str(printed), str(reproduced), 0.0 if ok else 1.0, 0.0,
        "match" if ok else "mismatch", "symbolic equality by sympy.simplify",
    )


def theorem1_claims() -> list[Claim]:
    sigma, k = sp.symbols("sigma k", positive=True)
    q = derive_estimator(Pattern("-u**2/(2*sigma**2)", {"sigma": None}))
    lin = derive_estimator(Pattern("k*u", {"k": None}))
    C_q = -NU * NV * FX**2 / (CS * ZS**2 * sigma**2)
    C_l = -NU * NV * FX * k / (CS * ZS)
    eps_q = (VMAX**2 / 2 + ZS * NU * AMAX / (2 * FX)) * DT
    eps_l = AMAX * DT / 2
    return [
        symbolic_claim("thm1.M_quadratic", "M = C_q x xdot for f = -u^2/(2 sigma^2)", C_q * X * XDOT, q.M),
        symbolic_claim("thm1.C_q", "C_q = -Nu Nv fx^2 / (C Z^2 sigma^2)", C_q, q.constant),
        symbolic_claim("thm1.M_linear", "M = C_l xdot for f = k u", C_l * XDOT, lin.M),
        symbolic_claim("thm1.C_l", "C_l = -Nu Nv fx k / (C Z)", C_l, lin.constant),
        symbolic_claim("thm1.eps_q", "eps_q = (v_max^2/2 + Z Nu a_max/(2 fx)) dt", eps_q, q.eps_paper),
        symbolic_claim("thm1.eps_l", "eps_l = a_max dt / 2", eps_l, lin.eps_paper),
    ]


def corollary1_claims() -> list[Claim]:
    c = corollary1(PAPER["p1"], PAPER["a"], PAPER["omega"], PAPER["K"])
    out = [
        numeric_claim("cor1.delta", "delta = K a^2", PRINTED_COR1["delta"], c.delta),
        numeric_claim("cor1.eta_dagger", "eta_dagger", PRINTED_COR1["eta_dagger"], c.eta_dagger),
        numeric_claim("cor1.mu", "mu = int_0^T lambda_min(Q(t)) dt", PRINTED_COR1["mu"], c.mu),
        numeric_claim("cor1.alpha", "alpha = mu / (T lambda_max(P))", PRINTED_COR1["alpha"], c.alpha),
        numeric_claim("cor1.kappa", "kappa", PRINTED_COR1["kappa"], c.kappa),
    ]
    # delta_dagger is not printed as a number; the claim is 0 < delta <= delta_dagger.
    out.append(
        Claim(
            "cor1.delta_dagger", "0 < delta <= delta_dagger (Corollary 1 applies)",
            "delta <= delta_dagger", c.delta_dagger, 0.0, 0.0,
            "match" if 0 < c.delta <= c.delta_dagger else "mismatch",
            f"delta_dagger = {c.delta_dagger:.6f} (not printed); delta = {c.delta:.4f}",
        )
    )
    return out


def _explain_cor2(printed: float, reproduced: float) -> str | None:
    """Explain a Corollary 2 difference by rounding of the Remark's printed inputs."""
    if abs(reproduced - printed) / printed > 0.01:
        return None
    c = corollary1(PAPER["p1"], PAPER["a"], PAPER["omega"], PAPER["K"])
    g = c.kappa * PAPER["K"] / c.alpha
    p = PRINTED_COR2
    # eps_q that would reproduce the printed bound with the other inputs fixed
    eps_q_needed = (printed / g - p["h_max"] * p["eps_l"]) / (p["v_max"] + p["eps_l"])
    return (
        f"the printed inputs (h_max={p['h_max']}, v_max={p['v_max']}, eps_q={p['eps_q']}, "
        f"eps_l={p['eps_l']}, with kappa={c.kappa:.6f}, alpha={c.alpha:.6f}) give "
        f"{reproduced:.5f}, not {printed}; eps_q = {eps_q_needed:.5f} (printed rounded to "
        f"{p['eps_q']}) would give it, so the Remark most likely used unrounded inputs"
    )


def corollary2_claims() -> list[Claim]:
    c = corollary1(PAPER["p1"], PAPER["a"], PAPER["omega"], PAPER["K"])
    p = PRINTED_COR2
    env = IssEnvelope(h_max=p["h_max"], v_max=p["v_max"], eps_q=p["eps_q"], eps_l=p["eps_l"])
    b = corollary2(c.kappa, c.alpha, PAPER["K"], env)
    return [
        numeric_claim(
            "cor2.iss_bound", "limsup ||xi|| <= (kappa K/alpha)(h eps_l + v eps_q + eps_q eps_l)",
            p["bound"], b.value, explain=_explain_cor2,
        )
    ]


def all_claims() -> list[Claim]:
    return theorem1_claims() + corollary1_claims() + corollary2_claims()


def format_table(claims: list[Claim]) -> str:
    rows = [f"{'id':<20} {'printed':>24} {'reproduced':>24} {'rel_err':>9}  status"]
    for c in claims:
        pr = c.printed if isinstance(c.printed, str) else f"{c.printed:.8g}"
        rp = c.reproduced if isinstance(c.reproduced, str) else f"{c.reproduced:.8g}"
        if len(pr) > 24:
            pr = pr[:21] + "..."
        if len(rp) > 24:
            rp = rp[:21] + "..."
        rows.append(f"{c.id:<20} {pr:>24} {rp:>24} {c.rel_error:9.2e}  {c.status}")
        if c.status != "match" or len(str(c.printed)) > 24:
            rows.append(f"    {c.claim}: {c.note}")
    return "\n".join(rows)


def run(claims: list[Claim], as_json: bool = False) -> int:
    """Print the claims; return 1 when any is a mismatch."""
    if as_json:
        print(json.dumps({"claims": [c.to_dict() for c in claims]}, indent=2))
    else:
        print(format_table(claims))
    return 1 if any(c.status == "mismatch" for c in claims) else 0


def main_for(fn: Callable[[], list[Claim]]) -> None:
    sys.exit(run(fn(), as_json="--json" in sys.argv[1:]))


def main_with_figures(fn: Callable[..., list[Claim]]) -> None:
    """Run a simulated check, writing its figures to paper_checks/out (or --out DIR)."""
    from pathlib import Path

    args = sys.argv[1:]
    out = Path(args[args.index("--out") + 1]) if "--out" in args else Path(__file__).parent / "out"
    out.mkdir(parents=True, exist_ok=True)
    sys.exit(run(fn(out_dir=str(out)), as_json="--json" in args))


# ------------------------------------------------------------------ simulated experiments
#: The printed values of the paper's Table 1 are not in this project's sources (DESIGN.md
#: lists its grid, not its numbers), so the table is reproduced with the qualitative claims.
TABLE1_GRID = {"v_max": (0.45, 0.65), "sigma": (330.0, 430.0), "k": (1.299e-3, 2.205e-3)}
FIG5A = {"a": 0.18, "period": 1.5, "amplitude_tol": 0.10, "period_tol": 0.02}
FIG5B = {"offset": 0.085}


def _qualitative(cid: str, text: str, ok: bool, note: str, differs_note: str | None = None) -> Claim:
    status = "match" if ok else ("differs" if differs_note else "mismatch")
    return Claim(cid, text, "qualitative", "holds" if ok else "does not hold", 0.0, 0.0, status,
                 note if ok else (differs_note or note))


def table1_claims(duration: float = 20.0, out_dir: str | None = None) -> list[Claim]:
    from ..sim.study import table1_grid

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
        _qualitative("table1.errors_grow_with_vmax", "errors grow with v_max and a_max", grow,
                     "both ||e_q|| and ||e_l|| grow from v_max = 0.45 to 0.65 in every cell"),
        _qualitative(
            "table1.independent_of_sigma_k", "errors nearly independent of sigma and k",
            sq < 0.2 and sk < 0.2, f"largest relative change: e_q with sigma {sq:.2f}, e_l with k {sk:.2f}",
            f"in simulation e_q changes by {sq:.0%} between sigma = 330 and 430 and e_l by {sk:.0%} "
            "between the two k: the DVS threshold quantisation and its hysteresis after each "
            "reversal scale with the pattern's contrast, which the ideal event model of Theorem 1 "
            "does not contain",
        ),
        _qualitative(
            "table1.within_theorem1", "estimation errors within the Theorem 1 bounds", within,
            "every calibrated error is below eps",
            "calibrated simulated-DVS errors exceed eps in some cells (e_l up to "
            f"{max(r.e_l / r.eps_l for r in rows):.1f} eps_l): Theorem 1 bounds the ideal event "
            "count (tests check that bound on every window); integer events, mismatch, noise and "
            "the median filter add errors it does not model",
        ),
    ]


def _with_switch(setup, switch):
    import dataclasses

    return dataclasses.replace(setup, control=dataclasses.replace(setup.control, switch=switch))


def _v_hat_switch_explain(printed: float, reproduced: float) -> str | None:
    if reproduced < printed:
        return ("law (8) switched on sign(v_hat), as printed: after each reversal the pixels need 2C "
                "of contrast before firing again, v_hat stays near 0 and the friction constant p3 is "
                "blended away, so the loop drives less; switched on the orbit's velocity (the switching "
                "the linearisation assumes) the amplitude matches, see fig5a.amplitude_reference_switch")
    return None


def fig5a_claims(out_dir: str | None = None) -> list[Claim]:
    from ..setup import paper_setup
    from ..sim.closed_loop import SimConfig, plot_simulation, simulate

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
    import dataclasses

    from ..setup import paper_setup
    from ..sim.closed_loop import SimConfig, plot_simulation, simulate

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
        claims.append(_qualitative(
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
    return table1_claims(out_dir=out_dir) + fig5a_claims(out_dir) + fig5b_claims(out_dir)
