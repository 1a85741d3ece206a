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


# ------------------------------------------------------------------ executors, store, progress
SMALL = dict(n=4, sdp_n=2, delta=(0.01, 2.0))


def _same_map(a, b):
    """Every field equal (nan where nan), except the time taken."""
    import dataclasses

    return dataclasses.replace(a, seconds=0.0) == dataclasses.replace(b, seconds=0.0)


@pytest.fixture(scope="module")
def small_serial(paper):
    return stability_map(paper, **SMALL)


def test_serial_map_equals_the_nested_loops(paper, small_serial):
    """The task split changes nothing: every entry against its own direct computation."""
    import dataclasses
    import math

    from ebvs_cert.certify.corollaries import corollary1

    m, K = small_serial, paper.control.K
    for j in range(len(m.delta)):
        for i, w in enumerate(m.omega):
            s = dataclasses.replace(paper, orbit=dataclasses.replace(paper.orbit, omega=w))
            assert m.rate[j, i] == floquet(orbit_system(s, delta=m.delta[j], fast=True)).rate
            assert m.rate_a[j, i] == floquet(orbit_system(s, delta=K * m.amplitude[j] ** 2, fast=True)).rate
            assert m.corollary1[j, i] == corollary1(paper.plant.p1_fwd, math.sqrt(m.delta[j] / K), w, K).certified
    assert m.sdp_points.shape == (4, 3)


def test_processes_map_equals_serial(paper, small_serial):
    assert _same_map(stability_map(paper, **SMALL, executor="processes:2"), small_serial)


def test_dask_map_equals_serial(paper, small_serial):
    """A LocalCluster of 2 one-thread workers (in this process: processes=False starts in ~1 s)."""
    distributed = pytest.importorskip("distributed")
    import logging

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address="127.0.0.1:0",
                                  silence_logs=logging.ERROR) as cluster, distributed.Client(cluster) as client:
        assert _same_map(stability_map(paper, **SMALL, executor=client), small_serial)


def test_map_store_and_resume(paper, small_serial, tmp_path):
    from ebvs_cert.executor import TaskStore

    part = dict(SMALL, sdp_n=0)  # the rows only: the full map's rows are the same tasks
    stability_map(paper, **part, store=tmp_path)
    assert len(TaskStore(tmp_path)) == SMALL["n"]
    calls = []
    m = stability_map(paper, **SMALL, store=tmp_path, progress=lambda d, t: calls.append((d, t)))
    assert _same_map(m, small_serial)
    assert calls[0] == (SMALL["n"], SMALL["n"] + SMALL["sdp_n"] ** 2)  # the rows came from the store
    calls.clear()
    again = stability_map(paper, **SMALL, store=tmp_path, progress=lambda d, t: calls.append((d, t)))
    assert _same_map(again, small_serial) and calls == [(8, 8)]  # nothing computed


def test_map_progress_counts_rows_and_points(paper):
    calls = []
    stability_map(paper, n=3, sdp_n=0, progress=lambda d, t: calls.append((d, t)))
    assert calls == [(0, 3), (1, 3), (2, 3), (3, 3)]
