"""Benchmark: building and solving the periodic-Lyapunov SDP (PeriodicLyapunovProblem), two routes.

Cases: the paper's orbit at degree 12, 4 and 2, and random 2-4 state systems at degree 2 (drawn as
the soundness test draws them). Per case: build + first solve (construction, compilation, clarabel,
verification) and one re-solve at another rate. The routes side by side: ``clarabel`` (the conic
program written out and handed to clarabel, the default) against the baseline ``cvxpy`` (the same
program stated in cvxpy and compiled by it, the route before certify/conic.py), interleaved in this
process, with their results compared (gamma, verdict).

    python benchmarks/bench_sdp.py [--repeat N]

Times are the best of ``--repeat`` runs (the machine's speed drifts); ratios are cvxpy / clarabel.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from ebvs_cert.certify.ltv import PeriodicSystem, floquet
from ebvs_cert.certify.lyapunov import PeriodicLyapunovProblem
from ebvs_cert.certify.orbit import orbit_system
from ebvs_cert.setup import paper_setup

RANDOM_SYSTEMS = 12
SEED = 2026
REPEAT = 3
ROUTES = ("cvxpy", "clarabel")


def random_system(rng: np.random.Generator, n: int) -> PeriodicSystem:
    """As tests/conftest.py's random_trig_system."""
    A0 = rng.normal(size=(n, n))
    A0 -= (np.max(np.linalg.eigvals(A0).real) + rng.uniform(-0.6, 0.9)) * np.eye(n)
    A1c = rng.normal(scale=rng.uniform(0.2, 1.5), size=(n, n))
    A1s = rng.normal(scale=rng.uniform(0.2, 1.5), size=(n, n))
    return PeriodicSystem.from_fourier(A0, [A1c], [A1s], period=rng.uniform(0.5, 4.0))


def cases() -> list[tuple[str, list[tuple[PeriodicSystem, int, float, float]]]]:
    """(name, [(system, degree, first rate, second rate), ...])."""
    paper = orbit_system(paper_setup())
    a = floquet(paper).rate
    rng = np.random.default_rng(SEED)
    rand = []
    for k in range(RANDOM_SYSTEMS):
        s = random_system(rng, 2 + k % 3)
        fl = floquet(s)
        r = abs(fl.rate) if math.isfinite(fl.rate) else 0.1
        rand.append((s, 2, 0.5 * r, 0.9 * r))
    return [("paper, degree 12", [(paper, 12, 0.99 * a, 0.95 * a)]),
            ("paper, degree 4", [(paper, 4, 0.99 * a, 0.95 * a)]),
            ("paper, degree 2", [(paper, 2, 0.9 * a, 0.5 * a)]),
            (f"{RANDOM_SYSTEMS} random, degree 2", rand)]


def run(backend: str, items: list) -> tuple[float, float, float, list]:
    """(build + first solve s, re-solve s, verification s, results) over the items."""
    first = again = verify = 0.0
    results = []
    for s, degree, a1, a2 in items:
        t0 = time.perf_counter()
        prob = PeriodicLyapunovProblem(s, degree, backend=backend)
        c1 = prob.solve(a1)
        t1 = time.perf_counter()
        c2 = prob.solve(a2)
        t2 = time.perf_counter()
        first += t1 - t0
        again += t2 - t1
        verify += c1.verify_seconds + c2.verify_seconds
        results.append((c1, c2))
    return first, again, verify, results


def compare(old: list, new: list) -> tuple[float, int]:
    """(largest relative difference of gamma, count of differing verdicts)."""
    worst, flips = 0.0, 0
    for pair_old, pair_new in zip(old, new):
        for o, n in zip(pair_old, pair_new):
            flips += o.certified != n.certified
            if o.gamma is not None and n.gamma is not None:
                worst = max(worst, abs(o.gamma - n.gamma) / max(abs(o.gamma), 1e-12))
    return worst, flips


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=REPEAT)
    args = ap.parse_args()
    print(f"periodic-Lyapunov SDP: build + first solve, re-solve (best of {args.repeat}, seconds); "
          "baseline: the cvxpy route")
    print(f"{'case':<22} {'route':<9} {'build+1st':>10} {'re-solve':>9} {'verify':>7}"
          "   ratios cvxpy/clarabel: b+1st  re-solve   max rel d(gamma)  verdicts differ")
    for name, items in cases():
        best: dict[str, list] = {}
        for _ in range(args.repeat):
            for route in ROUTES:  # interleaved: drift hits both alike
                r = run(route, items)
                if route not in best:
                    best[route] = list(r)
                else:
                    best[route][:3] = [min(x, y) for x, y in zip(best[route][:3], r[:3])]
        for route, (first, again, verify, _) in best.items():
            line = f"{name:<22} {route:<9} {first:>10.3f} {again:>9.3f} {verify:>7.3f}"
            if route == "clarabel":
                o = best["cvxpy"]
                d, flips = compare(o[3], best["clarabel"][3])
                line += f"   {o[0] / first:>26.2f}x {o[1] / again:>8.2f}x   {d:>16.2e}  {flips:>15d}"
            print(line)


if __name__ == "__main__":
    main()
