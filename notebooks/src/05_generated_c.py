# %% [markdown]
# # 5. Generated C: build it, call it from Python and from the shell, check it, close the loop on it
#
# Law (8) runs on the robot as C code that CasADi generates from the same symbolic expression the
# certificates are derived from. This tutorial generates it, builds it the way a robot's build
# would (a plain `cc` line), calls it from Python (through `ebvs_cert.codegen.load`, which compiles a
# shared library once, cached by a hash of the source) and from the shell (the compiled program
# reads `t xv_hat v_hat` triples on standard input and prints u), checks it against the numpy and
# the sympy forms of the law, and then runs the simulated closed loop on it.
# Everything here takes a few seconds, so there is no quick mode.

# %%
import shutil
import subprocess
import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import sympy as sp

import ebvs_cert as ec
from ebvs_cert import codegen
from ebvs_cert.model.control_law import SYM, T, law_parameters, numpy_law, switching_law_expression

setup = ec.paper_setup()
print(f"law (8) of the paper's setup: a = {setup.orbit.a} m, omega = {setup.orbit.omega:.4f} rad/s, "
      f"K = {setup.control.K}, switch {setup.control.switch!r}")

# %% [markdown]
# ## Generate
#
# `ec.generate(folder, setup)` writes `ebvs_control.c` and `ebvs_control.h` (what `ebvs-cert codegen
# --out gen` writes). The header declares CasADi's calling convention and three small wrappers:
# one call, a batch loop, and a `main` for the standalone program (left out with `-DEBVS_NO_MAIN`).

# %%
gen = ec.generate("gen", setup)
print("files:", gen.c_file.name, gen.h_file.name, f"({gen.c_file.stat().st_size:,} bytes of C)")
print("inputs", gen.inputs, "-> outputs", gen.outputs)
print("baked-in parameters:", {k: round(v, 6) for k, v in gen.parameters.items()})
wrappers = [line for line in gen.h_file.read_text().splitlines() if "_eval1(" in line or "_batch(" in line
            or line.startswith("int ebvs_control(")]
print("\n".join(wrappers))

# %% [markdown]
# ## Build it from the shell
#
# The standalone program needs nothing but the C library and libm.

# %%
cc = codegen.find_compiler()
build = [cc, "-O2", "ebvs_control.c", "-lm", "-o", "ebvs_control"]
print("$", " ".join([Path(cc).name, *build[1:]]))
subprocess.run(build, cwd="gen", check=True)
program = Path("gen", "ebvs_control").resolve()
out = subprocess.run([str(program)], input="0.1 0.02 0.3\n", capture_output=True, text=True, check=True)
print("$ echo '0.1 0.02 0.3' | ./ebvs_control")
print(out.stdout.strip())

# %% [markdown]
# ## Call it from Python
#
# `codegen.load(setup)` generates, compiles (once; the shared library is cached under a hash of the
# source, the compiler and its flags) and loads the law with ctypes. A call is `law(t, xv_hat, v_hat)`;
# `law.batch(t, xv_hat, v_hat)` runs the C loop over arrays, which is what the simulator and the
# runtime use.

# %%
law = codegen.load(setup)
print("shared library:", law.path.name)
print(f"u(0.1, 0.02, 0.3) = {law(0.1, 0.02, 0.3):.17g}")

# %% [markdown]
# ## Check it against the law
#
# Three independent evaluations of the same law on 2,000 random inputs: the C library in memory, the
# C program through its text output (`%.17g`), and the numpy function lambdified from the sympy
# expression; and at a few points the sympy expression itself, evaluated in 30-digit arithmetic.

# %%
rng = np.random.default_rng(0)
n = 2000
t = rng.uniform(0, 30, n)
xv = rng.uniform(-0.15, 0.15, n)
v = rng.uniform(-1.0, 1.0, n)
u_c = law.batch(t, xv, v)
u_np = numpy_law(setup)(t, xv, v)
text = "".join(f"{a:.17g} {b:.17g} {c:.17g}\n" for a, b, c in zip(t, xv, v))
u_prog = np.array(subprocess.run([str(program)], input=text, capture_output=True, text=True,
                                 check=True).stdout.split(), dtype=float)
expr = switching_law_expression(switch=setup.control.switch)
values = law_parameters(setup)
expr = expr.subs({s: values[s.name] for s in expr.free_symbols if s.name in values})
exact = np.array([float(sp.N(expr.subs({T: a, SYM.xv_hat: b, SYM.v_hat: c}), 30)) for a, b, c in zip(t[:20], xv[:20], v[:20])])
scale = np.abs(u_np).max()
print(f"max |C library - numpy|  = {np.abs(u_c - u_np).max():.2e}   (|u| up to {scale:.3f})")
print(f"max |C program - numpy|  = {np.abs(u_prog - u_np).max():.2e}")
print(f"max |C library - sympy (30 digits)| on 20 points = {np.abs(u_c[:20] - exact).max():.2e}")
assert np.allclose(u_c, u_np, rtol=0, atol=1e-12) and np.allclose(u_prog, u_np, rtol=0, atol=1e-9)
assert np.allclose(u_c[:20], exact, rtol=0, atol=1e-12)

# %% [markdown]
# Along the orbit, with exact estimates (xv_hat = x\* xdot\*, v_hat = xdot\*), the command is the
# feed-forward that holds the car on x\* = a sin(omega t). The figure shows it over one period and
# the difference between the C code and numpy (zero where the two agree to the last bit).

# %%
a, w = setup.orbit.a, setup.orbit.omega
tt = np.linspace(0.0, setup.orbit.period, 601)
xs, vs = a * np.sin(w * tt), a * w * np.cos(w * tt)
uc, un = law.batch(tt, xs * vs, vs), numpy_law(setup)(tt, xs * vs, vs)
fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 5.2), sharex=True, constrained_layout=True)
ax1.plot(tt, uc, lw=1.5, label="generated C")
ax1.plot(tt, un, "k--", lw=0.8, label="numpy (from sympy)")
ax1.set(ylabel="duty command u [-]", title="law (8) along the orbit over one period (1.5 s): C against numpy")
ax1.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
ax2.plot(tt, uc - un, color="tab:red", lw=0.8)
ax2.set(xlabel="time t [s]", ylabel="C - numpy [-]")
for ax in (ax1, ax2):
    ax.grid(alpha=0.3)

# %% [markdown]
# What a call costs: the C batch loop against one numpy call per sample (the price of calling the
# law from Python once per window).

# %%
law_np = numpy_law(setup)
t0 = time.perf_counter()
for _ in range(20):
    law.batch(t, xv, v)
c_ns = (time.perf_counter() - t0) / (20 * n) * 1e9
t0 = time.perf_counter()
for a_, b_, c_ in zip(t[:500], xv[:500], v[:500]):
    law_np(a_, b_, c_)
np_us = (time.perf_counter() - t0) / 500 * 1e6
print(f"C batch loop: {c_ns:.0f} ns per sample; numpy, one call per sample: {np_us:.1f} us")

# %% [markdown]
# ## Close the loop on it
#
# `ec.simulate` runs the plant, the event camera model, the kernel counts and the median filter, and
# asks the law for a command once per window; passing `law=law` makes that the C library loaded
# above. (It is also the default: the simulator loads the setup's compiled law itself.) The figure is
# the library's own `plot_simulation`.

# %%
res = ec.simulate(setup, ec.SimConfig(duration=10.0), law=law)
m = res.metrics
print(f"10 s with events in the loop: amplitude {m['amplitude']:.4f} m (a = {a} m), centre {m['center']:+.4f} m, "
      f"period {m['period']:.4f} s, {res.events_total:,} events, {res.realtime_factor:.1f}x real time")
fig = ec.plot_simulation(res)
print("compiler:", shutil.which(Path(cc).name) or cc)
