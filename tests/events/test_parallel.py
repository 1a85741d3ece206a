"""The two-thread EVT 3.0 pass: the cut adapts, results do not depend on threads or chunking."""

import numpy as np
import pytest

from ebvs_cert.events import EVENT_DTYPE, KernelBox, RawReader, kernel_lut, write_evt3
from ebvs_cert.events.parallel import run_fused_evt3

KERNELS = [KernelBox(0, 0, 30, 64), KernelBox(20, 10, 44, 30)]


@pytest.fixture
def recording(tmp_path):
    rng = np.random.default_rng(5)
    n = 60_000
    ev = np.zeros(n, EVENT_DTYPE)
    ev["t"] = np.sort(rng.integers(0, 400_000, n)) + 16_600_000  # crosses the 24-bit wrap
    ev["x"], ev["y"] = rng.integers(0, 64, n), rng.integers(0, 64, n)
    ev["p"] = np.where(rng.random(n) < 0.5, 1, -1)
    f = tmp_path / "p.raw"
    write_evt3(f, ev, 64, 64)
    return f, n


@pytest.mark.parametrize("chunk", [1024, 5000, 65536])
@pytest.mark.parametrize("t0_us", [None, 16_700_000])
def test_two_threads_equal_one(recording, chunk, t0_us):
    f, n = recording
    lut = kernel_lut(KERNELS, 64, 64)
    one = run_fused_evt3(RawReader(f, chunk_bytes=chunk), lut, 250, t0_us, 2, threads=1)
    r2 = RawReader(f, chunk_bytes=chunk)
    two = run_fused_evt3(r2, lut, 250, t0_us, 2, threads=2)
    np.testing.assert_array_equal(one.counts, two.counts)
    assert one[1:] == two[1:] and one.events == n and r2.stats.events == n
    assert r2.stats.warnings() == ()
