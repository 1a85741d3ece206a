# %% [markdown]
# # 2. Your own pattern: derive the estimator, read what it isolates and how wrong it can be
#
# The car looks at a monitor that shows a log-intensity profile f(u) (u: image column in px). When
# the car moves by x, the image shifts by mu = -fx x / Z and every pixel of a kernel fires events
# as f changes under it. Theorem 1 of the paper says that the net count (ON minus OFF) of an
# N_u x N_v kernel over a short window dt is, to first order,
#
# N_net ~ M dt, with M = -(N_u N_v fx / (C Z)) xdot f'(mu),
#
# so a quadratic pattern measures x xdot and a linear one xdot: exactly what law (8) needs.
# `ec.derive_estimator` does this derivation symbolically for *any* f(u), and
# `ec.estimator_bounds` evaluates the error bounds |N_net - M dt| <= L_time dt^2 + L_space dt for a
# concrete camera, kernel and motion. This tutorial runs in well under a second of computing, so it
# has no quick mode.

# %%
import matplotlib.pyplot as plt
import numpy as np

import ebvs_cert as ec
from ebvs_cert.model.estimator import estimator_function
from ebvs_cert.model.profile import ideal_net_count

setup = ec.paper_setup()
cam = setup.camera
print(f"camera: fx = {cam.fx} px, Z = {cam.Z} m, contrast threshold C = {cam.C}")

# %% [markdown]
# ## The paper's two patterns
#
# A profile is a sympy expression in `u` and named parameters; a parameter given as `None` stays
# a symbol. `isolates` is the function of the state that the count measures, `constant` the lumped
# factor in front of it (camera and kernel symbols kept).

# %%
for expr, params in (("-u**2/(2*sigma**2)", {"sigma": None}), ("k*u", {"k": None})):
    d = ec.derive_estimator(ec.Pattern(expr, params))
    print(f"f(u) = {expr:<20} M = ({d.constant}) * {d.isolates}")

# %% [markdown]
# ## New profiles
#
# Any smooth profile works. A cubic measures x^2 xdot, a quartic x^3 xdot, and a sinusoid or an
# exponential gives a velocity weighted by a function of the position that does not factor into a
# power: the derivation says so instead of pretending.

# %%
profiles = [
    ("c*u**3", {"c": None}),
    ("-u**4/(4*s**4)", {"s": None}),
    ("A*sin(u/s)", {"A": None, "s": None}),
    ("A*exp(u/s)", {"A": None, "s": None}),
]
for expr, params in profiles:
    d = ec.derive_estimator(ec.Pattern(expr, params))
    print(f"f(u) = {expr:<16} isolates {str(d.isolates):<28} constant {d.constant}")

# %% [markdown]
# ## Theorem 1's error bounds for the cubic
#
# Give the parameter a value and pick a motion envelope (here the paper's orbit: bounds on |x|,
# |xdot| and |xddot|, printed below). `estimator_bounds` takes the sups F_n of
# |f^(n)| over the columns the kernel actually sees, L_time and L_space of Theorem 1, and eps, the
# bound on the error of the isolated quantity (here x^2 xdot, in m^3/s) per window.
# `eps_paper` is the paper's simpler convention (F_n over |u| <= N_u only). It ignores that the
# kernel sweeps across the pattern as the car moves: for a profile whose derivatives grow away from
# the centre, such as this cubic, it comes out smaller than the bound over the columns actually seen
# (both printed) and is not guaranteed.

# %%
c = 1.0e-9  # f(u) = c u^3 spans +-1.7 log-intensity units over the monitor's +-1200 px
cubic = ec.Pattern("c*u**3", {"c": c})
env = ec.MotionEnvelope.from_orbit(setup.orbit.a, setup.orbit.omega)
dt = setup.control.dt
b = ec.estimator_bounds(cubic, setup.kernel_q, cam, env, dt)
print(f"envelope: |x| <= {env.x_max:.3f} m, |xdot| <= {env.v_max:.3f} m/s, |xddot| <= {env.a_max:.3f} m/s^2; "
      f"window dt = {dt * 1e3:g} ms")
print(f"columns seen: {b.u_seen[0]:.0f} .. {b.u_seen[1]:.0f} px;  F1, F2, F3 = " + ", ".join(f"{f:.3g}" for f in b.F))
print(f"L_time = {b.L_time:.4g} counts/s^2, L_space = {b.L_space:.4g} counts/s (tight: {b.L_space_tight:.4g})")
print(f"constant = {b.constant:.6g} events/s per m^3/s of x^2 xdot")
print(f"eps = {b.eps:.4g} m^3/s (x^2 xdot), paper's convention {b.eps_paper:.4g};  bound per window "
      f"{b.bound():.3f} counts;  status: {b.status}")

# %% [markdown]
# ## Check it against the exact ideal counts
#
# `ideal_net_count` is the independent reference: the exact ideal count of the kernel between two
# positions, sum over the kernel of (f(u + mu_end) - f(u + mu_start)) / C. Along the paper's orbit
# the figure shows, per 5 ms window, the exact count beside the estimator's M dt (top), and the
# difference against Theorem 1's bound (bottom): the difference must stay under the bound. The
# bound takes the worst speed and the worst acceleration of the envelope at once, so it is loose
# here; the cell prints by how much.

# %%
a, w = setup.orbit.a, setup.orbit.omega
tk = np.arange(0.0, setup.orbit.period, dt)
x0, x1 = a * np.sin(w * tk), a * np.sin(w * (tk + dt))
exact = ideal_net_count(cubic, setup.kernel_q, cam, x0, x1)
M = estimator_function(cubic, setup.kernel_q, cam)
tm = tk + dt / 2
first_order = M(a * np.sin(w * tm), a * w * np.cos(w * tm)) * dt  # M at the window's midpoint
err = np.abs(exact - first_order)
print(f"largest |count - M dt| = {err.max():.4f} events, Theorem 1 bound {b.bound():.4f} events "
      f"({err.max() / b.bound():.3f} of it)")
print(f"as an error of x^2 xdot: {err.max() / abs(b.constant) / dt:.3g} m^3/s against eps = {b.eps:.3g} "
      f"(paper's convention {b.eps_paper:.3g})")
assert np.all(err <= b.bound())
fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True, constrained_layout=True)
ax1.plot(tk, exact, "k", lw=1.5, label="exact ideal count")
ax1.plot(tk, first_order, "--", color="tab:orange", label="M dt (Theorem 1)")
ax1.set(ylabel="net count per window [events]",
        title=f"cubic pattern f(u) = {c:g} u$^3$: counts of a 40 x 40 px kernel over one period of the orbit")
ax1.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
ax2.semilogy(tk, np.maximum(err, 1e-6), "k", lw=1, label="|count - M dt|")
ax2.axhline(b.bound(), color="tab:red", ls="--", label="Theorem 1 bound")
ax2.set(xlabel="window start t [s] (one period, 0 to 1.5 s)", ylabel="error [events per window]")
ax2.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
for ax in (ax1, ax2):
    ax.grid(alpha=0.3, which="both")

# %% [markdown]
# ## Weighted and asymmetric kernels
#
# A kernel may weight its pixels. The weights enter through their total W_0 = sum(w) (in place of
# N_u N_v) and through their first moment S_u = sum(w u): a kernel that is not symmetric about
# its centre adds a term proportional to f''(mu) S_u. For the paper's quadratic pattern f'' is a
# constant, so an asymmetric kernel adds a pure xdot term to the x xdot estimate: a bias that
# `weighted_M` keeps and `estimator_bounds` reports in its status.

# %%
gauss = ec.Pattern("-u**2/(2*sigma**2)", {"sigma": 330.0})
d = ec.derive_estimator(ec.Pattern("-u**2/(2*sigma**2)", {"sigma": None}))
print("weighted M      :", d.weighted_M)
print("asymmetric term :", d.asymmetric_term)
nu, nv = setup.kernel_q.nu, setup.kernel_q.nv
ramp = np.tile(np.linspace(0.5, 1.5, nu), (nv, 1))  # weights rising from left to right
weighted = ec.Kernel(nu=nu, nv=nv, offset_v=setup.kernel_q.offset_v, weights=ramp)
print(f"ramp kernel: W_0 = {weighted.total_weight:.1f}, S_u = {weighted.first_moment:.1f} px, "
      f"symmetric: {weighted.symmetric}")
bw = ec.estimator_bounds(gauss, weighted, cam, env, dt)
print("status:", bw.status)

# %% [markdown]
# The figure compares, along the orbit, the exact counts of the ramp kernel with the estimator that
# keeps the asymmetric term (top), and shows the error of that estimator and of the one that drops
# the term (the symmetric formula, rescaled to W_0) in the bottom panel: without the term the error
# follows the velocity.

# %%
exact_w = ideal_net_count(gauss, weighted, cam, x0, x1)
xm, vm = a * np.sin(w * tm), a * w * np.cos(w * tm)
with_term = estimator_function(gauss, weighted, cam, include_asymmetric=True)(xm, vm) * dt
without = estimator_function(gauss, weighted, cam, include_asymmetric=False)(xm, vm) * dt
print(f"largest error per window: with the asymmetric term {np.abs(exact_w - with_term).max():.3f}, "
      f"without it {np.abs(exact_w - without).max():.3f} events")
fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True, constrained_layout=True)
ax1.plot(tk, exact_w, "k", lw=1.5, label="exact ideal count")
ax1.plot(tk, with_term, "--", color="tab:orange", label="weighted M dt")
ax1.set(ylabel="net count per window [events]",
        title="ramp-weighted 40 x 40 px kernel on the Gaussian pattern (sigma = 330 px), one period")
ax1.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
ax2.plot(tk, exact_w - with_term, color="tab:orange", label="with the S_u term")
ax2.plot(tk, exact_w - without, color="tab:blue", label="S_u term dropped")
ax2.set(xlabel="window start t [s] (one period, 0 to 1.5 s)", ylabel="count - estimate [events]")
ax2.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
for ax in (ax1, ax2):
    ax.grid(alpha=0.3)
