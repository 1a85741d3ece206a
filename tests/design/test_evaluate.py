"""One candidate: its certificate, and the quantities its limits bound, against hand computations."""

import math

import numpy as np
import pytest

from ebvs_cert.design import Candidate, dead_zone, default_x_max, evaluate
from ebvs_cert.setup import paper_setup


@pytest.fixture(scope="module")
def paper_eval():
    return evaluate(paper_setup(), iss=False)


def test_travel_and_dead_zone_by_hand(paper):
    # K1 and K2 are 40 px wide: columns -19.5 .. 19.5; the patterns span -1200 .. 1200 px
    assert default_x_max(paper) == pytest.approx(0.4 / 1646.0 * (1200 - 19.5), rel=1e-12)
    assert dead_zone(paper) == pytest.approx(2 * 0.05 / (2.205e-3 * 1646.0 / 0.4), rel=1e-12)


def test_paper_orbit_duty_cycle_and_certificate(paper_eval):
    ev = paper_eval
    assert ev.certified and ev.feasible
    assert ev.peak_duty_orbit == pytest.approx(0.148, abs=5e-4)  # the measured 0.148
    assert ev.peak_duty == ev.peak_duty_orbit  # no radius computed: no feedback worst case added
    assert ev.radius is None and math.isinf(ev.radius_rel)
    assert ev.v_peak == pytest.approx(0.18 * 2 * math.pi / 1.5, rel=0.02)


def test_event_rate_against_finite_differences_of_the_ideal_count(paper_eval):
    """Peak rate of K2 (f = k u): (1/C) sum over pixels |f(u + mu(t + h)) - f(u + mu(t))| / h at the
    fastest point of the orbit; for a linear profile that is Nu Nv k (fx / Z) |v| / C exactly."""
    s = paper_setup()
    ev = paper_eval
    k = 2.205e-3
    g = s.camera.fx / s.camera.Z
    h = 1e-6
    u = s.kernel_l.column_u()
    x0 = 0.0
    mu0, mu1 = -g * x0, -g * (x0 + ev.v_peak * h)
    fd = s.kernel_l.nv * np.abs(k * (u + mu1) - k * (u + mu0)).sum() / h / s.camera.C
    assert ev.event_rate_l == pytest.approx(fd, rel=1e-6)
    assert ev.event_rate_q > 0


def test_limits_are_reported_as_violations():
    s = paper_setup().replace(limits={"v_max": 0.5, "a_max": 2.0, "u_max": 0.1, "alpha_min": 0.5})
    ev = evaluate(s, iss=False)
    names = {n for n, _, _ in ev.violations}
    assert names == {"v_max", "a_max", "u_max", "alpha_min"}
    assert not ev.feasible
    bound = dict((n, b) for n, _, b in ev.violations)
    assert bound["u_max"] == 0.1 and bound["alpha_min"] == 0.5


def test_candidate_without_an_orbit_is_an_evaluation_not_a_crash(paper):
    # T = 3 s at 5 ms windows: the slow orbit sticks at its reversals, a window starts at v = 0
    c = Candidate(0.18, 2 * math.pi / 3.0, 1.5, 0.005, 3, "reference")
    ev = evaluate(c.apply(paper), iss=False)
    assert not ev.certified and not ev.feasible
    assert "not certified" in ev.status
    assert ev.to_dict()["feasible"] is False


def test_candidate_round_trips_through_the_setup(paper):
    c = Candidate(0.15, 2 * math.pi / 1.2, 2.0, 0.004, 5, "v_hat")
    assert Candidate.of(c.apply(paper)) == c
