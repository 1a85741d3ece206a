"""Benchmark: cost of one evaluation of law (8), generated C against numpy and casadi.

Rows: the C batch loop (what the simulator and runtime call), one ctypes call of the
compiled C, one casadi.Function call, one numpy call (scalar), numpy vectorised per
element. Ratios against the numpy scalar call. Run: python benchmarks/bench_controller.py
"""

from __future__ import annotations

import time

import numpy as np

from ebvs_cert.codegen import load
from ebvs_cert.model.control_law import casadi_law, numpy_law
from ebvs_cert.setup import paper_setup


def per_call(fn, n):
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best / n


def main() -> None:
    s = paper_setup()
    law, F, u = load(s), casadi_law(s), numpy_law(s)
    rng = np.random.default_rng(0)
    N = 1_000_000
    t, xv, v = rng.uniform(0, 30, N), rng.uniform(-0.1, 0.1, N), rng.uniform(-1, 1, N)
    n_small = 20_000
    rows = {
        "C batch loop": per_call(lambda: law.batch(t, xv, v), N),
        "C via ctypes, one call": per_call(lambda: [law(t[i], xv[i], v[i]) for i in range(n_small)], n_small),
        "casadi.Function, one call": per_call(lambda: [F(t[i], xv[i], v[i]) for i in range(2000)], 2000),
        "numpy law, one call": per_call(lambda: [u(t[i], xv[i], v[i]) for i in range(5000)], 5000),
        "numpy law, vectorised": per_call(lambda: u(t, xv, v), N),
    }
    base = rows["numpy law, one call"]
    print("law (8) evaluation cost (best of 3)")
    print(f"{'route':<28} {'per call':>12} {'speed-up vs numpy call':>24}")
    for name, sec in rows.items():
        print(f"{name:<28} {sec * 1e9:>9.1f} ns {base / sec:>23.1f}x")


if __name__ == "__main__":
    main()
