"""Benchmark: time to the full certificate of the paper's orbit, ours against a plain bisection.

ours     : Floquet rate alpha_star first, then one compiled (DPP) SDP re-solved at
           0.999 alpha_star, 0.99 alpha_star, ... until one passes verification.
baseline : plain bisection over alpha on [0, -tr(A0)/n] (the trace bound on any rate),
           a fresh cvxpy problem per step, until the bracket is within 0.1 % of its top.

Both verify every solution the same way. Run: python benchmarks/bench_certify.py
"""

from __future__ import annotations

import time

import numpy as np

from ebvs_cert.certify.ltv import floquet
from ebvs_cert.certify.lyapunov import PeriodicLyapunovProblem, max_certified_rate
from ebvs_cert.certify.orbit import orbit_system
from ebvs_cert.setup import paper_setup

DEGREE = 4
REPEAT = 3


def ours(sys):
    t0 = time.perf_counter()
    fl = floquet(sys)
    t_fl = time.perf_counter() - t0
    t1 = time.perf_counter()
    rs = max_certified_rate(sys, degree=DEGREE, fl=fl, refine=0)
    total_sdp = time.perf_counter() - t1
    best = rs.best
    verify = best.verify_seconds if best else 0.0
    return {"floquet": t_fl, "sdp": total_sdp - verify, "verify": verify, "solves": len(rs.tried),
            "rate": rs.rate, "total": time.perf_counter() - t0}


def baseline(sys):
    t0 = time.perf_counter()
    lo, hi = 0.0, -float(np.trace(sys.trig.c0)) / sys.n
    solves, verify, best = 0, 0.0, None
    while hi - lo > 1e-3 * hi:
        mid = 0.5 * (lo + hi)
        cert = PeriodicLyapunovProblem(sys, DEGREE).solve(mid)  # fresh compile each step
        solves += 1
        verify += cert.verify_seconds
        if cert.certified:
            lo, best = mid, cert
        else:
            hi = mid
    total = time.perf_counter() - t0
    return {"floquet": 0.0, "sdp": total - verify, "verify": verify, "solves": solves,
            "rate": best.rate if best else None, "total": total}


def best_of(fn, sys):
    runs = [fn(sys) for _ in range(REPEAT)]
    return min(runs, key=lambda r: r["total"])


def main() -> None:
    sys = orbit_system(paper_setup())
    alpha_star = floquet(sys).rate
    rows = {"ours": best_of(ours, sys), "plain bisection": best_of(baseline, sys)}
    base = rows["plain bisection"]["total"]
    print(f"certificate of the paper's orbit (degree {DEGREE}, alpha* = {alpha_star:.6f}, best of {REPEAT})")
    print(f"{'method':<16} {'solves':>6} {'floquet s':>10} {'sdp s':>8} {'verify s':>9} {'total s':>8} "
          f"{'rate/alpha*':>12} {'speed-up':>9}")
    for name, r in rows.items():
        frac = r["rate"] / alpha_star if r["rate"] else float("nan")
        print(f"{name:<16} {r['solves']:>6d} {r['floquet']:>10.4f} {r['sdp']:>8.3f} {r['verify']:>9.3f} "
              f"{r['total']:>8.3f} {frac:>12.5f} {base / r['total']:>8.1f}x")


if __name__ == "__main__":
    main()
