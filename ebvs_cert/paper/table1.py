"""Table 1 in simulation, trial by trial and by the ratios that do not depend on N_s.

The paper prints ||e|| = (1/N_s) ||e||_2 without N_s (nor its sampling rate, window, C,
kernel size or lens), so an absolute value is comparable only up to that unknown: each
trial's claim gives both our norms with their spread, and the N_s at which our RMS would
equal the printed value. What does not depend on N_s (at a common N_s) are the ratios
between trials: the v_max effect within each (sigma, k) pair, and the sigma and k effects
at fixed v_max; each is its own claim.

Tolerances come from the data, never from the outcome: a per-pair ratio is compared at
twice our spread over runs; an effect's geometric mean over the four pairs at twice the
standard error of the printed four (the paper's own scatter) plus twice ours.
"""

from __future__ import annotations

import math

import numpy as np

from ..exceptions import ConfigError
from ..sim.study import STUDY_ASSUMPTIONS, TABLE1_TRIALS, Table1Trial, table1_study
from .printed import TABLE1, TABLE1_GRID
from .registry import Claim, numeric_claim, printed_tolerance, qualitative_claim

__all__ = ["table1_claims", "trial_claims", "ratio_claims", "effect_claims", "TABLE1_SECONDS",
           "TABLE1_SEEDS", "TABLE1_REPEATS"]

#: Length of each simulated run [s] of ``paper-check --simulation`` (N_s = 2000 windows of 5 ms).
TABLE1_SECONDS = 10.0
#: Camera seeds of each trial.
TABLE1_SEEDS = 2
#: Motion repetitions per camera seed.
TABLE1_REPEATS = 2
#: Twice the spread: the half-width of a comparison (about 95 % for a normal spread).
SPREAD_WIDTH = 2.0
#: The (sigma, k) pairs and the effects compared: (name, which field varies, trials (low, high)).
PAIRS = ((1, 2), (3, 4), (5, 6), (7, 8))
EFFECTS = (("sigma", ((1, 5), (2, 6), (3, 7), (4, 8))), ("k", ((1, 3), (2, 4), (5, 7), (6, 8))))


def _printed(trial: int) -> dict:
    return TABLE1[trial - 1]


def _paired(rows: dict[int, Table1Trial], lo: int, hi: int, metric: str) -> np.ndarray:
    """Per-run ratio hi / lo of one metric (runs paired by repetition and camera seed)."""
    return rows[hi].values(metric) / rows[lo].values(metric)


def _rounding(*values: float) -> float:
    """Relative rounding of a ratio of printed values (half a unit in each last digit)."""
    return sum(printed_tolerance(v) for v in values)


def trial_claims(rows: dict[int, Table1Trial]) -> list[Claim]:
    """``table1.trialN.e_q`` / ``.e_l``: the printed value beside ours in both norms.

    Parameters
    ----------
    rows : dict
        The simulated trials by number.

    Returns
    -------
    list of Claim
        ``differs`` (the norm depends on the unprinted N_s) when some N_s >= 1 reconciles our
        RMS with the printed value, else ``mismatch``.
    """
    out = []
    for n, row in sorted(rows.items()):
        p = _printed(n)
        for m in ("e_q", "e_l"):
            rms, paper = row.stats(m), row.stats(f"{m}_paper")
            n_s = int(row.runs[0].windows)
            implied = (rms["mean"] / p[m]) ** 2

            def explain(printed, ours, rms=rms, implied=implied, n_s=n_s):
                if implied < 1:
                    return None  # (1/N_s)||e||_2 <= RMS for every N_s >= 1: no N_s explains it
                return (f"(1/N_s)||e||_2 = RMS / sqrt(N_s) and the paper prints no N_s: ours at N_s = {n_s} "
                        f"windows is {ours:.3g}, our RMS {rms['mean']:.4g} +- {rms['std']:.2g}; the printed "
                        f"value is our RMS at N_s = {implied:.3g} (see the ratio claims for what compares)")

            out.append(numeric_claim(
                f"table1.trial{n}.{m}",
                f"trial {n} (sigma {row.sigma:g}, k {row.k:g}, v_max {row.v_max:g}, a_max {row.a_max:g}): ||{m}||",
                p[m], paper["mean"], explain=explain,
                detail={"paper_norm": paper, "rms": rms, "N_s": n_s, "N_s_matching_rms": implied,
                        "eps": row.stats("eps_q" if m == "e_q" else "eps_l"),
                        "runs": len(row.runs)},
            ))
    return out


def _eps_ratio(rows: dict[int, Table1Trial], lo: int, hi: int, metric: str) -> float:
    e = "eps_q" if metric == "e_q" else "eps_l"
    return float(rows[hi].values(e).mean() / rows[lo].values(e).mean())


def ratio_claims(rows: dict[int, Table1Trial]) -> list[Claim]:
    """``table1.vmax_ratio.<metric>.trialH_over_L``: the v_max effect within each (sigma, k) pair.

    Parameters
    ----------
    rows : dict
        The simulated trials by number.

    Returns
    -------
    list of Claim
        Printed ratio against our mean paired ratio at twice our spread; ``differs`` when
        ours also grows with v_max, ``mismatch`` when it does not.
    """
    out = []
    for m in ("e_q", "e_l"):
        for lo, hi in PAIRS:
            r = _paired(rows, lo, hi, m)
            sd = float(r.std(ddof=1)) if len(r) > 1 else 0.0
            printed = _printed(hi)[m] / _printed(lo)[m]
            eps = _eps_ratio(rows, lo, hi, m)
            tol = SPREAD_WIDTH * sd / float(r.mean()) + _rounding(_printed(hi)[m], _printed(lo)[m])

            def explain(printed, ours, eps=eps, sd=sd):
                if ours <= 1:
                    return None
                return (f"ours grows with v_max too, by {ours:.3f} +- {sd:.3f} against the printed {printed:.2f}; "
                        f"Theorem 1's eps grows by {eps:.2f} for these v_max, a_max: the simulated errors "
                        "are dominated by the pixels' threshold (count quantisation and the 2C dead zone "
                        "after each reversal), which grows with speed far less than the truncation and "
                        "ground-truth terms of the experiment")

            out.append(numeric_claim(
                f"table1.vmax_ratio.{m}.trial{hi}_over_{lo}",
                f"||{m}|| grows with v_max, a_max (trial {hi} / trial {lo})", printed, float(r.mean()),
                tol=tol, explain=explain,
                detail={"ours": {"mean": float(r.mean()), "std": sd, "n": len(r)}, "eps_ratio": eps,
                        "same_for_both_norms": "the runs share N_s, so RMS and (1/N_s)||e||_2 give one ratio"},
            ))
    return out


def _gmean_stats(logs: np.ndarray) -> tuple[float, float]:
    """Geometric mean and the relative standard error of the mean of the logs."""
    se = float(logs.std(ddof=1) / math.sqrt(len(logs))) if len(logs) > 1 else 0.0
    return float(np.exp(logs.mean())), se


def effect_claims(rows: dict[int, Table1Trial]) -> list[Claim]:
    """``table1.<sigma|k|vmax>_effect.<metric>``: each effect's geometric mean over the four pairs.

    Parameters
    ----------
    rows : dict
        The simulated trials by number.

    Returns
    -------
    list of Claim
        Printed against ours at twice the standard error of the printed four plus twice ours.
        A sigma or k effect that differs is explained when ours lies between 1 and the ratio
        of the least-squares constant (a count's worth) over the same change: the error is
        then carried by the counts' quantisation.
    """
    out = []
    for m in ("e_q", "e_l"):
        for name, pairs in (("vmax", PAIRS),) + EFFECTS:
            plog = np.log([_printed(hi)[m] / _printed(lo)[m] for lo, hi in pairs])
            per_run = np.log(np.array([_paired(rows, lo, hi, m) for lo, hi in pairs])).mean(0)
            pg, pse = _gmean_stats(plog)
            ours = float(np.exp(per_run.mean()))
            ose = float(per_run.std(ddof=1) / math.sqrt(len(per_run))) if len(per_run) > 1 else 0.0
            tol = SPREAD_WIDTH * (pse + ose)
            alpha = "alpha_q" if m == "e_q" else "alpha_l"
            a_ratio = float(np.exp(np.mean([np.log(np.abs(rows[hi].values(alpha) / rows[lo].values(alpha))).mean()
                                            for lo, hi in pairs])))

            def explain(printed, ours, name=name, a_ratio=a_ratio, pairs=pairs, m=m):
                if name == "vmax":
                    return (f"ours {ours:.3f}, the printed pairs' {printed:.3f}: see the table1.vmax_ratio claims"
                            if ours > 1 else None)
                if not min(1.0, a_ratio) <= ours <= max(1.0, a_ratio):
                    return None
                change = "sigma 330 -> 430 px" if name == "sigma" else "k 1.299e-3 -> 2.205e-3 /px"
                return (f"over {change} ours changes by {ours:.3f} (printed {printed:.3f}, pairs "
                        f"{', '.join(f'{_printed(h)[m] / _printed(lo)[m]:.2f}' for lo, h in pairs)}); "
                        f"one count of the kernel is worth {a_ratio:.3f} times as much (the least-squares "
                        "constant), and the simulated error is carried by the counts' quantisation and "
                        "the threshold's dead zone after reversals")

            what = {"vmax": "v_max, a_max (0.45, 2 -> 0.65, 3)", "sigma": "sigma (330 -> 430 px)",
                    "k": "k (1.299e-3 -> 2.205e-3 /px)"}[name]
            claim = ("errors depend strongly on " if name == "vmax" else "errors largely invariant to ") + what
            out.append(numeric_claim(
                f"table1.{name}_effect.{m}", f"{claim}: geometric-mean ratio of ||{m}||", pg, ours, tol=tol,
                explain=explain,
                detail={"printed_pairs": [float(v) for v in np.exp(plog)], "printed_log_se": pse,
                        "ours_pairs": [float(np.exp(np.log(_paired(rows, lo, hi, m)).mean())) for lo, hi in pairs],
                        "ours_log_se": ose, "constant_ratio": a_ratio},
            ))
    return out


def _qualitative(rows: dict[int, Table1Trial]) -> list[Claim]:
    """The paper's claims in words, on our trial means (as before the printed table was at hand)."""
    mean = {n: (r.values("e_q").mean(), r.values("e_l").mean()) for n, r in rows.items()}
    grow = all(mean[hi][i] > mean[lo][i] for lo, hi in PAIRS for i in (0, 1))
    sq = max(abs(mean[hi][0] - mean[lo][0]) / max(mean[hi][0], mean[lo][0]) for lo, hi in EFFECTS[0][1])
    sk = max(abs(mean[hi][1] - mean[lo][1]) / max(mean[hi][1], mean[lo][1]) for lo, hi in EFFECTS[1][1])
    ratio = max(max(r.values("e_q").mean() / r.values("eps_q").mean(), r.values("e_l").mean() / r.values("eps_l").mean())
                for r in rows.values())
    return [
        qualitative_claim("table1.errors_grow_with_vmax", "errors grow with v_max and a_max", grow,
                          "both ||e_q|| and ||e_l|| grow from v_max = 0.45 to 0.65 in every cell"),
        qualitative_claim(
            "table1.independent_of_sigma_k", "errors nearly independent of sigma and k",
            sq < 0.2 and sk < 0.2, f"largest relative change: e_q with sigma {sq:.2f}, e_l with k {sk:.2f}",
            f"in simulation e_q changes by {sq:.0%} between sigma = 330 and 430 and e_l by {sk:.0%} "
            "between the two k: the DVS threshold quantisation and its hysteresis after each "
            "reversal scale with the pattern's contrast, which the ideal event model of Theorem 1 "
            "does not contain (see table1.sigma_effect / k_effect)",
        ),
        qualitative_claim(
            "table1.within_theorem1", "estimation errors within the Theorem 1 bounds", ratio <= 1,
            "every calibrated error is below eps",
            f"calibrated simulated-DVS errors exceed eps in some cells (up to {ratio:.1f} eps): Theorem 1 "
            "bounds the ideal event count (tests check that bound on every window); integer events, "
            "mismatch, noise and the median filter add errors it does not model",
        ),
    ]


def table1_claims(duration: float = TABLE1_SECONDS, out_dir: str | None = None, seeds: int = TABLE1_SEEDS,
                  repeats: int = TABLE1_REPEATS, motion: str = "protocol") -> list[Claim]:
    """Table 1 in simulation: 16 trial claims, the v_max ratios, the effects, the claims in words.

    Parameters
    ----------
    duration : float
        Length of each open-loop run [s].
    out_dir : str, optional
        Unused here (no figure); accepted so every experiment has the same call.
    seeds : int
        Camera seeds per trial.
    repeats : int
        Motion repetitions per camera seed.
    motion : str
        ``protocol`` (the paper's) or ``oscillation``.

    Returns
    -------
    list of Claim
    """
    trials = table1_study(duration=duration, seeds=seeds, repeats=repeats, motion=motion, trials=TABLE1_TRIALS)
    rows = {t.trial: t for t in trials}
    for t in trials:  # the simulated grid is the printed one, in its order
        p = _printed(t.trial)
        if (t.v_max, t.a_max if motion == "protocol" else p["a_max"], t.sigma, t.k) != (
                p["v_max"], p["a_max"], p["sigma"], p["k"]) or t.sigma not in TABLE1_GRID["sigma"]:
            raise ConfigError(f"trial {t.trial} of the simulated grid is not the printed one")
    print(f"Table 1 in simulation ({motion} motion, {duration:g} s runs, {seeds} camera seeds x {repeats} "
          f"repetitions); norms: (1/N_s)||e||_2 at N_s = {trials[0].runs[0].windows} and RMS; "
          f"assumptions: {', '.join(STUDY_ASSUMPTIONS)}")
    print(f"{'trial':>5} {'sigma':>6} {'k':>9} {'v_max':>5} | {'printed e_q':>11} {'ours':>9} {'rms':>16} | "
          f"{'printed e_l':>11} {'ours':>9} {'rms':>16}")
    for t in trials:
        p = _printed(t.trial)
        cells = []
        for m in ("e_q", "e_l"):
            a, r = t.stats(f"{m}_paper"), t.stats(m)
            cells.append(f"{p[m]:11.6f} {a['mean']:9.2e} {r['mean']:8.5f}+-{r['std']:.5f}")
        print(f"{t.trial:5d} {t.sigma:6.0f} {t.k:9.3e} {t.v_max:5.2f} | {cells[0]} | {cells[1]}")
    return trial_claims(rows) + ratio_claims(rows) + effect_claims(rows) + _qualitative(rows)
