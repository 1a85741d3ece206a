"""The rate proved for every phase of a cell of the window grid, checked against the exact rate
(the lifted monodromy's spectral radius from the compiled period map) at phases inside the cells,
and the cells that must not be proved (a window's instant at a velocity reversal)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ebvs_cert.certify import phase_cover
from ebvs_cert.certify.cell_bounds import Preconditioner, monodromy_bound
from ebvs_cert.certify.phase_cells import prove_cells
from ebvs_cert.certify.phase_cover import cover_phases
from ebvs_cert.certify.sampled import SampledLoop
from ebvs_cert.exceptions import ConfigError

RNG = np.random.default_rng(7)


@pytest.fixture(scope="module")
def loop():
    from ebvs_cert.setup import paper_setup
    return SampledLoop(paper_setup())


def _exact_rates_inside(loop, cell, count):
    z0 = loop.analyse(cell.lo).z[0]
    out = []
    for ph in np.sort(RNG.uniform(cell.lo, cell.hi, size=count)).tolist() + [cell.hi]:
        orb = loop.analyse(ph, z0=z0)
        z0 = orb.z[0]
        out.append(orb.rate)
    return out


@pytest.mark.parametrize("phase", [0.00414, 0.001, 0.0, 0.004999])
def test_a_proved_cell_holds_at_every_phase_sampled_inside(loop, phase):
    # near the worst phase, a flat stretch, and the tanh switch's steep zone on both sides of 0
    orb = loop.analyse(phase)
    c = prove_cells(loop, [orb], [1e-6])[0]
    assert c.proved, c.status
    assert 0.97 * orb.rate < c.rate <= orb.rate
    assert all(r >= c.rate for r in _exact_rates_inside(loop, c, 6))
    assert math.isfinite(c.kappa) and c.kappa >= 1 and c.tube < 1e-7


def test_near_the_worst_phase_the_proof_is_tight(loop):
    orb = loop.analyse(0.00414)
    c = prove_cells(loop, [orb], [1e-6])[0]
    assert c.rate > 0.999 * orb.rate


def test_a_window_instant_at_the_reversal_is_never_proved(loop):
    # between 2.470 and 2.471 ms a window's instant crosses the orbit's velocity reversal: the
    # linearisation jumps there (the exact rate moves by 0.015/s), so no cell across it is proved
    a, b = loop.analyse(0.00247), loop.analyse(0.002471)
    assert abs(a.rate - b.rate) > 0.01
    c = prove_cells(loop, [a], [1e-6])[0]
    assert not c.proved and "zero velocity" in c.status and math.isnan(c.rate)


def test_a_cell_where_a_branch_is_undecided_is_proved_branch_by_branch(loop):
    # at 2.7674 ms the tube leaves a median's selection undecided: one Jacobian would be the
    # hull of both selections (too wide to prove anything); each selection's is proved instead
    orb = loop.analyse(0.0027674)
    c = prove_cells(loop, [orb], [2e-9])[0]
    assert c.proved and "undecided branch" in c.status and "2 combinations" in c.status
    assert 0.97 * orb.rate < c.rate <= orb.rate
    assert all(r >= c.rate for r in _exact_rates_inside(loop, c, 6))


def test_cells_proved_together_equal_cells_proved_alone(loop):
    orbs = [loop.analyse(0.0033 + i * 1e-6) for i in range(3)]
    together = prove_cells(loop, orbs, [1e-6] * 3)
    for o, t in zip(orbs, together):
        alone = prove_cells(loop, [o], [1e-6], pre=Preconditioner.of(o.A))[0]
        assert t.proved and alone.proved
        assert t.rate == pytest.approx(alone.rate, rel=1e-6)


def test_bad_widths_are_refused_cell_by_cell(loop):
    orb = loop.analyse(0.0033)
    out = prove_cells(loop, [orb, orb], [0.0, 1e-6])
    assert not out[0].proved and "positive" in out[0].status and out[1].proved


def test_the_monodromy_bound_is_above_every_spectral_radius():
    # random matrices with a dominant real eigenvalue: the bound holds for every delta and E sampled
    for _ in range(40):
        n = 4
        Q = RNG.normal(size=(n, n))
        M0 = Q @ np.diag([0.9, 0.3, -0.2, 0.05]) @ np.linalg.inv(Q)
        M1 = RNG.normal(size=(n, n))
        h, R = 1e-3, 1e-4
        got = monodromy_bound(M0, M1, h, R, float(np.linalg.norm(M1, 2)))
        assert not isinstance(got, str)
        b, c = got
        assert b >= 0.9
        for _ in range(20):
            E = RNG.normal(size=(n, n))
            E *= RNG.uniform(0, R) / np.linalg.norm(E, 2)
            M = M0 + RNG.uniform(0, h) * M1 + E
            assert max(abs(np.linalg.eigvals(M))) <= b
            for q in (1, 3, 10):
                assert np.linalg.norm(np.linalg.matrix_power(M, q), 2) <= c * b ** q * (1 + 1e-9)


def test_a_complex_dominant_pair_is_refused():
    M0 = np.array([[0.5, -0.5], [0.5, 0.5]])
    assert isinstance(monodromy_bound(M0, np.zeros((2, 2)), 0.0, 0.0, 0.0), str)


def test_the_cover_isolates_the_reversal_and_proves_the_rest(loop, monkeypatch):
    # the window instant meets the reversal at 2.4707523 ms (located independently to 1e-18 s)
    monkeypatch.setattr(phase_cover, "BATCH", 4)
    grid = [0.00247074, 0.00247075]
    end = 0.00247076
    cov = cover_phases(loop, grid, end, min_width=4e-9)
    # halved while a half is at least min_width wide, and at zero velocity on down to POINT_WIDTH:
    # the phase where the window's instant meets the reversal, isolated to a few ps (one run of cells)
    left = cov.unproved
    assert not cov.complete and left and len(phase_cover._places(left)) == 1
    assert all(c.hi - c.lo < 2 * phase_cover.POINT_WIDTH and "zero velocity" in c.status for c in left)
    assert left[0].lo < 0.0024707523039 < left[-1].hi and isinstance(left[0].lo, float)
    assert cov.unproved_width < 1e-11
    # the proved cells tile the rest of [grid[0], end] without gaps or overlaps
    cells = cov.cells
    assert cells[0].lo == grid[0] and cells[-1].hi == end
    assert all(a.hi == b.lo for a, b in zip(cells, cells[1:]))
    exact = [loop.analyse(p).rate for p in (0.002470745, 0.002470752, 0.002470753, 0.002470759)]
    assert cov.rate <= min(exact) and cov.rate > 0.97 * min(exact)


def test_the_cover_refuses_a_bad_grid(loop):
    with pytest.raises(ConfigError, match="increase"):
        cover_phases(loop, [0.002, 0.001], 0.003)
    with pytest.raises(ConfigError, match="min_width"):
        cover_phases(loop, [0.001], 0.002, min_width=0.0)


def _cell(lo, hi, rate=0.1, why="proved"):
    from ebvs_cert.certify.phase_cells import CellProof
    ok = not math.isnan(rate)
    return CellProof(lo, hi, ok, rate, 30.0 if ok else math.nan, 1e-11, why)


def test_the_claim_leaves_out_only_what_it_says(loop, monkeypatch):
    # a synthetic cover: what the claim may leave out (a zero-velocity cell of 1 ns) and what not
    def fake(cells):
        def cover(lp, grid, end, target=0.0, min_width=1e-9, executor=None, progress=None):
            return phase_cover.PhaseCover(tuple(cells), 0.0, end)
        return cover

    zero = "a window of the cell may start at zero velocity or stick"
    good = [_cell(0.0, 0.002, 0.1005), _cell(0.002, 0.002 + 1e-12, math.nan, zero), _cell(0.002 + 1e-12, 0.005, 0.1009)]
    monkeypatch.setattr(phase_cover, "cover_phases", fake(good))
    cov, ok, rate, covers, status = phase_cover.cover_claim(loop, 0.1006)
    assert ok and rate == 0.1005 and "but 1 cell(s) of 0.001 ns" in status and "zero velocity" in covers
    # a zero-velocity cell wider than the point it isolates, or a run of them: not certified
    wide = [_cell(0.0, 0.002, 0.1005), _cell(0.002, 0.002 + 1e-9, math.nan, zero), _cell(0.002 + 1e-9, 0.005, 0.1009)]
    monkeypatch.setattr(phase_cover, "cover_phases", fake(wide))
    assert not phase_cover.cover_claim(loop, 0.1006)[1]
    run = [_cell(0.002 + i * 1.9e-12, 0.002 + (i + 1) * 1.9e-12, math.nan, zero) for i in range(50)]
    many = [_cell(0.0, 0.002, 0.1005), *run, _cell(run[-1].hi, 0.005, 0.1009)]
    monkeypatch.setattr(phase_cover, "cover_phases", fake(many))
    assert not phase_cover.cover_claim(loop, 0.1006)[1]
    # a run of cells that reach zero velocity only in their tubes (no phase on the orbit's line): not certified
    tube = "a window of the tube may start at zero velocity or stick"
    tubes = [_cell(0.0, 0.002, 0.1005), _cell(0.002, 0.002 + 1e-12, math.nan, tube), _cell(0.002 + 1e-12, 0.005, 0.1009)]
    monkeypatch.setattr(phase_cover, "cover_phases", fake(tubes))
    assert not phase_cover.cover_claim(loop, 0.1006)[1]
    # the line's cell with a tube's neighbour, 2 ps in all: left out, certified
    pair = [_cell(0.0, 0.002, 0.1005), _cell(0.002, 0.002 + 1e-12, math.nan, zero),
            _cell(0.002 + 1e-12, 0.002 + 2e-12, math.nan, tube), _cell(0.002 + 2e-12, 0.005, 0.1009)]
    monkeypatch.setattr(phase_cover, "cover_phases", fake(pair))
    cov, ok, rate, covers, status = phase_cover.cover_claim(loop, 0.1006)
    assert ok and "1 run(s) of at most 8 ps" in covers
    # a cell proved only below the target at the least width: left out of the claim, not certified
    weak = [_cell(0.0, 0.002, 0.1005), _cell(0.002, 0.002 + 1e-9, 0.09), _cell(0.002 + 1e-9, 0.005, 0.1009)]
    monkeypatch.setattr(phase_cover, "cover_phases", fake(weak))
    cov, ok, rate, covers, status = phase_cover.cover_claim(loop, 0.1006)
    assert not ok and rate == 0.1005 and "lower rates, down to 0.09" in covers
    # a cell the proof failed on for another reason
    bad = [_cell(0.0, 0.002, 0.1005), _cell(0.002, 0.002 + 1e-9, math.nan, "the tube's box does not map into "
                                           "itself"), _cell(0.002 + 1e-9, 0.005, 0.1009)]
    monkeypatch.setattr(phase_cover, "cover_phases", fake(bad))
    cov, ok, rate, covers, status = phase_cover.cover_claim(loop, 0.1006)
    assert not ok and "not proved: the tube's box does not map into itself (1)" in covers
    # everything proved
    monkeypatch.setattr(phase_cover, "cover_phases", fake([_cell(0.0, 0.005, 0.1004)]))
    cov, ok, rate, covers, status = phase_cover.cover_claim(loop, 0.1006)
    assert ok and rate == 0.1004 and status == "rate 0.1004/s proved for every phase of the window grid in [0, 5 ms)"


def test_phases_all_carries_the_cover_into_the_certificate(paper, monkeypatch, tmp_path):
    from ebvs_cert.certify import loop_models

    monkeypatch.setenv("EBVS_CERT_CACHE", str(tmp_path))

    seen = {}

    def claim(lp, exact, executor=None, progress=None):
        seen["exact"] = exact
        cov = phase_cover.PhaseCover((_cell(0.0, 0.005, 0.1001),), 0.0, 0.005)
        return cov, True, 0.1001, "every phase of the window grid in [0, 5 ms): 1 cells", \
            "rate 0.1001/s proved for every phase of the window grid in [0, 5 ms)"

    monkeypatch.setattr(phase_cover, "cover_claim", claim)
    monkeypatch.setattr(loop_models, "phase_grid", lambda dt, phases: [0.0, 0.00414])  # two grid phases only
    c = loop_models.certify_sampled_loop(paper, phases="all", iss=False, refine=False)
    assert c.certified and c.certified_rate == 0.1001 and seen["exact"] == c.floquet_rate
    assert c.phase_cover["claimed_rate"] == 0.1001 and c.to_dict()["phase_cover"]["cells"] == 1
    assert c.status.startswith("certified: rate 0.1001/s proved") and "every phase" in c.covers


def test_a_stored_proof_of_every_phase_is_read_back(paper, monkeypatch, tmp_path):
    # --phases all stores its proof; a later certify of the same setup and code reads it back
    from ebvs_cert.certify import loop_models

    monkeypatch.setenv("EBVS_CERT_CACHE", str(tmp_path))
    monkeypatch.delenv("EBVS_CERT_NO_RESULT_CACHE", raising=False)
    monkeypatch.delenv("EBVS_CERT_NO_STORED_PROOFS", raising=False)
    calls = []

    def claim(lp, exact, executor=None, progress=None):
        calls.append(exact)
        cov = phase_cover.PhaseCover((_cell(0.0, 0.005, 0.1001),), 0.0, 0.005)
        return cov, True, 0.1001, "every phase of the window grid in [0, 5 ms): 1 cells", \
            "rate 0.1001/s proved for every phase of the window grid in [0, 5 ms)"

    monkeypatch.setattr(phase_cover, "cover_claim", claim)
    monkeypatch.setattr(loop_models, "phase_grid", lambda dt, phases: [0.0, 0.00414])
    loop = SampledLoop(paper)
    assert phase_cover.stored_cover(loop) is None
    first = loop_models.certify_sampled_loop(paper, phases="all", iss=False, refine=False)
    again = loop_models.certify_sampled_loop(paper, phases="all", iss=False, refine=False)
    assert len(calls) == 1 and first.certified_rate == again.certified_rate == 0.1001  # the second read it back
    plain = loop_models.certify_sampled_loop(paper, phases=2, iss=False, refine=False)
    assert plain.certified and plain.certified_rate == 0.1001 and plain.phase_cover["claimed_rate"] == 0.1001
    assert "stored for this setup and code" in plain.covers
    assert plain.status.startswith(f"certified: rate {plain.certified_rate:.6g}/s proved for every phase")
    again_calls = len(calls)
    monkeypatch.setenv("EBVS_CERT_NO_STORED_PROOFS", "1")  # --phases all computes afresh then
    loop_models.certify_sampled_loop(paper, phases="all", iss=False, refine=False)
    assert len(calls) == again_calls + 1
    monkeypatch.delenv("EBVS_CERT_NO_STORED_PROOFS")
    other = loop_models.certify_sampled_loop(paper.replace(control={"K": 1.4}), phases=2, iss=False, refine=False)
    assert other.phase_cover is None and "--phases all" in other.covers  # another setup: nothing stored
    monkeypatch.setenv("EBVS_CERT_NO_STORED_PROOFS", "1")
    assert loop_models.certify_sampled_loop(paper, phases=2, iss=False, refine=False).phase_cover is None


def test_a_stored_proof_that_does_not_cover_leaves_the_grids_claim(paper, monkeypatch):
    from ebvs_cert.certify import loop_models

    monkeypatch.setattr(loop_models, "stored_cover", lambda lp: {"summary": {"kappa": 1.0}, "ok": False,
                                                                   "rate": 0.05, "covers": "c", "status": "s"})
    monkeypatch.setattr(loop_models, "phase_grid", lambda dt, phases: [0.0, 0.00414])
    c = loop_models.certify_sampled_loop(paper, phases=2, iss=False, refine=False)
    assert c.certified and c.phase_cover is None and c.certified_rate > 0.09


def test_the_halving_ends_on_a_wide_unprovable_stretch(loop, monkeypatch):
    # every cell failing at zero velocity (say, stiction over a range of phases): the halving stops at
    # its budget, and the claim does not leave out a stretch that wide
    from ebvs_cert.certify.phase_cells import CellProof

    def never(lp, orbs, widths, pre=None):
        return [CellProof(o.phase, o.phase + w, False, math.nan, math.nan, math.nan,
                          "a window of the cell may start at zero velocity or stick") for o, w in zip(orbs, widths)]

    monkeypatch.setattr(phase_cover, "prove_cells", never)
    cov = cover_phases(loop, [0.001, 0.001002], 0.001004)
    assert len(cov.cells) <= 2 + 2 * phase_cover.SPLITS_PER_CELL + phase_cover.MIN_SPLITS and not cov.proved
    assert cov.cells[0].lo == 0.001 and cov.cells[-1].hi == 0.001004
