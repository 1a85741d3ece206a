"""The on-disk result cache: the calibration computed once, read back bit for bit, recomputed when
its inputs or its file change."""

from __future__ import annotations

import dataclasses

import pytest

from ebvs_cert.setup import paper_setup
from ebvs_cert.sim import study
from ebvs_cert.sim.dvs import DvsParams
from ebvs_cert.sim.result_cache import cached_result


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("EBVS_CERT_CACHE", str(tmp_path))
    monkeypatch.delenv("EBVS_CERT_NO_RESULT_CACHE", raising=False)
    study._calibrate_cached.cache_clear()
    yield tmp_path
    study._calibrate_cached.cache_clear()


def test_calibration_read_back_equals_the_computed(cache, monkeypatch):
    calls = []
    real = study._calibrate
    monkeypatch.setattr(study, "_calibrate", lambda *a: calls.append(a) or real(*a))
    s, dvs = paper_setup(), DvsParams(seed=7)
    first = study.calibrate_alphas(s, dvs, duration=2.0)
    study._calibrate_cached.cache_clear()  # a new process: only the disk is left
    again = study.calibrate_alphas(s, dvs, duration=2.0)
    assert again == first and len(calls) == 1
    assert list((cache / "results" / "calibration").glob("*.json"))
    # another input is another key
    other = study.calibrate_alphas(s, dataclasses.replace(dvs, seed=8), duration=2.0)
    assert len(calls) == 2 and other != first


def test_a_corrupt_file_is_recomputed_and_the_cache_can_be_off(cache, monkeypatch):
    n = []
    f = lambda: n.append(1) or [1.0, 2.0]  # noqa: E731
    assert cached_result("t", {"a": 1}, f) == [1.0, 2.0]
    for p in (cache / "results" / "t").glob("*.json"):
        p.write_text("{not json")
    assert cached_result("t", {"a": 1}, f) == [1.0, 2.0] and len(n) == 2
    monkeypatch.setenv("EBVS_CERT_NO_RESULT_CACHE", "1")
    cached_result("t", {"a": 1}, f)
    assert len(n) == 3
