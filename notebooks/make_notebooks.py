"""Build and execute the tutorial notebooks: python notebooks/make_notebooks.py (needs the notebooks extra)."""
import nbformat as nbf
from nbclient import NotebookClient

def nb(cells):
    n = nbf.v4.new_notebook()
    n.cells = [nbf.v4.new_markdown_cell(c[1]) if c[0] == "md" else nbf.v4.new_code_cell(c[1]) for c in cells]
    n.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    return n

cert = nb([
 ("md", "# Certifying the paper's limit cycle\n\nThis tutorial reproduces Corollary 1 of *Bio-Inspired Event-Based Visual Servoing for Ground Robots* and then goes beyond it: the exact Floquet rate, a periodic Lyapunov matrix P(t) proved for every t by an SDP, the exact transient constant and three ISS radii. Everything runs on the paper's setup, `ebvs_cert.paper_setup()`."),
 ("code", "from ebvs_cert import paper_setup\nfrom ebvs_cert.model.control_law import linearisation\nsetup = paper_setup()\nlinearisation()"),
 ("md", "The linearisation A(t) about x* = a sin(wt) is derived from law (8), not typed in. Corollary 1 uses the constant P = [[1, 1/p1], [1/p1, eta]] and integrates the smallest eigenvalue of Q(t) = -(PA + A^T P)/2 over a period:"),
 ("code", "from ebvs_cert.certify.corollaries import corollary1_for_setup\nc1 = corollary1_for_setup(setup)\nprint(c1.status)\nprint(f'mu = {c1.mu:.6f}, alpha = {c1.alpha:.6f}, kappa = {c1.kappa:.6f}')"),
 ("md", "## Floquet analysis: the exact rate\n\nThe monodromy matrix gives the exact exponential rate alpha* = -ln rho(M) / T; Liouville's formula is a free accuracy check."),
 ("code", "from ebvs_cert.certify.orbit import orbit_system\nfrom ebvs_cert.certify.ltv import floquet\nsys_ = orbit_system(setup)\nfl = floquet(sys_)\nprint(fl.status)\nprint('multipliers', fl.multipliers.real, ' Liouville error', fl.liouville_rel_error)"),
 ("md", "## A periodic P(t), proved for every t\n\nA constant P cannot prove any positive rate here (A(t) e1 = 0 where cos(wt) = 0). A trigonometric polynomial P(theta) of degree 4, with the decay inequality imposed for every theta through Gram matrices, reaches 0.999 of alpha*. The answer is re-verified independently before it is called certified."),
 ("code", "from ebvs_cert.certify.lyapunov import max_certified_rate\nrs = max_certified_rate(sys_, degree=4, fl=fl)\nprint(rs.status)"),
 ("code", "import numpy as np, matplotlib.pyplot as plt\nt = np.linspace(0, sys_.period, 400)\nP = rs.best.P_of_t(t)\nplt.plot(t, P[:, 0, 0], label='P11'); plt.plot(t, P[:, 0, 1], label='P12'); plt.plot(t, P[:, 1, 1], label='P22')\nplt.xlabel('t [s]'); plt.legend(); plt.title('certified periodic Lyapunov matrix');"),
 ("md", "## Transient constant and ISS radius\n\nAt the paper's rate the periodic certificate gives a much smaller kappa than Corollary 1, and never below the exact kappa*. The ISS radius of the invariant ellipsoid is compared with the paper's kappa K / alpha bound and with the simulated bang-bang worst case."),
 ("code", "from ebvs_cert.certify.lyapunov import certify_rate\nfrom ebvs_cert.certify.ltv import kappa_star\nk = certify_rate(sys_, c1.alpha, degree=4)\nprint(f'kappa: periodic P {k.kappa:.4f}, exact {kappa_star(sys_, c1.alpha):.4f}, Corollary 1 {c1.kappa:.4f}')\nfrom ebvs_cert.certify.iss import iss_radius\nr = iss_radius(sys_, setup.iss.disturbance_bound(setup.control.K), paper_gain=c1.kappa / c1.alpha, degree=2)\nprint(f'ISS radius: paper {r.paper_bound:.4f}, certified {r.certified_radius:.4f}, worst case {r.worst_case_lower:.4f}')"),
 ("md", "## Where the orbit is stable\n\nThe Floquet rate over (omega, delta), with Corollary 1's region hatched and delta_dagger dashed."),
 ("code", "from ebvs_cert.certify.maps import stability_map, plot_stability_map\nm = stability_map(setup, n=16, sdp_n=3)\nplot_stability_map(m, setup=setup);"),
])
sim = nb([
 ("md", "# From a pattern to a running controller\n\nThe symbolic estimator for any log-intensity profile, the generated C controller, and the closed loop with a simulated event camera."),
 ("code", "from ebvs_cert import paper_setup\nfrom ebvs_cert.setup import Pattern\nfrom ebvs_cert.model.estimator import derive_estimator\nfor expr, par in [('-u**2/(2*sigma**2)', {'sigma': None}), ('k*u', {'k': None}), ('A*sin(u/s)', {'A': None, 's': None})]:\n    d = derive_estimator(Pattern(expr, par))\n    print(f'{expr:>20}:  M = ({d.constant}) * {d.isolates}')"),
 ("md", "## Generated C\n\nCasADi generates `ebvs_control.c`; the plain `cc` line builds a program that reads `t xv_hat v_hat` and prints u."),
 ("code", "import subprocess, tempfile, pathlib\nfrom ebvs_cert.codegen import generate\nout = pathlib.Path(tempfile.mkdtemp())\ngen = generate(out, paper_setup())\nsubprocess.run(['cc', '-O2', 'ebvs_control.c', '-lm', '-o', 'ebvs_control'], cwd=out, check=True)\nprint(subprocess.run([str(out / 'ebvs_control')], input='0.1 0.02 0.3\\n', capture_output=True, text=True).stdout)"),
 ("md", "## Closed loop with events\n\nPlant + DVS model of both kernels + median filter + calibrated constants + the compiled controller."),
 ("code", "from ebvs_cert.sim.closed_loop import simulate, SimConfig, plot_simulation\nres = simulate(paper_setup(), SimConfig(duration=20.0))\nprint({k: round(v, 4) for k, v in res.metrics.items()}, res.events_total, 'events')\nplot_simulation(res);"),
 ("md", "## Which sign switches law (8)?\n\nThe paper switches the forward/backward plant constants on sign(v_hat). After each reversal a DVS pixel needs 2C of contrast before it fires again, so v_hat stays near 0 and the friction term p3 is blended away: the amplitude falls short and the centre wanders. Switching on the orbit's own velocity (`switch = 'reference'`, the switching the certified linearisation assumes) removes that."),
 ("code", "import dataclasses\nref = dataclasses.replace(paper_setup(), control=dataclasses.replace(paper_setup().control, switch='reference'))\nres_ref = simulate(ref, SimConfig(duration=20.0))\nfor name, r in (('v_hat (paper)', res), ('reference', res_ref)):\n    m = r.metrics\n    print(f\"{name:>14}: amplitude {m['amplitude']:.4f} m, centre {m['center']:+.4f} m, orbit error rms {m['orbit_error_rms']:.4f} m\")\nplot_simulation(res_ref);"),
])
for name, n in (("01_certify_the_paper_orbit.ipynb", cert), ("02_controller_and_simulation.ipynb", sim)):
    NotebookClient(n, timeout=600, kernel_name="python3").execute()
    nbf.write(n, f"notebooks/{name}")
    print("wrote", name)
