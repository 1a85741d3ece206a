"""Benchmark: building, compiling and solving the periodic-Lyapunov SDP (PeriodicLyapunovProblem).

Cases: the paper's orbit at degree 4 and 2, and random 2-4 state systems at degree 2 (drawn as the
soundness test draws them). Per case: build + first solve (construction, cvxpy compilation, clarabel,
verification) and one re-solve at another rate (the compiled DPP problem reused).

    python benchmarks/bench_sdp.py                 # the current code
    python benchmarks/bench_sdp.py --old DIR       # against copies of trigsdp.py, certificate.py and
                                                   # lyapunov.py in DIR, interleaved in this process,
                                                   # with the results compared (gamma, verdict)

Times are the best of ``--repeat`` runs (the machine's speed drifts); ratios are old / new.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import types
from pathlib import Path

import cvxpy as cp
import numpy as np

from ebvs_cert.certify import lyapunov
from ebvs_cert.certify.ltv import PeriodicSystem, floquet
from ebvs_cert.certify.orbit import orbit_system
from ebvs_cert.setup import paper_setup

RANDOM_SYSTEMS = 12
SEED = 2026
REPEAT = 3
OLD_MODULES = ("trigsdp", "certificate", "lyapunov")


def load_old(folder: Path) -> types.ModuleType:
    """The old lyapunov module from copies in ``folder``, importing the old trigsdp / certificate."""
    for name in OLD_MODULES:
        path = folder / f"{name}.py"
        src = path.read_text()
        for other in OLD_MODULES:
            src = src.replace(f"from .{other} import", f"from ._old_{other} import")
        full = f"ebvs_cert.certify._old_{name}"
        mod = types.ModuleType(full)
        mod.__file__, mod.__package__ = str(path), "ebvs_cert.certify"
        sys.modules[full] = mod
        exec(compile(src, str(path), "exec"), mod.__dict__)
    return sys.modules["ebvs_cert.certify._old_lyapunov"]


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


def run(mod: types.ModuleType, items: list) -> tuple[float, float, float, float, list]:
    """(build + compile s, build + first solve s, re-solve s, verification s, results) over the items.

    The compilation is cvxpy's ``get_problem_data`` (which the first solve then reuses from its cache).
    """
    compiled = first = again = verify = 0.0
    results = []
    for s, degree, a1, a2 in items:
        t0 = time.perf_counter()
        prob = mod.PeriodicLyapunovProblem(s, degree)
        prob.alpha.value = a1
        prob.problem.get_problem_data(cp.CLARABEL)
        tc = time.perf_counter()
        c1 = prob.solve(a1)
        t1 = time.perf_counter()
        c2 = prob.solve(a2)
        t2 = time.perf_counter()
        compiled += tc - t0
        first += t1 - t0
        again += t2 - t1
        verify += c1.verify_seconds + c2.verify_seconds
        results.append((c1, c2))
    return compiled, first, again, verify, results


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
    ap.add_argument("--old", type=Path, help="folder with the old trigsdp.py, certificate.py, lyapunov.py")
    ap.add_argument("--repeat", type=int, default=REPEAT)
    args = ap.parse_args()
    versions = {"new": lyapunov}
    if args.old is not None:
        versions = {"old": load_old(args.old), "new": lyapunov}
    print(f"periodic-Lyapunov SDP: build + first solve, re-solve (best of {args.repeat}, seconds)")
    head = f"{'case':<22} {'code':<5} {'build+compile':>13} {'build+1st':>10} {'re-solve':>9} {'verify':>7}"
    print(head + ("   ratios old/new: b+compile  b+1st  re-solve   max rel d(gamma)  verdicts differ"
                  if len(versions) > 1 else ""))
    for name, items in cases():
        best: dict[str, list] = {}
        for _ in range(args.repeat):
            for key, mod in versions.items():  # interleaved: drift hits both alike
                r = run(mod, items)
                if key not in best:
                    best[key] = list(r)
                else:
                    best[key][:4] = [min(x, y) for x, y in zip(best[key][:4], r[:4])]
        for key, (compiled, first, again, verify, _) in best.items():
            line = f"{name:<22} {key:<5} {compiled:>13.3f} {first:>10.3f} {again:>9.3f} {verify:>7.3f}"
            if key == "new" and "old" in best:
                o = best["old"]
                d, flips = compare(o[4], best["new"][4])
                line += (f"   {o[0] / compiled:>21.2f}x {o[1] / first:>5.2f}x {o[2] / again:>5.2f}x"
                         f"   {d:>16.2e}  {flips:>15d}")
            print(line)


if __name__ == "__main__":
    main()
