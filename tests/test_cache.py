"""The on-disk result cache: the calibration computed once, read back bit for bit, recomputed when
its inputs or its file change."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from ebvs_cert.cache import cached_result, stored_result
from ebvs_cert.setup import paper_setup
from ebvs_cert.sim import study
from ebvs_cert.sim.dvs import DvsParams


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


def test_theorem1_constants_read_back_bit_for_bit(cache, monkeypatch):
    import ebvs_cert.model as model_pkg
    from ebvs_cert.model import alphas, estimator

    s = paper_setup()
    derived = estimator.theoretical_alphas(s)
    calls = []
    # alphas reaches the derivation through the lazy package, which may hold it already
    monkeypatch.setattr(model_pkg, "theoretical_alphas", lambda setup: calls.append(1) or derived)
    first = alphas.cached_theoretical_alphas(s)
    again = alphas.cached_theoretical_alphas(s)
    assert first == again == derived and len(calls) == 1
    # the window is an input of the constants: another dt is another key
    alphas.cached_theoretical_alphas(dataclasses.replace(s, control=dataclasses.replace(s.control, dt=0.004)))
    assert len(calls) == 2
    assert alphas.resolve_alphas(s) == derived


def test_code_hash_covers_the_top_level_modules_and_the_libraries():
    import inspect

    from ebvs_cert import cache as cache_mod

    root = Path(inspect.getfile(cache_mod)).parent
    files = set(cache_mod.source_files())
    assert set(root.glob("*.py")) <= files and set(cache_mod.LIBRARIES) >= {"numpy", "sympy", "casadi"}
    assert all(v != "absent" for v in map(cache_mod._version, cache_mod.LIBRARIES))


def test_no_cache_folder_to_be_had_still_computes(tmp_path, monkeypatch):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    monkeypatch.setenv("EBVS_CERT_CACHE", str(blocker / "cache"))  # a file stands in the way
    monkeypatch.delenv("EBVS_CERT_NO_RESULT_CACHE", raising=False)
    assert cached_result("t", {"a": 1}, lambda: [3.0]) == [3.0]
    from ebvs_cert.model.alphas import resolve_alphas
    from ebvs_cert.sim.dvs import DvsCamera

    s = paper_setup()
    assert all(v != 0 for v in resolve_alphas(s))
    DvsCamera(s, DvsParams())  # the camera's f(u) is lambdified afresh


def test_a_stored_result_of_the_wrong_shape_is_recomputed(cache):
    n = []

    def f():
        n.append(1)
        return [1.0, 2.0]

    def is_pair(r):
        return isinstance(r, list) and len(r) == 2

    cached_result("shape", {"a": 1}, f, valid=is_pair)
    for p in (cache / "results" / "shape").glob("*.json"):
        p.write_text('{"result": {"src": "x"}}')
    assert cached_result("shape", {"a": 1}, f, valid=is_pair) == [1.0, 2.0] and len(n) == 2
    assert cached_result("shape", {"a": 1}, f, valid=is_pair) == [1.0, 2.0] and len(n) == 2  # stored again


def test_a_stored_result_is_read_without_computing(cache, monkeypatch):
    assert stored_result("kind", {"a": 1}) is None  # nothing stored: nothing computed either
    cached_result("kind", {"a": 1}, lambda: {"x": 2.5})
    assert stored_result("kind", {"a": 1}) == {"x": 2.5} and stored_result("kind", {"a": 2}) is None
    monkeypatch.setenv("EBVS_CERT_NO_RESULT_CACHE", "1")
    assert stored_result("kind", {"a": 1}) is None


def test_code_hash_reads_the_simulators_c_kernels():
    """A change in the camera's C kernel (which makes the stored calibrations) is a change of the code."""
    from ebvs_cert.cache import source_files

    names = {p.relative_to(p.parents[1]).as_posix() for p in source_files()}
    assert {"sim/kernels.c", "sim/kernels.py", "sim/dvs.py"} <= names
