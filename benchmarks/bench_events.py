"""Benchmark: decoding and kernel counting of EVT 3.0, ours against the evt3 package and numpy.

Two streams made from the real EVT 3.0 sample (../shared/data, Gen4.1 sensor, 219,596 events
in 8.8 ms), tiled in time to REPEAT copies:

* "camera words": the recording's own words (the sensor's encoding, vector events and all),
  each copy's EVT_TIME_HIGH moved on by whole 4096 us periods;
* "writer words": the events decoded and re-encoded by our EVT 3.0 writer (no vectors).

Rows, side by side (best of ROUNDS, the routes interleaved round by round, because this
machine's speed drifts by up to 2x over seconds):

* evt3 package: decode only (the reference decoder);
* ours, fused: decode + two-kernel window counting in one compiled pass (no event arrays),
  on two threads (the default where there are two cores) and on one;
* ours, decode to arrays, then compiled counting;
* counting from decoded arrays: our compiled counter against numpy mask + bincount;
* peak resident memory of the fused pass on files of two lengths (must stay flat).

Run: python benchmarks/bench_events.py
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ebvs_cert.events import (
    EVENT_DTYPE,
    KernelBox,
    count_arrays,
    count_arrays_numpy,
    count_file,
    kernel_lut,
    open_events,
    write_evt3,
)

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "evt3_sample.raw"
REPEAT = 100
KERNELS = [KernelBox(600, 300, 40, 40), KernelBox(600, 500, 40, 40)]
WINDOW = 1000


def make_stream(path: Path, repeat: int) -> int:
    import evt3

    ref = evt3.decode_file(str(DATA))
    span = int(ref.t[-1] - ref.t[0]) + 1
    n = len(ref)
    ev = np.empty(n * repeat, EVENT_DTYPE)
    base = np.empty(n, EVENT_DTYPE)
    base["t"], base["x"], base["y"] = ref.t - ref.t[0], ref.x, ref.y
    base["p"] = np.where(ref.p > 0, 1, -1)
    base = base[np.lexsort((base["x"], base["y"], base["t"]))]
    for k in range(repeat):
        blk = base.copy()
        blk["t"] += k * span
        ev[k * n:(k + 1) * n] = blk
    write_evt3(path, ev)
    return len(ev)


ROUNDS = 7


def camera_stream(path: Path, repeat: int) -> int:
    """The sample's own EVT 3.0 words, tiled: copy k has its EVT_TIME_HIGH values moved on by
    k * dh periods of 4096 us (dh periods cover the sample)."""
    import evt3

    raw = DATA.read_bytes()
    pos = 0
    while raw[pos:pos + 1] == b"%":
        pos = raw.index(b"\n", pos) + 1
    words = np.frombuffer(raw[pos: pos + (len(raw) - pos) // 2 * 2], "<u2")
    ref = evt3.decode_file(str(DATA))
    dh = int(ref.t[-1] - ref.t[0]) // 4096 + 2
    th = (words >> 12) == 0x8
    out = np.empty((repeat, len(words)), np.uint16)
    for k in range(repeat):
        w = words.copy()
        w[th] = 0x8000 | ((w[th] & 0xFFF) + k * dh) & 0xFFF
        out[k] = w
    path.write_bytes(raw[:pos] + out.tobytes())
    return len(ref) * repeat


def interleaved_best(fns: dict, rounds: int = ROUNDS) -> dict:
    best = {k: float("inf") for k in fns}
    for _ in range(rounds):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            best[k] = min(best[k], time.perf_counter() - t0)
    return best


def peak_rss_of(path: Path) -> float:
    """Peak resident memory of a fresh process counting ``path`` (VmHWM resets at exec,
    unlike ru_maxrss, which keeps the parent's peak from before the fork)."""
    code = ("import resource, sys; from ebvs_cert.events import KernelBox, count_file; "
            f"count_file(sys.argv[1], [KernelBox(600, 300, 40, 40), KernelBox(600, 500, 40, 40)], {WINDOW}); "
            "print([l for l in open('/proc/self/status') if l.startswith('VmHWM')][0].split()[1])")
    out = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True, check=True)
    return int(out.stdout.strip()) / 1024.0


def main() -> None:
    import evt3

    with tempfile.TemporaryDirectory() as tmp:
        big = Path(tmp) / "big.raw"
        small = Path(tmp) / "small.raw"
        cam = Path(tmp) / "camera.raw"
        n = make_stream(big, REPEAT)
        n_cam = camera_stream(cam, REPEAT)
        make_stream(small, REPEAT // 10)
        count_file(small, KERNELS, WINDOW)  # warm the compiled code
        count_file(small, KERNELS, WINDOW, threads=1)
        streams = []
        for label, path, n_ev in (("camera words", cam, n_cam), ("writer words", big, n)):
            t = interleaved_best({
                "evt3": lambda p=path: evt3.decode_file(str(p)),
                "fused2": lambda p=path: count_file(p, KERNELS, WINDOW, threads=2),
                "fused1": lambda p=path: count_file(p, KERNELS, WINDOW, threads=1),
            })
            assert count_file(path, KERNELS, WINDOW).events == n_ev == len(evt3.decode_file(str(path)))
            streams.append((label, path, n_ev, t))
        t_two = min(interleaved_best({"c": lambda: count_file(big, KERNELS, WINDOW, method="compiled")}, 3).values())
        ev = np.concatenate(list(open_events(big)))
        lut = kernel_lut(KERNELS, 1280, 720)
        count_arrays(ev["t"][:1000], ev["x"][:1000], ev["y"][:1000], ev["p"][:1000], lut, WINDOW)
        ta = interleaved_best({"np": lambda: count_arrays_numpy(ev, KERNELS, WINDOW),
                               "c": lambda: count_arrays(ev["t"], ev["x"], ev["y"], ev["p"], lut, WINDOW)})
        rss_small, rss_big = peak_rss_of(small), peak_rss_of(big)
        size_mb = big.stat().st_size / 1e6
    print(f"EVT 3.0 streams: the real sample tiled {REPEAT}x, 2 kernels, {WINDOW} us windows, "
          f"best of {ROUNDS} interleaved rounds")
    print(f"{'stream':<13} {'route':<46} {'seconds':>8} {'M events/s':>11} {'ratio':>8}")
    for label, _, n_ev, t in streams:
        rows = [("evt3 package: decode only (baseline)", t["evt3"]),
                ("ours: fused decode + count, 2 threads", t["fused2"]),
                ("ours: fused decode + count, 1 thread", t["fused1"])]
        for name, sec in rows:
            print(f"{label:<13} {name:<46} {sec:>8.3f} {n_ev / sec / 1e6:>11.1f} {t['evt3'] / sec:>7.1f}x")
    t_evt3 = streams[1][3]["evt3"]
    print(f"{'writer words':<13} {'ours: decode to arrays + compiled count':<46} {t_two:>8.3f} {n / t_two / 1e6:>11.1f} "
          f"{t_evt3 / t_two:>7.1f}x")
    for name, sec in (("numpy mask + bincount from arrays (baseline)", ta["np"]),
                      ("ours: compiled count from arrays", ta["c"])):
        print(f"{'writer words':<13} {name:<46} {sec:>8.3f} {n / sec / 1e6:>11.1f} {ta['np'] / sec:>7.1f}x")
    print(f"peak RSS of the fused pass: {rss_small:.0f} MB for a {REPEAT // 10}x file, "
          f"{rss_big:.0f} MB for the {REPEAT}x file ({size_mb:.0f} MB)")


if __name__ == "__main__":
    main()
