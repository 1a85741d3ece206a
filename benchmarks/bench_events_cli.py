"""Benchmark: EVT 3.0 counting end to end through the CLI, against the evt3 package's decode alone.

As a user would run it: ``ebvs-cert events count FILE --kernel ... --kernel ... --window-us
1000 --json`` in a fresh process, on a synthetic EVT 3.0 file of N events (default 40 M;
random pixels over the 1280 x 720 sensor, 2 M events/s, crossing a 24-bit time wrap) minus
the same command on a 1,000-event file (interpreter start, imports, numba's start-up), against
``evt3.decode_file`` in a fresh process likewise (big minus tiny). Best of ``--runs`` runs
each, the routes interleaved (this machine's speed drifts); the medians are printed too, as
the spread. Both files are written by our
EVT 3.0 writer, chunk by chunk (bounded memory). The CLI's counts must equal numpy's mask +
bincount counts of the generated events (``count_arrays_numpy``), and the evt3 package must
decode every event.

Run: python benchmarks/bench_events_cli.py [--events N] [--runs R]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ebvs_cert.events import EVENT_DTYPE, KernelBox, count_arrays_numpy, write_evt3

WIDTH, HEIGHT = 1280, 720
RATE = 2_000_000          # events per second
CHUNK = 2_000_000         # events generated and written at a time
WINDOW_US = 1000
KERNELS = [KernelBox(400, 200, 200, 200), KernelBox(500, 300, 300, 150)]
WRAP_US = 1 << 24         # the EVT 3.0 timestamp wraps every 2^24 us
TARGET = 4.0              # issue 9: the CLI at least 4x the evt3 decode


def synthetic_chunks(n: int, seed: int = 0) -> Iterator[np.ndarray]:
    """Time-sorted random events, ``CHUNK`` at a time: uniform pixels and polarities, RATE
    events/s, the span centred on a 24-bit wrap when shorter than 2^24 us (else from 0)."""
    rng = np.random.default_rng(seed)
    span = max(n * 1_000_000 // RATE, 1)
    t = max(0, WRAP_US - span // 2)
    for i in range(0, n, CHUNK):
        m = min(CHUNK, n - i)
        dt = m * 1_000_000 // RATE
        ev = np.empty(m, EVENT_DTYPE)
        ev["t"] = np.sort(rng.integers(t, t + max(dt, 1), m))
        ev["x"], ev["y"] = rng.integers(0, WIDTH, m), rng.integers(0, HEIGHT, m)
        ev["p"] = np.where(rng.random(m) < 0.5, 1, -1)
        t += dt
        yield ev


def write_file(path: Path, n: int, seed: int = 0) -> np.ndarray:
    """Write ``n`` synthetic events to ``path``; returns numpy's counts of them (the reference)."""
    ref: np.ndarray | None = None
    t0 = None
    for k, ev in enumerate(synthetic_chunks(n, seed)):
        write_evt3(path, ev, WIDTH, HEIGHT, append=k > 0)
        t0 = int(ev["t"][0]) if t0 is None else t0
        net, _ = count_arrays_numpy(ev, KERNELS, WINDOW_US, t0_us=t0)
        if ref is None or ref.shape[0] < net.shape[0]:
            grown = np.zeros((net.shape[0], len(KERNELS)), np.int64)
            if ref is not None:
                grown[: ref.shape[0]] = ref
            ref = grown
        ref[: net.shape[0]] += net
    assert ref is not None
    return ref


def cli_command(path: Path) -> list[str]:
    exe = Path(sys.executable).with_name("ebvs-cert")
    cmd = [str(exe), "events", "count", str(path)]
    for b in KERNELS:
        cmd += ["--kernel", str(b.x0), str(b.y0), str(b.width), str(b.height)]
    return cmd + ["--window-us", str(WINDOW_US), "--json"]


def evt3_command(path: Path) -> list[str]:
    return [sys.executable, "-c", "import sys, evt3; print(len(evt3.decode_file(sys.argv[1])))", str(path)]


def timed(cmd: list[str]) -> tuple[float, str]:
    t = time.perf_counter()
    out = subprocess.run(cmd, capture_output=True, text=True, check=True)
    return time.perf_counter() - t, out.stdout


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--events", type=int, default=40_000_000, help="events of the big file (default 40 M)")
    ap.add_argument("--runs", type=int, default=3, help="runs of each command; the best counts (default 3)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        big, tiny = Path(tmp) / "big.raw", Path(tmp) / "tiny.raw"
        t = time.perf_counter()
        ref = write_file(big, args.events)
        write_file(tiny, 1000, seed=1)
        print(f"wrote {args.events:,} events ({big.stat().st_size / 1e6:.0f} MB) in {time.perf_counter() - t:.1f} s")
        cmds = {("cli", "big"): cli_command(big), ("cli", "tiny"): cli_command(tiny),
                ("evt3", "big"): evt3_command(big), ("evt3", "tiny"): evt3_command(tiny)}
        runs: dict[tuple[str, str], list[float]] = {k: [] for k in cmds}
        outs: dict[tuple[str, str], str] = {}
        for c in cmds.values():  # warm-up: page cache, numba's on-disk cache
            subprocess.run(c, capture_output=True, check=True)
        for _ in range(args.runs):
            for k, c in cmds.items():
                sec, outs[k] = timed(c)
                runs[k].append(sec)
    best = {k: min(v) for k, v in runs.items()}
    median = {k: float(np.median(v)) for k, v in runs.items()}
    res = json.loads(outs[("cli", "big")])
    net = np.asarray(res["net"], np.int64).reshape(-1, len(KERNELS))
    exact = (res["events"] == args.events and net.shape == ref.shape and bool(np.array_equal(net, ref))
             and int(outs[("evt3", "big")]) == args.events)
    d_cli = best[("cli", "big")] - best[("cli", "tiny")]
    d_evt3 = best[("evt3", "big")] - best[("evt3", "tiny")]
    ratio = d_evt3 / d_cli if d_cli > 0 else float("inf")
    print(f"EVT 3.0, {args.events:,} random events over {WIDTH}x{HEIGHT} at {RATE / 1e6:.0f} M events/s "
          f"(24-bit wrap crossed), {len(KERNELS)} kernels, {WINDOW_US} us windows; best of {args.runs}, "
          "fresh processes")
    print(f"{'route':<44} {'big [s]':>8} {'tiny [s]':>9} {'big-tiny':>9} {'M ev/s':>8} {'ratio':>7}")
    for name, key, d in (("evt3 package: decode only (baseline)", "evt3", d_evt3),
                         ("ebvs-cert events count --json", "cli", d_cli)):
        rate = args.events / d / 1e6 if d > 0 else float("inf")
        print(f"{name:<44} {best[(key, 'big')]:>8.3f} {best[(key, 'tiny')]:>9.3f} {d:>9.3f} {rate:>8.1f} "
              f"{d_evt3 / d if d > 0 else float('inf'):>6.1f}x")
    print("medians: " + "; ".join(f"{key} {median[(key, 'big')]:.3f} - {median[(key, 'tiny')]:.3f} s"
                                  for key in ("evt3", "cli")))
    print(f"counts exact (against numpy on the generated events): {'yes' if exact else 'NO'}; "
          f"CLI / evt3 = {ratio:.1f}x (target >= {TARGET:.0f}x: {'met' if ratio >= TARGET else 'NOT met'})")
    return 0 if exact else 1


if __name__ == "__main__":
    if main():  # run_all.py runs this file too: exit only on failure
        sys.exit(1)
