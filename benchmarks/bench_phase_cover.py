"""Benchmark: every phase of the window grid proved, end to end (``ebvs-cert certify --phases all``).

One fresh process, as a user runs it (imports, the whole-microsecond scan and the cover of every
phase between, on worker processes, both cores). Baseline beside it: ``certify --phases us``,
which certifies only the whole-microsecond phases. The table gives the wall times and what the
cover proved (cells, the width it leaves out, the rate claimed for every phase covered).

Run: python benchmarks/bench_phase_cover.py
"""

from __future__ import annotations

import json
import subprocess
import time

from bench_cli import _cli  # the same command the other end-to-end benchmarks run


def _run(args: list[str]) -> tuple[float, dict]:
    t0 = time.perf_counter()
    p = subprocess.run([*_cli(), *args], capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if p.returncode not in (0, 1):
        raise SystemExit(f"{' '.join(args)} failed ({p.returncode}): {p.stderr.strip()[-300:]}")
    return wall, json.loads(p.stdout)


def main() -> None:
    base, d0 = _run(["certify", "--phases", "us", "--json"])
    wall, d = _run(["certify", "--phases", "all", "--json"])
    c = d.get("phase_cover") or {}
    print("every phase of the window grid, end to end, once each (2-core machine)")
    print(f"{'command':<44} {'wall s':>8} {'x baseline':>11}  note")
    print(f"{'ebvs-cert certify --phases us --json':<44} {base:>8.1f} {1.0:>10.1f}x  "
          f"{len(d0['cases'])} phases, rate {d0['certified_rate']:.5g} of exact {d0['floquet_rate']:.5g}/s (baseline)")
    left = c.get("unproved", [])
    print(f"{'ebvs-cert certify --phases all --json':<44} {wall:>8.1f} {wall / base:>10.1f}x  "
          f"{c.get('proved_cells')} of {c.get('cells')} cells proved, rate {c.get('claimed_rate', float('nan')):.5g}/s "
          f"for every phase covered; {len(left)} cells of {1e9 * sum(u['hi'] - u['lo'] for u in left):.3g} ns left "
          f"out; certified {d['certified']}; cover {d['seconds'].get('cover', float('nan')):.0f} s in-process")
    reasons: dict[str, int] = {}
    for u in left:
        key = u["why"].split(" (")[0]
        reasons[key] = reasons.get(key, 0) + 1
    for key, count in sorted(reasons.items(), key=lambda kv: -kv[1]):
        print(f"  left out: {count:4d} cells: {key}")


if __name__ == "__main__":
    main()
