"""Compile the event kernels once per test run, in a background process the pytest controller
starts (tests/conftest.py): numba caches them on disk, so the xdist workers load them instead
of each compiling the same kernels at the same time on a fresh machine. Its time counts in
the suite's; it changes no test."""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

from ebvs_cert.events import KernelBox, count_file, open_events

HEADER = b"% evt 3.0\n% format EVT3;height=720;width=1280\n% end\n"


def main() -> None:
    rng = np.random.default_rng(0)
    words = []
    t = 0
    for _ in range(20_000):
        kind = rng.integers(0, 4)
        if kind == 0:
            words.append(0x0000 | int(rng.integers(0, 720)))
        elif kind == 1:
            words.append(0x2000 | int(rng.integers(0, 2)) << 11 | int(rng.integers(0, 1280)))
        elif kind == 2:
            t = (t + int(rng.integers(0, 40))) & 0xFFF
            words.append(0x6000 | t)
        else:
            words.append(0x8000 | int(rng.integers(0, 4096)))
    with tempfile.TemporaryDirectory() as tmp:
        f = Path(tmp) / "w.raw"
        f.write_bytes(HEADER + np.asarray(words, "<u2").tobytes())
        kernels = [KernelBox(600, 300, 40, 40), KernelBox(620, 310, 60, 30), KernelBox(0, 0, 1280, 720)]
        for nk in (1, 2, 3):
            for threads, chunk in ((1, 1024), (2, 1024), (1, 1 << 20)):
                count_file(f, kernels[:nk], 300, threads=threads, chunk_bytes=chunk)
        reader = open_events(f)
        for _ in reader:
            pass
    data = Path(__file__).resolve().parents[2] / "shared" / "data"
    for name in ("evt3_sample.raw", "evt2_sample.raw"):
        if (data / name).exists():
            count_file(data / name, [KernelBox(300, 150, 300, 300)], 500)
            for _ in open_events(data / name):
                pass


if __name__ == "__main__":
    sys.exit(main())
