"""The phases of the window grid: the microsecond grid, blocks in worker processes against one
continuation, and the certificate over every whole-microsecond phase."""

from __future__ import annotations

import math

import pytest

from ebvs_cert.certify import loop_models, phase_scan
from ebvs_cert.certify.loop_models import certify_sampled_loop
from ebvs_cert.certify.sampled import SampledLoop
from ebvs_cert.exceptions import ConfigError

#: Cold-started blocks and one continuation find the same orbit to Newton's tolerance.
RATE_RTOL = 1e-8


def test_the_microsecond_grid():
    g = phase_scan.phase_grid(0.005, "us")
    assert len(g) == 5000 and g[0] == 0.0 and g[1234] == 1234 * 1e-6 and g[-1] < 0.005
    assert g == sorted(set(g))
    assert phase_scan.phase_grid(0.005, 3) == [0.0, 0.005 / 3, 0.01 / 3]
    for bad in (0, -2, "x", True, 2.5):
        with pytest.raises(ConfigError, match="positive integer, 'us' or 'all'"):
            phase_scan.phase_grid(0.005, bad)
    with pytest.raises(ConfigError, match="whole microseconds"):
        phase_scan.phase_grid(0.0050005, "us")


def test_blocks_in_processes_equal_one_continuation(paper, monkeypatch):
    loop = SampledLoop(paper)
    grid = [i * 2e-4 for i in range(7)]
    serial, f1 = phase_scan.scan_phases(loop, grid)
    monkeypatch.setattr(phase_scan, "BLOCK_PHASES", 3)  # three blocks, each from a cold start
    parted, f2 = phase_scan.scan_phases(loop, grid, executor="processes:2")
    assert f1 is None and f2 is None and list(serial) == list(parted) == grid
    for ph in grid:
        a, b = serial[ph], parted[ph]
        assert b.rate == pytest.approx(a.rate, rel=RATE_RTOL)
        assert b.case["certified"] and a.case["certified"]
        assert b.case["certified_rate"] == pytest.approx(a.case["certified_rate"], rel=1e-6)
    kept = [ph for ph in grid if parted[ph].orbit is not None]
    assert 0.0 in kept and min(grid, key=lambda p: parted[p].rate) in kept and len(kept) <= 4
    assert all(parted[ph].cert is not None for ph in kept)


def test_every_microsecond_phase_certified(paper, monkeypatch):
    """The 'us' mode end to end on a coarse quantum (1 ms: five phases of the 5 ms window)."""
    monkeypatch.setattr(phase_scan, "PHASE_QUANTUM", 1e-3)
    monkeypatch.setattr(loop_models, "PHASE_QUANTUM", 1e-3)
    c = certify_sampled_loop(paper, phases="us", iss=False)
    grid = [c_["phase"] for c_ in c.cases]
    assert {0.0, 0.001, 0.002, 0.003, 0.004} <= set(round(p, 12) for p in grid) and len(grid) in (5, 6)
    assert c.certified and c.certified_rate <= c.floquet_rate and c.certified_rate >= 0.97 * c.floquet_rate
    assert c.floquet_rate == min(x["rate"] for x in c.cases)
    assert "every whole-microsecond phase" in c.covers and "(5" in c.covers
    assert c.running_phase["phase"] == 0.0 and math.isfinite(c.between["kappa"])


def test_grid_counts_of_numpy_ints_and_a_near_whole_window():
    import numpy as np

    assert phase_scan.phase_grid(0.005, np.int64(4)) == phase_scan.phase_grid(0.005, 4)
    with pytest.raises(ConfigError, match="whole microseconds"):
        phase_scan.phase_grid(0.0050000049, "us")  # 5000.0049 us: not whole
    assert len(phase_scan.phase_grid(0.005 + 1e-18, "us")) == 5000  # dt's decimal rounding only


def test_a_failing_phase_is_not_certified_and_says_which(paper, monkeypatch):
    real = phase_scan.SampledLoop.analyse

    def analyse(self, phase, z0=None):
        if phase >= 0.0024:
            raise phase_scan.CertificationError(f"no orbit at {phase}")
        return real(self, phase, z0=z0)

    monkeypatch.setattr(phase_scan.SampledLoop, "analyse", analyse)
    c = certify_sampled_loop(paper, phases=8, iss=False)
    assert not c.certified and c.certified_rate is None and "no orbit at 0.0025" in c.status
    assert "0.000, 0.625, 1.250, 1.875" in c.covers


@pytest.mark.slow
def test_every_whole_microsecond_phase_of_the_paper_loop(paper):
    """The README's claim, at the real quantum: all 5000 phases of the 5 ms window (and the refined
    worst) certified, at >= 0.97 of the worst exact rate and never above any phase's own."""
    c = certify_sampled_loop(paper, phases="us", iss=False, executor="processes:2")
    phases = {round(x["phase"] * 1e6, 6) for x in c.cases}
    assert set(range(5000)) <= phases and len(c.cases) <= 5001
    assert c.certified and all(x["certified"] for x in c.cases)
    assert all(x["certified_rate"] <= x["rate"] for x in c.cases)
    assert 0.97 * c.floquet_rate <= c.certified_rate <= c.floquet_rate == min(x["rate"] for x in c.cases)
