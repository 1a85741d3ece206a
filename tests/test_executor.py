"""``ebvs_cert.executor``: specs, the same results in every mode, the store, progress, errors."""

import math
import operator
import sys
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from ebvs_cert.exceptions import ExecutorError
from ebvs_cert.executor import (
    Runner,
    TaskStore,
    default_workers,
    map_tasks,
    open_executor,
    parse_executor_spec,
    resolve_executor,
    task_key,
)

ITEMS = [(i, 0.5 * j) for i in range(4) for j in range(3)]
EXPECTED = [i + 0.5 * j for i in range(4) for j in range(3)]  # sum(item), written out independently


@pytest.fixture(scope="module")
def dask_cluster():
    """A LocalCluster of 2 one-thread workers in this process (processes=False: starts in ~1 s)."""
    distributed = pytest.importorskip("distributed")
    import logging

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR) as cluster:
        yield cluster


@pytest.fixture(scope="module")
def dask_client(dask_cluster):
    import distributed

    with distributed.Client(dask_cluster) as client:
        yield client


# ------------------------------------------------------------------ specs
@pytest.mark.parametrize("spec, expected", [
    ("serial", ("serial", None)),
    (" Serial ", ("serial", None)),
    ("processes:3", ("processes", 3)),
    ("processes", ("processes", default_workers())),
    ("dask-local:2", ("dask-local", 2)),
    ("dask-local", ("dask-local", default_workers())),
    ("dask:tcp://10.0.0.5:8786", ("dask", "tcp://10.0.0.5:8786")),
    ("dask:scheduler:8786", ("dask", "scheduler:8786")),
])
def test_parse_spec(spec, expected):
    assert parse_executor_spec(spec) == expected


@pytest.mark.parametrize("spec, match", [
    ("threads", "unknown executor"),
    ("", "unknown executor"),
    ("processes:0", "whole number >= 1"),
    ("processes:two", "whole number >= 1"),
    ("dask-local:-1", "whole number >= 1"),
    ("dask:", "scheduler's address"),
    ("serial:2", "no argument"),
])
def test_bad_spec(spec, match):
    with pytest.raises(ExecutorError, match=match) as info:
        resolve_executor(spec)
    assert isinstance(info.value, ValueError)  # callers catching ValueError keep working


def test_bad_executor_object():
    with pytest.raises(ExecutorError, match="cannot run tasks on a int"):
        resolve_executor(42)


def test_default_workers_is_sane():
    n = default_workers()
    assert 1 <= n <= (__import__("os").cpu_count() or 1)
    assert resolve_executor("processes").workers == n


# ------------------------------------------------------------------ the same results everywhere
def test_serial_default():
    assert map_tasks(sum, ITEMS) == EXPECTED
    assert map_tasks(sum, []) == []


@pytest.mark.parametrize("chunksize", [None, 5])
def test_processes_equal_serial_in_order(chunksize):
    assert map_tasks(sum, ITEMS, executor="processes:2", chunksize=chunksize) == EXPECTED


def test_caller_executor_equal_serial_and_left_open():
    with ThreadPoolExecutor(2) as ex:
        assert map_tasks(sum, ITEMS, executor=ex) == EXPECTED
        assert ex.submit(operator.add, 1, 2).result() == 3  # not shut down by map_tasks


def test_dask_client_equal_serial(dask_client):
    assert map_tasks(sum, ITEMS, executor=dask_client, chunksize=4) == EXPECTED
    assert dask_client.status == "running"  # the caller's client stays open


def test_dask_address_equal_serial(dask_cluster):
    assert map_tasks(sum, ITEMS, executor=f"dask:{dask_cluster.scheduler_address}") == EXPECTED


@pytest.mark.parametrize("spec", ["serial", "processes:2"])
def test_task_error_is_raised(spec):
    with pytest.raises(ValueError, match="math domain error"):
        map_tasks(math.sqrt, [1.0, -1.0, 4.0], executor=spec)


def test_task_error_is_raised_from_dask(dask_client):
    with pytest.raises(ValueError, match="math domain error"):
        map_tasks(math.sqrt, [1.0, -1.0, 4.0], executor=dask_client)


def test_runner_owns_only_what_it_starts():
    with open_executor("processes:2") as runner:
        assert isinstance(runner, Runner) and runner.name == "processes:2"
        assert map_tasks(sum, ITEMS[:4], executor=runner) == EXPECTED[:4]
        pool = runner._backend
        assert pool is not None  # one pool for several sweeps
        assert map_tasks(sum, ITEMS[4:], executor=runner) == EXPECTED[4:]
        assert runner._backend is pool
    assert runner._backend is None  # closed at the end of the block
    with pytest.raises(RuntimeError):
        pool.submit(sum, (1, 2))


def test_dask_missing_is_a_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # "import distributed" now fails
    with pytest.raises(ExecutorError, match=r"pip install 'ebvs_cert\[dask\]'"):
        map_tasks(sum, ITEMS, executor="dask-local:2")


def test_bad_chunksize():
    with pytest.raises(ExecutorError, match="chunksize"):
        map_tasks(sum, ITEMS, executor="processes:1", chunksize=0)


# ------------------------------------------------------------------ progress
@pytest.mark.parametrize("spec", ["serial", "processes:2", "client"])
def test_progress_in_every_mode(spec, request):
    executor = request.getfixturevalue("dask_client") if spec == "client" else spec
    calls = []
    map_tasks(sum, ITEMS, executor=executor, progress=lambda d, t: calls.append((d, t)), chunksize=3)
    done = [d for d, _ in calls]
    assert calls[0] == (0, len(ITEMS)) and calls[-1] == (len(ITEMS), len(ITEMS))
    assert done == sorted(done) and {t for _, t in calls} == {len(ITEMS)}
    assert len(calls) == 1 + (len(ITEMS) if spec == "serial" else len(ITEMS) // 3)


# ------------------------------------------------------------------ keys and the store
CALLS: list = []
FAIL_ON: list = []


def _counted(item):
    """sum(item), counted in CALLS; raises on an item in FAIL_ON (an interrupted sweep)."""
    if item in FAIL_ON:
        raise KeyboardInterrupt
    CALLS.append(item)
    return sum(item)


@pytest.fixture
def counted():
    CALLS.clear()
    FAIL_ON.clear()
    yield CALLS
    CALLS.clear()
    FAIL_ON.clear()


def test_store_second_run_computes_nothing(tmp_path, counted):
    assert map_tasks(_counted, ITEMS, store=tmp_path) == EXPECTED
    assert len(counted) == len(ITEMS) and len(TaskStore(tmp_path)) == len(ITEMS)
    counted.clear()
    calls = []
    assert map_tasks(_counted, ITEMS, store=tmp_path, progress=lambda d, t: calls.append((d, t))) == EXPECTED
    assert counted == [] and calls == [(len(ITEMS), len(ITEMS))]


def test_store_resumes_a_partial_run(tmp_path, counted):
    map_tasks(_counted, ITEMS[:5], store=tmp_path)
    counted.clear()
    assert map_tasks(_counted, ITEMS, store=tmp_path) == EXPECTED
    assert counted == ITEMS[5:]


def test_store_keeps_what_finished_before_an_interrupt(tmp_path, counted):
    FAIL_ON.append(ITEMS[7])
    with pytest.raises(KeyboardInterrupt):
        map_tasks(_counted, ITEMS, store=tmp_path)
    assert len(TaskStore(tmp_path)) == 7 and not list(tmp_path.glob(".tmp-*"))
    FAIL_ON.clear()
    counted.clear()
    assert map_tasks(_counted, ITEMS, store=tmp_path) == EXPECTED
    assert counted == ITEMS[7:]


def test_store_with_processes_then_serial(tmp_path, counted):
    assert map_tasks(sum, ITEMS, executor="processes:2", store=tmp_path) == EXPECTED
    calls = []
    # everything is on disk: no pool is needed, serial or not
    assert map_tasks(sum, ITEMS, executor="processes:2", store=tmp_path,
                     progress=lambda d, t: calls.append(d)) == EXPECTED
    assert calls == [len(ITEMS)]


def test_store_recomputes_an_unreadable_result(tmp_path, counted):
    map_tasks(_counted, ITEMS[:3], store=tmp_path)
    TaskStore(tmp_path)._path(task_key(_counted, ITEMS[1])).write_bytes(b"not a pickle")
    counted.clear()
    assert map_tasks(_counted, ITEMS[:3], store=tmp_path) == EXPECTED[:3]
    assert counted == [ITEMS[1]]


def test_store_key_option(tmp_path, counted):
    """key= names a task by something else than its item (here: only its first entry)."""
    map_tasks(_counted, [(1, 2.0)], store=tmp_path, key=lambda it: it[0])
    assert map_tasks(_counted, [(1, 99.0)], store=tmp_path, key=lambda it: it[0]) == [3.0]


def test_store_in_an_unusable_place(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(ExecutorError, match="result store"):
        map_tasks(sum, ITEMS, store=blocker / "sub")


def test_task_key_is_stable_and_discriminating(paper):
    import dataclasses

    from ebvs_cert.setup import paper_setup

    k = task_key(_counted, (paper, 1.0))
    assert k == task_key(_counted, (paper_setup(), 1.0))  # equal inputs, a new object
    other = dataclasses.replace(paper, control=dataclasses.replace(paper.control, K=paper.control.K * 1.001))
    keys = {k, task_key(_counted, (other, 1.0)), task_key(_counted, (paper, 1.0 + 1e-15)),
            task_key(_counted, (paper, 1)), task_key(sum, (paper, 1.0)), task_key(_counted, [paper, 1.0])}
    assert len(keys) == 6
    a = np.linspace(0.0, 1.0, 5)
    assert task_key(sum, a) == task_key(sum, a.copy()) != task_key(sum, a.astype(np.float32))
    assert task_key(sum, {"b": 1, "a": 2}) == task_key(sum, {"a": 2, "b": 1})


def test_task_key_is_the_same_in_another_process(paper):
    here = task_key(sum, (paper, np.arange(3.0), {"x": 1.5}))
    with ThreadPoolExecutor(1):  # any thread state in the parent: the worker still agrees
        there = map_tasks(_key_of, [(paper, np.arange(3.0), {"x": 1.5})], executor="processes:1")[0]
    assert there == here


def _key_of(item):
    return task_key(sum, item)


def test_task_key_refuses_what_it_cannot_hash():
    with pytest.raises(ExecutorError, match="stable key"):
        task_key(sum, (1, object()))
    with pytest.raises(ExecutorError, match="stable key"):
        task_key(lambda x: x, 1)
