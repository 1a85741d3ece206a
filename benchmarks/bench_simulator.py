"""Benchmark: closed-loop simulator speed on the paper's setup (30 s, both kernels, events in the loop).

Real-time factor = simulated time / wall time, side by side with the ideal-feedback loop
(no camera) and the camera alone on the same motion. Run: python benchmarks/bench_simulator.py
"""

from __future__ import annotations

import time

import numpy as np

from ebvs_cert.setup import paper_setup
from ebvs_cert.sim.closed_loop import SimConfig, simulate
from ebvs_cert.sim.dvs import DvsCamera, DvsParams

DURATION = 30.0


def camera_only(s, res) -> float:
    cam = DvsCamera(s, DvsParams(), store_events=False)
    cam.start(0.0)
    dt = s.control.dt
    t0 = time.perf_counter()
    for k in range(len(res.t) - 1):
        ts = res.t[k] + np.linspace(0, dt, 21)
        cam.advance(ts, np.interp(ts, res.t, res.x))
    return time.perf_counter() - t0


def main() -> None:
    s = paper_setup()
    simulate(s, SimConfig(duration=1.0))  # compile the numba kernels and the controller first
    rows = {}
    for name, cfg in (("events in the loop", SimConfig(duration=DURATION)),
                      ("events, no noise", SimConfig(duration=DURATION, dvs=DvsParams(shot_rate=0.0, leak_rate=0.0))),
                      ("ideal feedback", SimConfig(duration=DURATION, ideal=True))):
        r = simulate(s, cfg)
        rows[name] = (r.wall_seconds, r.events_total)
    ideal_run = simulate(s, SimConfig(duration=DURATION, ideal=True))
    rows["camera alone"] = (camera_only(s, ideal_run), 0)
    print(f"simulator, {DURATION:.0f} s of the paper's setup, window {s.control.dt * 1e3:.0f} ms, "
          f"kernels 2 x {s.kernel_q.nu}x{s.kernel_q.nv} px")
    print(f"{'run':<22} {'wall s':>8} {'events':>11} {'real-time factor':>17}")
    for name, (sec, ev) in rows.items():
        print(f"{name:<22} {sec:>8.2f} {ev:>11d} {DURATION / sec:>16.1f}x")


if __name__ == "__main__":
    main()
