"""Benchmark: window-to-command latency of the runtime replaying 10 M events/s in real time.

The stream: the real EVT 3.0 sample's events (25 M events/s) stretched in time by 2.5 to
10 M events/s and tiled to 2 s, written as EVT 3.0; replayed paced to its own time through
the full loop (decode, counting, median, generated C controller, saturation, actuator).
Latency: from reading the bytes that complete a window to handing its command to the
actuator. The paced replay sleeps, then spins the last RuntimeConfig.spin_us before each
read (default 500 us); the row "sleep only" shows what a core woken from sleep costs.
Side by side: the same replay as fast as possible. Run: python benchmarks/bench_runtime.py
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from ebvs_cert.events import EVENT_DTYPE, open_events, write_evt3
from ebvs_cert.runtime.actuators import NullActuator
from ebvs_cert.runtime.loop import RuntimeConfig, run
from ebvs_cert.setup import paper_setup

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "evt3_sample.raw"
RATE = 10e6
DURATION = 2.0
READ = 1 << 12  # bytes per read: a latency reference like a USB transfer
REPEAT = 5


def make(path: Path) -> int:
    import evt3

    ref = evt3.decode_file(str(DATA))
    t = (ref.t - ref.t[0]).astype(np.float64) * (len(ref) / ((ref.t[-1] - ref.t[0]) * 1e-6) / RATE)
    span = float(t[-1]) + 1.0
    reps = int(DURATION * 1e6 / span) + 1
    ev = np.empty(len(ref) * reps, EVENT_DTYPE)
    for k in range(reps):
        s = slice(k * len(ref), (k + 1) * len(ref))
        ev["t"][s] = np.round(t + k * span).astype(np.int64)
        ev["x"][s], ev["y"][s], ev["p"][s] = ref.x, ref.y, np.where(ref.p > 0, 1, -1)
    ev = ev[np.argsort(ev["t"], kind="stable")]
    write_evt3(path, ev)
    return len(ev)


def main() -> None:
    setup = paper_setup()
    with tempfile.TemporaryDirectory() as tmp:
        f = Path(tmp) / "s.raw"
        n = make(f)
        rows = {}
        for name, cfg in (("real-time replay", RuntimeConfig(realtime=True)),
                          ("real-time, sleep only", RuntimeConfig(realtime=True, spin_us=0)),
                          ("as fast as possible", RuntimeConfig())):
            runs = []
            for _ in range(REPEAT):
                s = run(open_events(f, chunk_bytes=READ), NullActuator(), setup, cfg)
                runs.append((s.to_dict(), n / s.wall_seconds))
            rows[name] = runs
    print(f"runtime on {n:,} events at {RATE / 1e6:.0f} M events/s for {DURATION:.0f} s, "
          f"{setup.control.dt * 1e3:.0f} ms windows, {READ // 1024} KiB reads, {REPEAT} runs each "
          "(median over runs, worst run in brackets)")
    print(f"{'replay':<22} {'windows':>8} {'p50 us':>8} {'p99 us':>16} {'max us':>8} {'M events/s':>11}")
    for name, runs in rows.items():
        p50 = np.median([d["latency_us_p50"] for d, _ in runs])
        p99 = [d["latency_us_p99"] for d, _ in runs]
        mx = np.median([d["latency_us_max"] for d, _ in runs])
        rate = np.median([r for _, r in runs])
        print(f"{name:<22} {runs[0][0]['windows']:>8d} {p50:>8.1f} {np.median(p99):>8.1f} ({max(p99):>5.0f}) "
              f"{mx:>8.1f} {rate / 1e6:>11.1f}")


if __name__ == "__main__":
    main()
