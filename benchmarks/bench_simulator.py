"""Benchmark: closed-loop simulator speed on the paper's setup (30 s, both kernels, events in the loop).

Real-time factor = simulated time / wall time of the loop (``SimulationResult.realtime_factor``),
side by side with the ideal-feedback loop (no camera) and the camera alone on the same motion;
"before loop" is what a call costs besides its loop (the generated controller, the camera's set-up
and, on a setup's first run in a process, the 10 s open-loop calibration of the count constants).
Run: python benchmarks/bench_simulator.py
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
    t0 = time.perf_counter()
    simulate(s, SimConfig(duration=1.0))  # compile (or load) the numba kernels and the controller, calibrate
    first_call = time.perf_counter() - t0
    rows = {}
    for name, cfg in (("events in the loop", SimConfig(duration=DURATION)),
                      ("events, no noise", SimConfig(duration=DURATION, dvs=DvsParams(shot_rate=0.0, leak_rate=0.0))),
                      ("ideal feedback", SimConfig(duration=DURATION, ideal=True))):
        t0 = time.perf_counter()
        r = simulate(s, cfg)
        rows[name] = (r.wall_seconds, r.events_total, r.realtime_factor, time.perf_counter() - t0 - r.wall_seconds)
    ideal_run = simulate(s, SimConfig(duration=DURATION, ideal=True))
    sec = camera_only(s, ideal_run)
    rows["camera alone"] = (sec, 0, DURATION / sec, float("nan"))
    print(f"simulator, {DURATION:.0f} s of the paper's setup, window {s.control.dt * 1e3:.0f} ms, "
          f"kernels 2 x {s.kernel_q.nu}x{s.kernel_q.nv} px; first call of the process (1 s run): {first_call:.2f} s")
    print(f"{'run':<22} {'wall s':>8} {'events':>11} {'real-time factor':>17} {'before loop s':>14}")
    for name, (sec, ev, rtf, fixed) in rows.items():
        print(f"{name:<22} {sec:>8.2f} {ev:>11d} {rtf:>16.1f}x {fixed:>14.2f}")


if __name__ == "__main__":
    main()
