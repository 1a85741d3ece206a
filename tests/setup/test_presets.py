"""The paper's preset."""

import pytest

from ebvs_cert.setup import PAPER_ASSUMPTIONS


def test_preset_is_paper_setup(paper):
    assert paper.plant.p1_fwd == 2.530 and paper.plant.p2_bwd == 37.497
    assert paper.orbit.a == 0.18 and paper.orbit.period == pytest.approx(1.5)
    assert paper.control.K == 1.5
    assert paper.delta == pytest.approx(0.0486)


def test_assumptions_name_preset_fields():
    assert "camera.fx" in PAPER_ASSUMPTIONS and all(isinstance(v, str) for v in PAPER_ASSUMPTIONS.values())
