# %% [markdown]
# # 1. Certify the paper's orbit in one call, then take it apart
#
# *Bio-Inspired Event-Based Visual Servoing for Ground Robots* drives a car along the limit cycle
# x\*(t) = a sin(omega t) with law (8) and proves it stable with a constant Lyapunov matrix
# (Corollary 1) and an ISS bound (Corollary 2). This tutorial
#
# 1. certifies the paper's orbit with one library call, `ebvs_cert.certify_setup`;
# 2. takes that certificate apart: Corollary 1, the exact Floquet rate, the periodic Lyapunov
#    matrix P(t) proved for every t, the transient constant kappa and the ISS radii;
# 3. changes the setup with a TOML override (what `ebvs-cert certify --config FILE` reads) and
#    certifies again.
#
# Every number in the text is printed by a cell; the text only says what to look at.
# In the test suite this notebook runs in a quick mode (`EBVS_TUTORIAL_QUICK=1`): the one call
# skips the ISS part (its worst-case search takes most of the call's time), the ISS section then
# computes the invariant ellipsoid alone with a shorter search, and the stability map is coarser.
# The committed notebook ran in full mode.

# %%
import os

import matplotlib.pyplot as plt
import numpy as np

import ebvs_cert as ec

QUICK = os.environ.get("EBVS_TUTORIAL_QUICK") == "1"
setup = ec.paper_setup()
print(f"orbit a = {setup.orbit.a} m, period {setup.orbit.period} s (omega = {setup.orbit.omega:.4f} rad/s), "
      f"gain K = {setup.control.K}, delta = K a^2 = {setup.delta:.4f}")

# %% [markdown]
# ## One call
#
# `certify_setup(setup, model="paper")` certifies the paper's own model: law (8) linearised about
# the orbit, with the forward plant constants and exact feedback. (The default model,
# `sampled`, is the loop the robot actually runs: tutorial 3 compares the three.) The call does
# Floquet, the largest rate a periodic P(t) proves, kappa at Corollary 1's rate, the tight
# Lyapunov-ODE route and the ISS radii of Corollary 2. `seconds` says where the time went.

# %%
cert = ec.certify_setup(setup, model="paper", iss=not QUICK)
print("certified:", cert.certified)
print("status   :", cert.rate_search.status)
print("seconds  :", {k: round(v, 2) for k, v in cert.seconds.items()})

# %% [markdown]
# ## Corollary 1: the paper's constant P
#
# Corollary 1 takes P = [[1, 1/p1], [1/p1, eta]], integrates the smallest eigenvalue of
# Q(t) = -(P A(t) + A(t)^T P) / 2 over a period to get mu, and certifies alpha = mu / (T lambda_max(P)).
# It has to integrate: A(t) e1 = 0 wherever cos(omega t) = 0, so Q(t) is singular there (its smallest
# eigenvalue over the period, printed below, is zero) and no constant P proves a rate at every instant.
# The paper's printed values sit beside ours (`ebvs_cert.paper.printed`).

# %%
from ebvs_cert.paper.printed import PRINTED_COR1

c1 = cert.constant_P
print(c1.status)
for name in ("delta", "eta_dagger", "mu", "alpha", "kappa"):
    ours = setup.delta if name == "delta" else getattr(c1, name)
    print(f"  {name:>10}: paper {PRINTED_COR1[name]:<9g} ours {ours:.7g}")
print(f"  min over t of lambda_min(Q(t)) = {c1.min_lambda_Q:.3g}, lambda_min(P) = {c1.lambda_min_P:.4f}, "
      f"lambda_max(P) = {c1.lambda_max_P:.4f}")

# %% [markdown]
# ## Floquet: the exact rate
#
# A(t) has period T = pi / omega. The monodromy M = Phi(T, 0) gives the exact exponential rate
# alpha\* = -ln rho(M) / T: no Lyapunov certificate can prove more. Liouville's formula
# (det M = exp of the integral of tr A) is a free accuracy check of the integration.

# %%
fl = cert.floquet
print(fl.status)
print("Floquet multipliers:", np.round(np.abs(fl.multipliers), 5))
print(f"exact rate alpha* = {fl.rate:.6f} 1/s, Corollary 1 proves {c1.alpha:.6f} 1/s "
      f"({c1.alpha / fl.rate:.3f} of it)")
print(f"Liouville relative error {fl.liouville_rel_error:.1e}")

# %% [markdown]
# ## A periodic P(t), proved for every t
#
# The certificate is a trigonometric polynomial P(theta), theta = 2 omega t, with
# -(Pdot + A^T P + P A + 2 alpha P) >= margin I and I <= P <= gamma I imposed for *every* t through Gram
# matrices, solved as an SDP and then re-verified on a fine grid with A(t) evaluated from the
# symbolic linearisation. `cert.P(t)` evaluates it. With the state xi = (x - x\*, xdot - xdot\*) in
# (m, m/s) and V = xi^T P xi in m^2, P11 is dimensionless, P12 is in s and P22 in s^2. The left
# panel shows the entries over one period of A(t), the right one the eigenvalues of P(t) between
# the bounds 1 and gamma that the SDP imposes.

# %%
best = cert.rate_search.best
print(f"certified rate {best.rate:.6f} 1/s = {best.rate / fl.rate:.4f} of alpha*, degree {best.degree}, "
      f"gamma = {best.gamma:.3f}, verification margin on the grid {best.margin_grid:.2e}")
t = np.linspace(0.0, fl.period, 401)
P = cert.P(t)
eig = np.linalg.eigvalsh(P)
fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 3.8), constrained_layout=True)
ax1.plot(t, P[:, 0, 0], label="P11 [-]")
ax1.plot(t, P[:, 0, 1], label="P12 [s]")
ax1.plot(t, P[:, 1, 1], label="P22 [s$^2$]")
ax1.set(xlabel="time t [s]", ylabel="entry of P(t) [-, s, s$^2$]",
        title=f"certified P(t) at alpha = {best.rate:.4f} 1/s, one period of A(t)")
ax1.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
ax1.grid(alpha=0.3)
ax2.plot(t, eig[:, 0], label="lambda_min P(t)")
ax2.plot(t, eig[:, 1], label="lambda_max P(t)")
ax2.axhline(1.0, color="k", ls=":", lw=1, label="bound 1")
ax2.axhline(best.gamma, color="k", ls="--", lw=1, label="bound gamma")
ax2.set(xlabel="time t [s]", ylabel="eigenvalue of P(t) [-]", yscale="log",
        title="eigenvalues of P(t) inside I <= P <= gamma I")
ax2.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
ax2.grid(alpha=0.3, which="both")

# %% [markdown]
# ## The transient constant kappa
#
# A certificate at rate alpha gives ||xi(t)|| <= kappa e^{-alpha (t - s)} ||xi(s)||. At Corollary 1's
# rate we compare three constants: the paper's (from its constant P), ours (from the periodic P(t)
# at the same rate) and the exact kappa\* = sup ||Phi(t, s)|| e^{alpha (t - s)}, which no certificate
# can beat. The figure draws the worst-case growth from s = 0, ||Phi(t, 0)||, against the three bounds.

# %%
from ebvs_cert.certify import orbit_system
from ebvs_cert.certify.ltv import transition_grid

alpha = cert.kappa_alpha
print(f"at alpha = {alpha:.6f} 1/s: kappa paper {c1.kappa:.4f}, periodic P(t) {cert.kappa_cert.kappa:.4f}, "
      f"exact kappa* {cert.kappa_star:.4f}")
sys_ = orbit_system(setup)
tt = np.linspace(0.0, 8 * sys_.period, 800)
phi = np.linalg.norm(transition_grid(sys_, tt), ord=2, axis=(1, 2))
fig, ax = plt.subplots(figsize=(9, 3.8), constrained_layout=True)
ax.semilogy(tt, phi, "k", lw=1.2, label="||Phi(t, 0)|| (exact)")
for k, name, style in ((c1.kappa, "Corollary 1", "--"), (cert.kappa_cert.kappa, "periodic P(t)", "-."),
                       (cert.kappa_star, "exact kappa*", ":")):
    ax.semilogy(tt, k * np.exp(-alpha * tt), style, label=f"{name}: {k:.3f} e^(-alpha t)")
ax.set(xlabel="time t [s]", ylabel="gain ||Phi(t, 0)|| [-] (2-norm in (m, m/s))",
       title=f"worst-case transient from t = 0 and its bounds at alpha = {alpha:.4f} 1/s (8 periods of A(t))")
ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
ax.grid(alpha=0.3, which="both")

# %% [markdown]
# ## ISS: how far the estimation errors push the car off the orbit
#
# Corollary 2 bounds the effect of the estimation errors as a disturbance |d| <= d_max on the
# acceleration, and the paper's radius is (kappa / alpha) d_max. The invariant ellipsoid of a
# periodic P(t) gives a certified radius, and a bang-bang disturbance, simulated, gives a lower
# bound on the true worst case: the certified radius must lie above it. The radii bound the limit of
# ||xi(t)|| in the (m, m/s) norm; the figure shows the ellipsoid {xi : xi^T P(t) xi <= d_max^2} at
# four instants of a period, inside the circle of the certified radius.

# %%
if cert.iss is not None:
    iss = cert.iss
    print(iss.status)
    d_max, ell = iss.disturbance_bound, iss.ellipsoid
    radius, worst, paper_radius = iss.certified_radius, iss.worst_case_lower, iss.paper_bound
else:  # quick mode: the ellipsoid alone, 3 golden-section steps over its multiplier, no worst-case search
    from ebvs_cert.certify.iss import invariant_ellipsoid

    d_max = setup.iss.disturbance_bound(setup.control.K)
    ell = invariant_ellipsoid(sys_, degree=2, iters=3)
    print("quick mode:", ell.status)
    radius, worst, paper_radius = ell.radius_per_unit * d_max, 0.0, c1.kappa / c1.alpha * d_max
print(f"d_max = {d_max:.4f} m/s^2")
print(f"radius of ||xi||: paper (Corollary 2) {paper_radius:.4f}, certified ellipsoid {radius:.4f}, "
      f"worst case found {worst:.4f}")
assert radius >= worst
fig, ax = plt.subplots(figsize=(6.5, 4.2), constrained_layout=True)
circle = np.stack([np.cos(np.linspace(0, 2 * np.pi, 300)), np.sin(np.linspace(0, 2 * np.pi, 300))])
for tk in np.linspace(0, sys_.period, 5)[:-1]:
    # {xi : xi^T P(t) xi <= d_max^2}: P(t)^(-1/2) maps the circle of radius d_max onto its boundary
    w, V = np.linalg.eigh(ell.P(tk))
    pts = V @ np.diag(1 / np.sqrt(w)) @ V.T @ circle * d_max
    ax.plot(pts[0], pts[1], lw=1, label=f"ellipsoid at t = {tk:.3f} s")
ax.plot(*(circle * radius), "k--", lw=0.8, label="certified radius")
if worst > 0:
    ax.plot(*(circle * worst), "k:", lw=0.8, label="worst case found")
ax.set_aspect("equal", adjustable="datalim")
ax.set(xlabel="position error x - x* [m]", ylabel="velocity error xdot - xdot* [m/s]",
       title=f"invariant ellipsoid for |d| <= {d_max:.4f} m/s$^2$ at four instants")
ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
ax.grid(alpha=0.3)

# %% [markdown]
# ## Change the setup with TOML
#
# Every command reads `--config FILE.toml`, and the library reads the same file with
# `ec.load_setup(path)` (or a nested dict). A section overrides only the fields it names; the
# rest stays the paper's. Here: a smaller, faster orbit and a higher gain.

# %%
toml_text = """
[orbit]
a = 0.12
omega = 5.0

[control]
K = 2.0
"""
with open("my_setup.toml", "w") as fh:
    fh.write(toml_text)
mine = ec.load_setup("my_setup.toml")
print(f"a = {mine.orbit.a} m, omega = {mine.orbit.omega} rad/s, K = {mine.control.K}, delta = {mine.delta:.4f}; "
      f"plant p1 = {mine.plant.p1_fwd} (unchanged)")
cert2 = ec.certify_setup(mine, model="paper", iss=False)
print("status:", cert2.rate_search.status)
print(f"Corollary 1: {cert2.constant_P.status}")
rows = {"paper's setup": cert, "my_setup.toml": cert2}
for name, c in rows.items():
    print(f"{name:>14}: alpha* {c.floquet.rate:.5f}, certified {c.rate_search.rate:.5f}, "
          f"Corollary 1 {c.constant_P.alpha if c.constant_P.certified else float('nan'):.5f} 1/s")

# %% [markdown]
# The stability map puts this in context: the exact Floquet rate over (omega, delta) and (omega, a)
# for the plant and gain of the paper's setup (the star), Corollary 1's region, delta_dagger and a
# few SDP-certified points. A(t) depends on p1, delta and omega only, so the left panel also
# locates the TOML setup: its (omega, delta) is printed below the map.

# %%
from ebvs_cert.certify import plot_stability_map

n, sdp_n = (4, 0) if QUICK else (16, 3)
m = ec.stability_map(setup, n=n, sdp_n=sdp_n)
fig = plot_stability_map(m, setup=setup)
print(f"map on a {n} x {n} grid, {sdp_n ** 2} SDP points" + (" (quick mode)" if QUICK else ""))
print(f"my_setup.toml in the left panel: omega = {mine.orbit.omega} rad/s, delta = {mine.delta:.4f}")
