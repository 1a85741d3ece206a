"""One executor option for every sweep: serial, local processes, a local or remote dask cluster.

A sweep (a stability map, the sampled region of attraction, simulation seeds, the estimator
study) is a list of independent tasks ``fn(item)``; :func:`map_tasks` runs them where
``executor`` says and returns the results in the order of the items. ``executor`` is
``None`` / ``"serial"`` (this process, the default), ``"processes[:N]"`` (N local worker
processes, by the platform's start method; N defaults to the cores this process may use),
``"dask-local[:N]"`` (a :class:`dask.distributed.LocalCluster` of N one-thread worker
processes, for the sweep), ``"dask:ADDRESS"`` (the scheduler at ADDRESS, whose workers have
``ebvs_cert`` installed), any :class:`concurrent.futures.Executor` or
:class:`dask.distributed.Client` (the caller's: never closed here), or a :class:`Runner`.
dask is optional (``pip install 'ebvs_cert[dask]'``) and imported only when asked for.
Outside serial runs ``fn`` must be a top-level function and the items plain data (what
``spawn``, the start method of macOS, Windows and dask's workers, needs).

``store=DIR`` saves each result as it arrives in ``DIR/<key>.pkl``, the key a SHA-256 of
``fn``'s name and the item (:func:`task_key`): a rerun computes only what is missing, so an
interrupted sweep loses only the tasks that were running. The key does not cover the code:
clear the directory after changing what ``fn`` computes. ``progress(done, total)`` is called
at the start and after every finished chunk, in every mode.

Examples
--------
>>> map_tasks(abs, [-3, 1, -2])
[3, 1, 2]
>>> parse_executor_spec("processes:2")
('processes', 2)
"""

from __future__ import annotations

import dataclasses
import enum
import hashlib
import logging
import os
import pickle
import sys
import tempfile
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import BrokenExecutor, Executor, Future, ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from .exceptions import ExecutorError

__all__ = ["ExecutorSpec", "ProgressCallback", "EXECUTOR_SPECS", "parse_executor_spec", "default_workers",
           "Runner", "resolve_executor", "open_executor", "task_key", "TaskStore", "map_tasks",
           "as_progress"]

#: What ``executor=`` accepts: a spec string, an Executor, a dask Client, a Runner or None.
ExecutorSpec = Any
#: ``progress(done, total)``: tasks finished so far and in all.
ProgressCallback = Callable[[int, int], None]
#: The spec strings, for help texts.
EXECUTOR_SPECS = "serial | processes[:N] | dask-local[:N] | dask:ADDRESS"

_KINDS = ("serial", "processes", "dask-local", "dask")
#: Where a dask-local cluster's scheduler serves HTTP: loopback, a free port. With None distributed
#: still binds its default 8787 on every interface (and warns when another cluster holds it).
LOOPBACK_ANY_PORT = "127.0.0.1:0"


def default_workers() -> int:
    """The number of cores this process may run on (at least 1).

    Returns
    -------
    int
        ``len(os.sched_getaffinity(0))`` where the platform has it, else ``os.cpu_count()``.
    """
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # macOS, Windows
        return max(1, os.cpu_count() or 1)


def parse_executor_spec(text: str) -> tuple[str, int | str | None]:
    """Split an executor spec into its kind and its argument, checking both.

    Parameters
    ----------
    text : str
        ``serial``, ``processes[:N]``, ``dask-local[:N]`` or ``dask:ADDRESS``.

    Returns
    -------
    tuple
        ``("serial", None)``, ``("processes", N)``, ``("dask-local", N)`` (N defaults to
        :func:`default_workers`) or ``("dask", ADDRESS)``.

    Raises
    ------
    ExecutorError
        If the kind is unknown, N is not a whole number >= 1 or the address is empty.

    Examples
    --------
    >>> parse_executor_spec("dask:tcp://127.0.0.1:8786")
    ('dask', 'tcp://127.0.0.1:8786')
    """
    if not isinstance(text, str):
        raise ExecutorError(f"executor spec must be a string, got {type(text).__name__}")
    spec = text.strip()
    kind, sep, arg = spec.partition(":")
    kind = kind.strip().lower()
    if kind not in _KINDS:
        raise ExecutorError(f"unknown executor {text!r}: expected {EXECUTOR_SPECS}")
    arg = arg.strip()
    if kind == "serial":
        if sep:
            raise ExecutorError(f"executor {text!r}: serial takes no argument")
        return "serial", None
    if kind == "dask":
        if not arg:
            raise ExecutorError(f"executor {text!r}: dask needs the scheduler's address, e.g. "
                                "dask:tcp://127.0.0.1:8786 (or dask-local[:N] for a local cluster)")
        return "dask", arg
    if not sep:
        return kind, default_workers()
    try:
        n = int(arg)
    except ValueError:
        n = 0
    if n < 1:
        raise ExecutorError(f"executor {text!r}: N must be a whole number >= 1, e.g. {kind}:2")
    return kind, n


def _distributed() -> Any:
    try:
        import distributed
    except ImportError as exc:
        raise ExecutorError(f"dask executors need dask.distributed ({exc}): pip install 'ebvs_cert[dask]' "
                            "(or 'dask[distributed]'), or use --executor processes") from None
    return distributed


def _is_dask_client(obj: Any) -> bool:
    mod = sys.modules.get("distributed")  # no Client can exist unless distributed was imported
    return mod is not None and isinstance(obj, mod.Client)


def _run_chunk(fn: Callable[[Any], Any], chunk: Sequence[Any]) -> list[Any]:
    """Run ``fn`` on every item of a chunk (top-level, so that it pickles)."""
    return [fn(x) for x in chunk]


class Runner:
    """Where a sweep's tasks run: a parsed spec, or an Executor or dask Client it wraps.

    A backend the runner starts itself (a process pool, a LocalCluster, a Client to an
    address) starts at the first sweep and stops at :meth:`close`; an Executor or
    Client given to it stays the caller's and is never closed. Use it as a context manager.

    Parameters
    ----------
    kind : str
        ``serial``, ``processes``, ``dask-local``, ``dask``, ``executor`` or ``client``.
    workers : int, optional
        Workers of ``processes`` and ``dask-local``.
    address : str, optional
        Scheduler address of ``dask``.
    backend : concurrent.futures.Executor or dask.distributed.Client, optional
        The caller's backend of ``executor`` and ``client``.
    """

    def __init__(self, kind: str, workers: int | None = None, address: str | None = None,
                 backend: Any = None) -> None:
        self.kind = kind
        self.workers = workers
        self.address = address
        self._backend = backend       # the Executor or Client tasks are submitted to
        self._owned: list[Any] = []   # what close() shuts down, in order

    def __repr__(self) -> str:
        return f"Runner({self.name!r})"

    @property
    def name(self) -> str:
        """The spec this runner stands for, e.g. ``"processes:2"``."""
        if self.kind in ("processes", "dask-local"):
            return f"{self.kind}:{self.workers}"
        if self.kind == "dask":
            return f"dask:{self.address}"
        return self.kind

    def __enter__(self) -> Runner:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
    def _start(self) -> Any:
        if self._backend is not None or self.kind == "serial":
            return self._backend
        if self.kind == "processes":  # the platform's start method; the tasks are spawn-safe
            self._backend = ProcessPoolExecutor(self.workers)
            self._owned = [self._backend]
            return self._backend
        dist = _distributed()
        try:
            if self.kind == "dask-local":
                cluster = dist.LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                            dashboard_address=LOOPBACK_ANY_PORT, silence_logs=logging.ERROR)
                self._owned = [cluster]
                self._backend = dist.Client(cluster)
            else:
                self._backend = dist.Client(self.address, timeout=30)
        except (OSError, TimeoutError) as exc:
            self.close()
            raise ExecutorError(f"cannot start the dask executor {self.name!r}: {exc}") from exc
        self._owned.insert(0, self._backend)
        return self._backend

    def close(self) -> None:
        """Stop what this runner started (nothing for a caller's Executor or Client)."""
        owned, self._owned = self._owned, []
        for obj in owned:
            if isinstance(obj, Executor):
                obj.shutdown(wait=True, cancel_futures=True)
            else:
                obj.close()
            if obj is self._backend:
                self._backend = None

    def _run(self, fn: Callable[[Any], Any], chunks: Sequence[Sequence[Any]]) -> Iterator[tuple[int, list[Any]]]:
        """(chunk index, its results) as the chunks finish; a task's error is raised here."""
        backend = self._start()
        if backend is None:
            for i, chunk in enumerate(chunks):
                yield i, _run_chunk(fn, chunk)
        elif _is_dask_client(backend):
            yield from _run_dask(backend, fn, chunks)
        else:
            yield from _run_futures(backend, fn, chunks)


def _run_futures(ex: Executor, fn: Callable[[Any], Any], chunks: Sequence[Sequence[Any]]
                 ) -> Iterator[tuple[int, list[Any]]]:
    futures: dict[Future[list[Any]], int] = {ex.submit(_run_chunk, fn, c): i for i, c in enumerate(chunks)}
    try:
        for f in as_completed(futures):
            yield futures[f], f.result()
    except BrokenExecutor as exc:
        raise ExecutorError(f"a worker process died ({exc}); out of memory? try fewer workers") from exc
    finally:  # an error, an interrupt or a consumer that stopped: drop the rest
        for f in futures:
            f.cancel()


def _run_dask(client: Any, fn: Callable[[Any], Any], chunks: Sequence[Sequence[Any]]
              ) -> Iterator[tuple[int, list[Any]]]:
    dist = _distributed()
    futures = [client.submit(_run_chunk, fn, list(c), pure=False) for c in chunks]
    index = {f.key: i for i, f in enumerate(futures)}
    try:
        for f in dist.as_completed(futures):
            yield index[f.key], f.result()
    finally:
        client.cancel([f for f in futures if not f.done()])


def resolve_executor(spec: ExecutorSpec = None) -> Runner:
    """Turn any executor option into a :class:`Runner` (nothing is started yet).

    Parameters
    ----------
    spec : str, concurrent.futures.Executor, dask.distributed.Client, Runner or None
        ``None`` and ``"serial"`` run in this process; see the module's docstring for the rest.

    Returns
    -------
    Runner
        ``spec`` itself when it is one already.

    Raises
    ------
    ExecutorError
        If the spec is not understood.
    """
    if spec is None:
        return Runner("serial")
    if isinstance(spec, Runner):
        return spec
    if isinstance(spec, str):
        kind, arg = parse_executor_spec(spec)
        if kind == "dask":
            return Runner("dask", address=str(arg))
        return Runner(kind, workers=arg if isinstance(arg, int) else None)
    if isinstance(spec, Executor):
        return Runner("executor", workers=getattr(spec, "_max_workers", None), backend=spec)
    if _is_dask_client(spec):
        return Runner("client", backend=spec)
    raise ExecutorError(f"cannot run tasks on a {type(spec).__name__}: give {EXECUTOR_SPECS}, a "
                        "concurrent.futures.Executor or a dask.distributed.Client")


@contextmanager
def open_executor(spec: ExecutorSpec = None) -> Iterator[Runner]:
    """A :class:`Runner` for a ``with`` block, closed at its end if it was made here.

    Lets a sweep make several :func:`map_tasks` calls on one pool or cluster, while a
    Runner passed in by its caller stays open for the caller's next sweep.

    Parameters
    ----------
    spec : str, concurrent.futures.Executor, dask.distributed.Client, Runner or None
        As :func:`resolve_executor` takes it.

    Yields
    ------
    Runner
        The resolved runner.
    """
    runner = resolve_executor(spec)
    try:
        yield runner
    finally:
        if runner is not spec:
            runner.close()


# ------------------------------------------------------------------ keys and the store
def _canonical(obj: Any) -> Any:
    """A nest of tuples, strings and numbers that determines ``obj`` (the input of :func:`task_key`)."""
    if obj is None or isinstance(obj, (bool, str, bytes)):
        return obj
    if isinstance(obj, enum.Enum):
        return ("enum", type(obj).__module__, type(obj).__qualname__, obj.name)
    if isinstance(obj, int):
        return int(obj)  # 1 and 1.0 get different keys: a float task is not an int task
    if isinstance(obj, float):
        return ("f", float.hex(obj))  # exact, and -0.0 != 0.0, nan == nan
    if isinstance(obj, complex):
        return ("c", float.hex(obj.real), float.hex(obj.imag))
    if isinstance(obj, (list, tuple)):
        return (type(obj).__name__, *(_canonical(v) for v in obj))
    if isinstance(obj, (set, frozenset)):
        return ("set", *sorted(repr(_canonical(v)) for v in obj))
    if isinstance(obj, Mapping):
        return ("map", *sorted((repr(_canonical(k)), _canonical(v)) for k, v in obj.items()))
    if isinstance(obj, Path):
        return ("path", str(obj))
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        cls = type(obj)
        return ("dc", cls.__module__, cls.__qualname__,
                *((f.name, _canonical(getattr(obj, f.name))) for f in dataclasses.fields(obj)))
    np = sys.modules.get("numpy")
    if np is not None:
        if isinstance(obj, np.ndarray):
            a = np.ascontiguousarray(obj)
            if a.dtype.hasobject:
                return ("objarray", a.shape, *(_canonical(v) for v in a.ravel().tolist()))
            return ("array", a.dtype.str, a.shape, hashlib.sha256(a.tobytes()).hexdigest())
        if isinstance(obj, np.generic):
            return _canonical(obj.item())
    sp = sys.modules.get("sympy")
    if sp is not None and isinstance(obj, sp.Basic):
        return ("sympy", sp.srepr(obj))
    if callable(obj) and hasattr(obj, "__qualname__") and "<" not in obj.__qualname__:
        return ("fn", getattr(obj, "__module__", ""), obj.__qualname__)
    raise ExecutorError(f"cannot derive a stable key from a {type(obj).__module__}.{type(obj).__qualname__}; "
                        "pass key=... to map_tasks, or use plain data (numbers, tuples, arrays, dataclasses)")


def task_key(fn: Callable[[Any], Any], item: Any) -> str:
    """A stable hash of a task: the same on every run, machine and process for equal inputs.

    Parameters
    ----------
    fn : callable
        The task's function (its module and qualified name enter the key).
    item : object
        Its argument: numbers, strings, tuples, lists, mappings, numpy arrays, sympy
        expressions and dataclasses of those.

    Returns
    -------
    str
        64 hex digits (SHA-256).

    Raises
    ------
    ExecutorError
        If ``item`` holds something without a canonical form.

    Examples
    --------
    >>> task_key(abs, (1.0, 2)) == task_key(abs, (1.0, 2)) != task_key(abs, (1.0, 3))
    True
    """
    text = repr((_canonical(fn), _canonical(item)))
    return hashlib.sha256(text.encode()).hexdigest()


class TaskStore:
    """Results on disk, one pickle per task key, written atomically as each one arrives.

    Parameters
    ----------
    directory : str or pathlib.Path
        Where the results live (created if missing); one directory can hold several sweeps.

    Raises
    ------
    ExecutorError
        If the directory cannot be created.
    """

    SUFFIX = ".pkl"

    def __init__(self, directory: str | os.PathLike[str]) -> None:
        self.directory = Path(directory)
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ExecutorError(f"cannot use {str(self.directory)!r} as a result store: "
                                f"{exc.strerror or exc}") from None

    def __repr__(self) -> str:
        return f"TaskStore({str(self.directory)!r})"

    def __len__(self) -> int:
        return sum(1 for _ in self.directory.glob("*" + self.SUFFIX))

    def _path(self, key: str) -> Path:
        return self.directory / (key + self.SUFFIX)

    def load(self, key: str) -> tuple[bool, Any]:
        """The stored result of a key, if there is one.

        Parameters
        ----------
        key : str
            As :func:`task_key` returns it.

        Returns
        -------
        tuple of (bool, object)
            ``(True, result)``, or ``(False, None)`` when missing or unreadable (computed again).
        """
        try:
            with open(self._path(key), "rb") as fh:
                return True, pickle.load(fh)
        except (OSError, EOFError, pickle.UnpicklingError, AttributeError, ImportError, ValueError):
            return False, None

    def save(self, key: str, value: Any) -> None:
        """Write a result (a temporary file, then renamed: never half a file).

        Parameters
        ----------
        key : str
            As :func:`task_key` returns it.
        value : object
            The result; must pickle.
        """
        fd, tmp = tempfile.mkstemp(dir=self.directory, prefix=".tmp-", suffix=self.SUFFIX)
        try:
            with os.fdopen(fd, "wb") as fh:
                pickle.dump(value, fh, protocol=pickle.HIGHEST_PROTOCOL)
            os.replace(tmp, self._path(key))
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise


# ------------------------------------------------------------------ the sweep
def map_tasks(
    fn: Callable[[Any], Any], items: Iterable[Any], executor: ExecutorSpec = None,
    progress: ProgressCallback | None = None, store: str | os.PathLike[str] | TaskStore | None = None,
    key: Callable[[Any], Any] | None = None, chunksize: int | None = None,
) -> list[Any]:
    """``[fn(item) for item in items]``, run where ``executor`` says, resumable from ``store``.

    For a sweep over tuples, e.g. (trial, seed), make ``fn`` take one tuple.

    Parameters
    ----------
    fn : callable
        One task, ``fn(item)``; a top-level function unless the run is serial.
    items : iterable
        The tasks' arguments.
    executor : str, concurrent.futures.Executor, dask.distributed.Client, Runner or None
        Where the tasks run (serial by default); see the module's docstring.
    progress : callable, optional
        ``progress(done, total)`` at the start and after every finished chunk.
    store : str, pathlib.Path or TaskStore, optional
        A directory of results by task key: loaded instead of computed, saved as they arrive.
    key : callable, optional
        ``key(item)``: what identifies a task in the store instead of the item itself (it is
        hashed with ``fn``'s name; e.g. when the item holds something without a canonical form).
    chunksize : int, optional
        Items sent to a worker at once (default 1; more for many tasks of a few ms).

    Returns
    -------
    list
        The results, in the order of ``items``.

    Raises
    ------
    ExecutorError
        If the executor cannot be resolved or started, an item has no stable key, or
        ``chunksize`` < 1.

    Examples
    --------
    >>> import operator
    >>> map_tasks(operator.neg, [3, -1.5], store=None)
    [-3, 1.5]
    """
    todo = list(items)
    total = len(todo)
    results: list[Any] = [None] * total
    st = None if store is None else (store if isinstance(store, TaskStore) else TaskStore(store))
    keys: list[str] = []
    pending = list(range(total))
    if st is not None:
        keys = [task_key(fn, key(x) if key is not None else x) for x in todo]
        pending = []
        for i, k in enumerate(keys):
            found, value = st.load(k)
            if found:
                results[i] = value
            else:
                pending.append(i)
    done = total - len(pending)
    if progress is not None:
        progress(done, total)
    if not pending:
        return results
    if chunksize is not None and chunksize < 1:
        raise ExecutorError(f"chunksize must be >= 1, got {chunksize}")
    with open_executor(executor) as runner:
        size = 1 if runner.kind == "serial" or chunksize is None else int(chunksize)
        groups = [pending[s:s + size] for s in range(0, len(pending), size)]
        for g, values in runner._run(fn, [[todo[i] for i in grp] for grp in groups]):
            for i, v in zip(groups[g], values):
                results[i] = v
                if st is not None:
                    st.save(keys[i], v)
            done += len(values)
            if progress is not None:
                progress(done, total)
    return results


def as_progress(progress: bool | ProgressCallback | None, label: str) -> ProgressCallback | None:
    """A progress callback from what a sweep's ``progress=`` got.

    Parameters
    ----------
    progress : bool, callable or None
        A callback (used as it is), True (a tqdm bar, in notebooks too) or False / None (none).
    label : str
        The bar's description.

    Returns
    -------
    callable or None
        ``progress(done, total)``, or None.
    """
    if progress is None or progress is False:
        return None
    if callable(progress):
        return progress
    from tqdm.auto import tqdm

    bar: list[Any] = []

    def update(done: int, total: int) -> None:
        if not bar:
            bar.append(tqdm(total=total, desc=label, leave=False))
        bar[0].n = done
        bar[0].refresh()
        if done >= total:
            bar[0].close()

    return update
