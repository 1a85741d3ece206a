# %% [markdown]
# # 3. The loop that runs: three models side by side, and the simulator against them
#
# Tutorial 1 certified the paper's model: law (8) linearised about the orbit, forward plant
# constants only, exact and continuous feedback. The robot runs something else: it counts events
# over 5 ms windows, takes the median of the last three windows, computes the command once per
# window and holds it, on a plant whose constants switch with the direction of motion.
# `certify_setup(setup, model=...)` certifies three models of that loop:
#
# | model | what it is |
# | --- | --- |
# | `paper` | the paper's linearisation A(t): forward constants, exact continuous feedback |
# | `plant` | the continuous loop on the switched plant (saltation jumps at each reversal), exact feedback |
# | `sampled` | window averages, median, the held command, on the switched plant: the robot's loop (the default) |
#
# and the simulator then measures how fast a perturbation actually decays, with the exact window
# averages fed back (what the `sampled` model assumes) and with the event camera in the loop.
# In the test suite (`EBVS_TUTORIAL_QUICK=1`) the `sampled` certificate computes 2 phases of the
# window grid instead of 8, and both loop models skip their worst-case radii; the committed notebook
# ran in full mode.

# %%
import os

import matplotlib.pyplot as plt
import numpy as np

import ebvs_cert as ec

QUICK = os.environ.get("EBVS_TUTORIAL_QUICK") == "1"
setup = ec.paper_setup()
print(f"window dt = {setup.control.dt * 1e3:g} ms, median of {setup.control.median}, "
      f"law switch: {setup.control.switch!r}, orbit period {setup.orbit.period} s")

# %% [markdown]
# ## The three certificates
#
# Each model gives its exact rate (Floquet, or the spectral radius of the periodic discrete-time
# system for `sampled`), the rate a verified Lyapunov certificate proves, and kappa. The `paper`
# model's ISS radii were tutorial 1's subject, so it runs without them here.

# %%
certs = {
    "paper": ec.certify_setup(setup, model="paper", iss=False),
    "plant": ec.certify_setup(setup, model="plant", iss=not QUICK),
    "sampled": ec.certify_setup(setup, model="sampled", phases=2 if QUICK else 8, iss=not QUICK),
}
rates = {}
for name, c in certs.items():
    if name == "paper":
        exact, proved, kappa, status = c.floquet.rate, c.rate_search.rate, c.rate_search.best.kappa, c.rate_search.status
    else:
        exact, proved, kappa, status = c.floquet_rate, c.certified_rate, c.kappa, c.status
    rates[name] = (exact, proved)
    print(f"{name:>8}: exact {exact:.5f} 1/s, certified {proved:.5f} 1/s ({proved / exact:.4f}), kappa {kappa:.4g}")
    print(f"          {status}")

# %% [markdown]
# What the two loop models cover, and their worst-case radii: how far the per-window estimation
# errors of `setup.iss` can push the car off the periodic orbit, in the limit (the exact worst case
# lies between `position_lower` and `position_upper`).

# %%
for name in ("plant", "sampled"):
    c = certs[name]
    print(f"{name}: covers {c.covers}")
    if c.iss is not None:
        print(f"    worst-case |x - x_orbit|: {c.iss['position_lower']:.4f} .. {c.iss['position_upper']:.4f} m")
    else:
        print("    worst-case radii skipped (quick mode)")
    for note in c.notes:
        print("    note:", note)

# %% [markdown]
# ## The rate of the sampled loop depends on the phase of the window grid
#
# The sampled loop is periodic only together with the grid of window instants, so its rate depends
# on where the first window starts relative to the orbit (the phase phi in [0, dt)). The simulator
# and the runtime run phi = 0 (their clock starts at the first window); the certificate reports
# the worst phase it found. The figure shows the exact and the certified rate of every phase
# computed, next to the continuous models' rates.

# %%
sampled = certs["sampled"]
ph = np.array([c["phase"] for c in sampled.cases]) * 1e3
exact_ph = np.array([c["rate"] for c in sampled.cases])
cert_ph = np.array([c["certified_rate"] for c in sampled.cases])
run = sampled.running_phase
print(f"running phase phi = {run['phase'] * 1e3:g} ms: exact {run['rate']:.5f} 1/s, certified "
      f"{run['certified_rate']:.5f} 1/s; worst phase {ph[np.argmin(exact_ph)]:.3f} ms: {exact_ph.min():.5f} 1/s")
fig, ax = plt.subplots(figsize=(9, 3.8), constrained_layout=True)
ax.plot(ph, exact_ph, "o-", label="sampled: exact rate")
ax.plot(ph, cert_ph, "x--", label="sampled: certified rate")
ax.axhline(rates["plant"][0], color="tab:green", ls=":", label="plant model (continuous): exact")
ax.axhline(rates["paper"][0], color="tab:red", ls=":", label="paper model: Floquet rate")
ax.plot([run["phase"] * 1e3], [run["rate"]], "k*", ms=12, label="phase the simulator runs")
ax.set(xlabel=f"phase phi of the window grid [ms] (window dt = {setup.control.dt * 1e3:g} ms)",
       ylabel="decay rate [1/s]", title="decay rate of the three models; sampled: against the grid phase")
ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
ax.grid(alpha=0.3)

# %% [markdown]
# ## Every phase a microsecond clock can run
#
# Eight phases and a refinement find the worst phase, but prove the rate only where they look.
# An event camera stamps its events in whole microseconds, so a runtime whose windows start at an
# event and whose law reads its time from the events can only run a whole-microsecond phase: 5000
# of them at 5 ms. `phases="us"` certifies each of them, in blocks on worker processes (about half
# a minute on two cores). Between them the rate stays unproved, and `covers` says so. In quick mode
# 20 equally spaced phases stand in for the 5000.

# %%
every = ec.certify_setup(setup, model="sampled", phases=20 if QUICK else "us", iss=False,
                         executor=None if QUICK else "processes")
n_ok = sum(c["certified"] for c in every.cases)
print(f"{len(every.cases)} phases computed, {n_ok} certified; worst exact {every.floquet_rate:.5f} 1/s, "
      f"certified {every.certified_rate:.5f} 1/s")
print(every.status)
print("covers:", every.covers)

# %% [markdown]
# ## The simulator's measured decay
#
# Start the loop 3 cm off the orbit and watch the perturbation die out. Per period of the orbit we
# measure the largest change of the state between one period and the next, max over the period of
# |(x_{k+1} - x_k, (v_{k+1} - v_k) / omega)|: it decays like e^{-alpha t} once the first transient has
# passed, and a straight-line fit of its logarithm (periods 3 to 15, before the camera's noise floor)
# measures alpha. Three runs of 36 s:
#
# * `window`: the exact window averages of x xdot and xdot fed back (what ideal counts measure), the
#   median and the held command: the `sampled` model exactly, at phase 0;
# * `events`: the DVS camera model in the loop, calibrated count constants, the generated C law;
# * `instant` with 0.5 ms windows: exact feedback sampled ten times faster, close to the continuous
#   `plant` model.

# %%
from ebvs_cert.sim import SimConfig, simulate

FIT = slice(3, 16)  # periods used in the fit


def measured_decay(res, s):
    """Per-period change of the state, its times, and the fitted rate [1/s]."""
    n = int(round(s.orbit.period / s.control.dt))
    periods = len(res.t) // n
    X, V = res.x[: periods * n].reshape(periods, n), res.v[: periods * n].reshape(periods, n)
    d = np.array([np.max(np.hypot(X[i + 1] - X[i], (V[i + 1] - V[i]) / s.orbit.omega)) for i in range(periods - 1)])
    t = np.arange(periods - 1) * s.orbit.period
    return t, d, -np.polyfit(t[FIT], np.log(d[FIT]), 1)[0]


fast = setup.replace(control={"dt": 0.0005})
runs = {
    "window": (setup, SimConfig(duration=36.0, x0=0.03, feedback="window"), run["rate"]),
    "events": (setup, SimConfig(duration=36.0, x0=0.03), run["rate"]),
    "instant, 0.5 ms": (fast, SimConfig(duration=36.0, x0=0.03, feedback="instant"), rates["plant"][0]),
}
decays = {}
for name, (s, cfg, model_rate) in runs.items():
    res = simulate(s, cfg)
    decays[name] = measured_decay(res, s) + (model_rate,)
    m = decays[name][2]
    events = f", {res.events_total:,} events from the camera" if res.events_total else ""
    print(f"{name:>16}: measured {m:.5f} 1/s against the model's {model_rate:.5f} 1/s "
          f"({(m / model_rate - 1) * 100:+.1f} %){events}")

# %% [markdown]
# The figure shows the per-period change of the three runs on a log scale, with the fitted
# periods marked and the model's rate drawn as a line through the first fitted point: parallel
# lines mean the model predicts the decay (the cell above prints by how much each measured rate
# differs from its model). Where the `window` and `events` runs coincide, the hollow markers of the
# first surround the dots of the second.

# %%
fig, ax = plt.subplots(figsize=(9, 4.2), constrained_layout=True)
styles = ({"mfc": "none", "ms": 7}, {"ms": 3}, {"ms": 3})
for (name, (t, d, m, model_rate)), col, st in zip(decays.items(), ("tab:blue", "tab:orange", "tab:green"), styles):
    ax.semilogy(t, d, "o", color=col, label=f"{name}: measured {m:.4f} 1/s", **st)
    t0, d0 = t[FIT][0], d[FIT][0]
    tf = t[FIT]
    ax.semilogy(tf, d0 * np.exp(-model_rate * (tf - t0)), "-", color=col, lw=1,
                label=f"model rate {model_rate:.4f} 1/s")
ax.axvspan(decays["window"][0][FIT][0], decays["window"][0][FIT][-1], color="0.9", zorder=0, label="fitted periods")
ax.set(xlabel="time t [s] (36 s runs, one point per 1.5 s period)",
       ylabel="change over one period [m] (x and v / omega)",
       title="decay of a 3 cm perturbation in simulation against the certified models")
ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
ax.grid(alpha=0.3, which="both")
