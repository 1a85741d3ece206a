# %% [markdown]
# # 4. Design the gains for a new pattern under limits, and validate the design in simulation
#
# The paper picks a = 0.18 m, a 1.5 s period and K = 1.5 by hand. `ebvs_cert.design.design` chooses
# the orbit (a, omega) and the gain K for the setup's own patterns, camera, kernels and robot,
# under the limits of its `[limits]` section, and judges every candidate by the certificate of the
# loop that runs (the `sampled` model of tutorial 3) with Theorem 1's error bound over the
# candidate's own motion (tutorial 2). The objective is the smallest certified ISS radius relative
# to a, subject to a certified rate of at least `alpha_min`.
#
# Here the quadratic pattern is wider than the paper's (sigma = 430 px instead of 330 px, the
# other value of the paper's Table 1), and the motor's duty cycle may not exceed 0.148, feedback
# included: just below what the paper's hand-picked orbit needs.
#
# Each candidate costs a certificate (a second or two), so the search space matters. The committed
# notebook searches a 3 x 3 x 3 grid plus a round of pattern search; in the test suite
# (`EBVS_TUTORIAL_QUICK=1`) the space is a single candidate and the validation one short run.

# %%
import os

import matplotlib.pyplot as plt
import numpy as np

import ebvs_cert as ec
from ebvs_cert.design import DesignSpace, design
from ebvs_cert.design.report import comparison_rows, validate_design, write_design

QUICK = os.environ.get("EBVS_TUTORIAL_QUICK") == "1"
base = ec.paper_setup().replace(pattern_q={"params": {"sigma": 430.0}}, limits={"u_max": 0.148})
print("pattern K1:", base.pattern_q.expr, base.pattern_q.param_dict)
print("limits    :", {k: v for k, v in vars(base.limits).items() if v is not None})

# %% [markdown]
# ## The search
#
# `DesignSpace` says where to look: ranges of a [m], the period [s] and K, points per axis, rounds
# of pattern search, whether to also try other windows, medians and switches (`discrete`), and how
# many of the best candidates to re-certify over every phase of the window grid (`verify`), the
# way `ebvs-cert certify` reads a design back.

# %%
if QUICK:
    space = DesignSpace(a=(0.178, 0.178), period=(1.5, 1.5), K=(1.5, 1.5), grid=1, rounds=0, discrete=False,
                        verify=1)
else:
    space = DesignSpace(a=(0.17, 0.21), period=(1.4, 1.6), K=(0.8, 2.0), grid=3, rounds=1, discrete=False,
                        verify=3)
print(space)
result = design(base, space=space)
print("feasible:", result.feasible)
print("reason  :", result.reason)
print(f"{len(result.evaluations)} candidates evaluated;", {k: round(v, 1) for k, v in result.seconds.items()}, "s")

# %% [markdown]
# ## Read the report
#
# The design beside the baseline (the base setup's own orbit and gain: the paper's hand-picked
# values, on the new pattern), judged by the same model and error bound. The baseline breaks the
# duty-cycle limit; the row `limits broken` says which limits each one breaks. When the design
# sits on an edge of the search space (the last line says where), the best design may lie beyond it:
# widen that range and search again.

# %%
for row in comparison_rows(result):
    d, b = row["design"], row["baseline"]
    fmt = (lambda v: f"{v:.4g}") if isinstance(d, float) or isinstance(b, float) else str
    print(f"{row['quantity']:>28}: design {fmt(d) if d is not None else '-':>10}   "
          f"baseline {fmt(b) if b is not None else '-':>10}")
best = result.best.candidate
ranges = (("a", best.a, space.a), ("period", 2 * np.pi / best.omega, space.period), ("K", best.K, space.K))
edges = [f"{name} = {v:.4g} (range {lo:g} .. {hi:g})" for name, v, (lo, hi) in ranges
         if lo < hi and min(abs(v - lo), abs(v - hi)) <= 1e-6 * hi]
print("design on an edge of the search space:", "; ".join(edges) if edges else "no")

# %% [markdown]
# `write_design` writes what the command line writes: `design.toml` (a complete setup that every
# command reads), `report.json` (every candidate) and `design.png`. The TOML is the design's
# hand-over: here it is read back and certified again, as
# `ebvs-cert certify --config design_out/design.toml` would.

# %%
files = write_design(result, "design_out")
print({k: os.path.basename(v) for k, v in files.items()})
designed = ec.load_setup(files["setup"])
print(f"design.toml: a = {designed.orbit.a:.4f} m, omega = {designed.orbit.omega:.4f} rad/s, K = {designed.control.K:.4f}, "
      f"dt = {designed.control.dt * 1e3:g} ms, median {designed.control.median}, switch {designed.control.switch!r}")
back = ec.certify_setup(designed, model="sampled", phases=1 if QUICK else 8, iss=False)
print("read back:", back.status)

# %% [markdown]
# The candidates in the figure: the certified radius against the certified rate (left; the
# objective is the lowest point right of `alpha_min`), and the duty cycle each one needs against
# the limit (right). Candidates that are certified but break a limit are grey crosses.

# %%
ev = result.evaluations
ok = [e for e in ev if e.feasible]
broken = [e for e in ev if e.certified and not e.feasible and e.radius is not None]
fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.2), constrained_layout=True)
for group, mk, col, lab in ((ok, "o", "tab:blue", "feasible"), (broken, "x", "0.5", "certified, a limit broken")):
    if group:
        ax1.scatter([e.certified_rate for e in group], [e.radius_rel for e in group], marker=mk, c=col, label=lab)
        ax2.scatter([e.radius_rel for e in group], [e.peak_duty for e in group], marker=mk, c=col, label=lab)
for e, mk, col, lab in ((result.best, "*", "tab:red", "design"), (result.baseline, "s", "k", "baseline (paper's a, T, K)")):
    if e is not None and e.certified_rate is not None and e.radius is not None:
        ax1.scatter([e.certified_rate], [e.radius_rel], s=150, marker=mk, c=col, label=lab, zorder=5)
        ax2.scatter([e.radius_rel], [e.peak_duty], s=150, marker=mk, c=col, label=lab, zorder=5)
ax1.axvline(base.limits.alpha_min, color="0.3", ls="--", lw=1, label="alpha_min")
ax1.set(xlabel="certified decay rate [1/s]", ylabel="certified radius / a [-]",
        title="candidates: certified radius against rate (sampled loop)")
ax2.axhline(base.limits.u_max, color="tab:red", ls="--", lw=1, label="u_max")
ax2.set(xlabel="certified radius / a [-]", ylabel="peak duty cycle, feedback included [-]",
        title="candidates: duty cycle against the limit u_max")
for ax in (ax1, ax2):
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    ax.grid(alpha=0.3)

# %% [markdown]
# ## Validate in simulation
#
# `validate_design` simulates the designed loop with the event camera in it for several camera
# seeds and checks that, over the last 10 s of each run, the amplitude and the centre of the orbit
# stay within the certified position radius of the sampled model's periodic orbit. (Quick mode:
# one seed, 12 s.)

# %%
seeds, duration = ((0,), 12.0) if QUICK else ((0, 1, 2), 30.0)
val = validate_design(result, seeds=seeds, duration=duration)
print(f"certified position radius {val['certified_position_radius']:.4f} m around the periodic orbit "
      f"(amplitude {val['orbit_amplitude']:.4f} m, centre {val['orbit_center']:+.4f} m)")
for r in val["runs"]:
    print(f"  seed {r['seed']}: amplitude {r['amplitude']:.4f} m, centre {r['center']:+.4f} m, "
          f"holds: {r['holds']}")
print("holds:", val["holds"])

# %% [markdown]
# The last seconds of the first validation run (same seed), against the tube the certificate
# promises: the sampled model's periodic orbit (its amplitude and centre) widened by the certified
# position radius.

# %%
from ebvs_cert.sim import SimConfig, simulate
from ebvs_cert.sim.dvs import DvsParams

sim = simulate(designed, SimConfig(duration=duration, dvs=DvsParams(seed=seeds[0])))  # its calibration is cached
r, amp, ctr = val["certified_position_radius"], val["orbit_amplitude"], val["orbit_center"]
tail = sim.t >= sim.t[-1] - 4.0
fig, ax = plt.subplots(figsize=(10, 3.8), constrained_layout=True)
ax.plot(sim.t[tail], sim.x[tail], lw=1.2, label="x (simulated, events in the loop)")
ax.plot(sim.t[tail], designed.orbit.a * np.sin(designed.orbit.omega * sim.t[tail]), "k--", lw=0.8,
        label="reference a sin(omega t)")
for sign in (1, -1):
    ax.axhspan(ctr + sign * amp - r, ctr + sign * amp + r, color="tab:green", alpha=0.15,
               label="certified band of the peaks" if sign == 1 else None)
ax.set(xlabel=f"time t [s] (last 4 s of a {duration:g} s run)", ylabel="position x [m]",
       title="designed loop in simulation: position against the certified band of its peaks")
ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
ax.grid(alpha=0.3)
