"""Common P(t) over a parameter box; region of attraction, certified and sampled."""

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
import scipy.integrate

from ebvs_cert.certify.ltv import floquet
from ebvs_cert.certify.orbit import orbit_system
from ebvs_cert.certify.robust import (
    box_certificate,
    certified_region_of_attraction,
    sampled_region_of_attraction,
)
from ebvs_cert.exceptions import CertificationError


@pytest.fixture(scope="module")
def box(paper):
    return box_certificate(paper, K_range=(1.2, 1.8))


def test_box_certified_below_slowest_vertex(box):
    assert box.certified
    assert len(box.vertex_rates) == 4
    assert box.certificate.rate < min(box.vertex_rates)
    assert box.certificate.rate >= 0.9 * min(box.vertex_rates)


def test_box_certificate_covers_switching_parameters(paper, box):
    """Independent route: p1 and delta switching at random inside the box (time-varying,
    not periodic) still makes V = x^T P(t) x decay at the certified rate."""
    cert = box.certificate
    a2 = paper.orbit.a ** 2
    corners = [orbit_system(paper, p1=p, delta=k * a2, fast=True)
               for p in box.p1_range for k in box.K_range]
    rng = np.random.default_rng(3)
    switch_times = np.sort(rng.uniform(0, 8, 60))
    choice = rng.integers(0, 4, len(switch_times) + 1)
    lam = rng.uniform(size=(len(switch_times) + 1, 4))
    lam /= lam.sum(1, keepdims=True)

    def A_piece(mid, t):
        """A(t) of the piece holding the time mid (the piece's constants held to its end)."""
        i = np.searchsorted(switch_times, mid)
        if i % 2:  # alternate between a vertex and a random convex combination
            return corners[choice[i]].A(t)
        return sum(w * c.A(t) for w, c in zip(lam[i], corners))

    ts = np.linspace(0, 8, 801)
    edges = np.concatenate([[0.0], switch_times, [8.0]])
    for x0 in ([0.05, 0.0], [0.0, 0.1], [-0.03, 0.07]):
        # piece by piece between the switching times, where A(t) is smooth
        y, xs = np.asarray(x0, float), []
        for lo, hi in zip(edges[:-1], edges[1:]):
            inside = ts[(ts >= lo) & (ts < hi)]
            mid = 0.5 * (lo + hi)
            sol = scipy.integrate.solve_ivp(lambda t, x, m=mid: A_piece(m, t) @ x, (lo, hi), y,
                                            t_eval=np.concatenate([inside, [hi]]), rtol=1e-10, atol=1e-12)
            xs.append(sol.y[:, :-1].T)
            y = sol.y[:, -1]
        X = np.concatenate(xs + [y[None, :]])  # the last sample, t = 8, is the last piece's end
        assert X.shape == (len(ts), 2)
        V = np.einsum("ti,tij,tj->t", X, cert.P_of_t(ts), X)
        assert np.all(V * np.exp(2 * cert.rate * ts) <= V[0] * (1 + 1e-6))


def test_box_invalid():
    from ebvs_cert.setup import paper_setup

    with pytest.raises(CertificationError, match="invalid box"):
        box_certificate(paper_setup(), p1_range=(3.0, 2.0))


def test_region_of_attraction_certified_inside_sampled(paper):
    roa = certified_region_of_attraction(paper)
    assert roa.ball_radius > 0
    with ThreadPoolExecutor(2) as ex:  # any concurrent.futures.Executor
        sr = sampled_region_of_attraction(paper, n_angles=6, radii=np.geomspace(0.01, 1.0, 6),
                                          periods=40, executor=ex, progress=False)
    assert sr.radius_min >= roa.ball_radius
    assert sr.converged[:, 0].all()


def test_region_of_attraction_needs_stable_orbit(paper):
    import dataclasses

    bad = dataclasses.replace(paper, control=dataclasses.replace(paper.control, K=400.0))
    assert not floquet(orbit_system(bad)).stable
    with pytest.raises(CertificationError, match="not locally stable"):
        certified_region_of_attraction(bad)


def test_box_P_in_seconds_and_round_trip(box):
    from ebvs_cert.certify.robust import BoxCertificate

    ts = np.linspace(0.0, 2.0, 7)
    assert np.array_equal(box.P(ts), box.certificate.P_of_t(ts))
    back = BoxCertificate.from_dict(box.to_dict())
    assert back == box
    assert np.array_equal(back.P(ts), box.P(ts))


def test_region_of_attraction_round_trip(paper):
    from ebvs_cert.certify.robust import RegionOfAttraction, SampledRegion

    roa = certified_region_of_attraction(paper, fractions=(0.5,))
    assert RegionOfAttraction.from_dict(roa.to_dict()) == roa
    sr = SampledRegion(np.array([0.0, 1.0]), np.array([0.1, 0.2]), np.array([[True, False], [True, True]]),
                       0.1, 0.5)
    assert SampledRegion.from_dict(sr.to_dict()) == sr
