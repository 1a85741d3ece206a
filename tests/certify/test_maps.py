import numpy as np
import pytest

from ebvs_cert.certify.ltv import floquet
from ebvs_cert.certify.maps import plot_stability_map, stability_map
from ebvs_cert.certify.orbit import orbit_system


@pytest.fixture(scope="module")
def smap(paper):
    return stability_map(paper, n=6, sdp_n=2, delta=(0.01, 2.0))


def test_map_values_against_direct_floquet(paper, smap):
    import dataclasses

    j, i = 2, 3
    s = dataclasses.replace(paper, orbit=dataclasses.replace(paper.orbit, omega=float(smap.omega[i])))
    assert smap.rate[j, i] == pytest.approx(floquet(orbit_system(s, delta=float(smap.delta[j]))).rate, rel=1e-9)


def test_corollary1_region_is_inside_stable_region(smap):
    assert smap.corollary1.any()
    assert np.all(smap.rate[smap.corollary1] > 0)


def test_sdp_points_never_above_floquet(paper, smap):
    import dataclasses

    assert np.isfinite(smap.sdp_points[:, 2]).any()
    for w, d, r in smap.sdp_points:
        s = dataclasses.replace(paper, orbit=dataclasses.replace(paper.orbit, omega=float(w)))
        fl = floquet(orbit_system(s, delta=float(d)))
        if np.isfinite(r):
            assert 0 < r < fl.rate


def test_plot_written(tmp_path, smap, paper):
    out = tmp_path / "map.png"
    plot_stability_map(smap, str(out), paper)
    assert out.stat().st_size > 10_000
