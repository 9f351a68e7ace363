"""Where per-run tasks run: this process, a local process pool, or a Dask cluster.

Every per-run stage of fieldkit (simulate a run, ingest a recording, compute a run's
metrics, run the observer over a run) is a pure function of its inputs that may write one
run into the store; stages never talk to each other. An :class:`Executor` maps such a task
over a list of items and returns the results **in the order of the items**, whatever order
the workers finished in, so that what is written from the results is the same bytes on
every executor.

=========================  ==========================================================
executor                   when
=========================  ==========================================================
:class:`SerialExecutor`    ``workers=1``: in this process (debugging, tiny batches)
:class:`ProcessExecutor`   the default: a ``concurrent.futures`` process pool, no server
:class:`DaskExecutor`      ``--cluster local:N`` (a ``dask.distributed.LocalCluster``
                           of N single-threaded worker processes on 127.0.0.1) or
                           ``--scheduler tcp://HOST:PORT`` (an existing cluster)
=========================  ==========================================================

Identical results. Every executor runs each task under the same thread settings
(:func:`task_threads`: one BLAS/OpenMP thread, one numba thread), the serial one in this
process included: with several BLAS threads OpenBLAS may pick other kernels and block
orders for the observer's and the controllers' linear algebra (``scipy.linalg``), and the
last bits of a result would then depend on where it ran. Pool workers are started by
``spawn`` (:func:`pool_context`; a local Dask cluster's nannies spawn theirs too), which
gives each worker this process's ``sys.path``, so a worker imports the ``fieldkit`` this
process imported whatever folder it runs in.

Failures. A task that raises a :class:`~fieldkit.core.errors.FieldkitError` fails the map with
that error as it is (its message names the file or run). A worker process that dies (out of
memory, killed, a crash in compiled code) is not an error of the task: the process pool is
rebuilt and the unfinished items resubmitted, at most ``retries`` times; on Dask the
scheduler re-runs the task elsewhere (``Client.map(..., retries=)``, and Dask's own
``distributed.scheduler.allowed-failures`` for tasks whose worker died). Tasks must
therefore be idempotent: the store's puts are (keyed by run id and source hash, see
:mod:`fieldkit.store.runstore`), so a re-run task leaves one run, not two. A stage that goes
on past an item whose worker died every time (ingest: one bad recording never stops a
batch) gives that item's result with ``on_died`` instead (:meth:`Executor.map`).

Heterogeneous tasks (the paper's studies side by side) run through :func:`run_calls`.

Examples
--------
>>> with executor_from_options(None, "local:2", None) as ex:   # doctest: +SKIP
...     squares = map_runs(ex, pow2, [1, 2, 3])
"""

from __future__ import annotations

import abc
import contextlib
import dataclasses
import functools
import importlib
import logging
import multiprocessing
import os
import re
import sys
import uuid
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from types import TracebackType
from typing import Any, Self, TypedDict, TypeVar, Unpack

from fieldkit.core.errors import FieldkitError, ParameterError

T = TypeVar("T")
R = TypeVar("R")

logger = logging.getLogger("fieldkit.executor")

DEFAULT_RETRIES = 2
"""Re-runs of a task whose worker died (process pool and Dask alike)."""
CONNECT_TIMEOUT_S = 10.0
"""How long to wait for a scheduler or a local cluster's workers [s]."""
LOOPBACK = "127.0.0.1"
"""Interface a local cluster listens on (never reachable from another machine)."""
TASK_THREADS = 1
"""BLAS/OpenMP and numba threads a task runs with, on every executor."""
OnDone = Callable[[int], None]
"""Called in this process with an item's index when its task has finished (progress)."""
OnResult = Callable[[int, Any], None]
"""Called in this process with an item's index and result when its task has finished (a
progress line that names the outcome)."""
OnDied = Callable[[int, str], Any]
"""What an item whose worker died on every attempt yields instead of failing the map,
given its index and why (a batch that reports such an item and goes on)."""
_SCHEDULER_RE = re.compile(r"^(tcp|tls)://(\[[0-9a-fA-F:]+\]|[A-Za-z0-9.\-]+):(\d{1,5})$")
_CLUSTER_RE = re.compile(r"^local:(\d+)$")


class ClusterError(FieldkitError):
    """A distributed map failed for a reason other than its task's own fieldkit error (a
    worker died more often than allowed, the scheduler is unreachable, a task hit a bug)."""


def _distributed() -> Any:
    """The ``distributed`` package (imported on first use: the default executors do not
    need it), untyped on purpose (it ships no complete annotations)."""
    try:
        return importlib.import_module("distributed")
    except ImportError as err:  # pragma: no cover - a dependency of fieldkit
        raise ClusterError(
            "Dask distributed is not installed; `pip install 'dask[dataframe]' distributed` "
            "or run without --cluster/--scheduler"
        ) from err


def _describe(item: Any) -> str:
    """An item as an error message names it: its ``str`` (tasks' items define a short one;
    a call of :func:`run_calls` as ``name(args)``), cut to 120 characters."""
    if isinstance(item, functools.partial):
        args = [repr(a) for a in item.args] + [f"{k}={v!r}" for k, v in item.keywords.items()]
        text = f"{getattr(item.func, '__qualname__', item.func)}({', '.join(args)})"
    else:
        text = str(item)
    return text if len(text) <= 120 else text[:117] + "..."


@contextlib.contextmanager
def task_threads(n: int = TASK_THREADS) -> Iterator[None]:
    """Run the body with ``n`` BLAS/OpenMP threads (every loaded BLAS, numpy's and scipy's:
    both are loaded first so that neither escapes the limit) and, where numba's parallel
    layer is running, ``n`` numba threads; the previous settings are restored afterwards.

    Every executor runs each task inside it, so a task's result does not depend on the
    executor or on the thread settings of the process it runs in.
    """
    import numpy as np  # noqa: F401 - loads numpy's BLAS before the limit is set
    import scipy.linalg  # noqa: F401 - and scipy's

    threadpoolctl: Any = importlib.import_module("threadpoolctl")
    numba_before: int | None = None
    if "numba" in sys.modules:
        from numba.np.ufunc import parallel as numba_parallel

        if numba_parallel._is_initialized:  # never start numba's thread pool just for this
            numba: Any = sys.modules["numba"]
            numba_before = int(numba.get_num_threads())
            numba.set_num_threads(min(n, numba_before))
    try:
        with threadpoolctl.threadpool_limits(limits=n):
            yield
    finally:
        if numba_before is not None:
            sys.modules["numba"].set_num_threads(numba_before)


def _pinned(fn: Callable[[T], R], item: T) -> R:
    """``fn(item)`` under :func:`task_threads` (what every executor runs)."""
    with task_threads():
        return fn(item)


@dataclasses.dataclass(frozen=True)
class _Hooks:
    """The hooks of one map (see :meth:`Executor.map`)."""

    on_done: OnDone | None = None
    on_result: OnResult | None = None
    on_died: OnDied | None = None

    def finished(self, i: int, result: Any) -> None:
        """Item ``i`` finished with ``result``."""
        if self.on_done is not None:
            self.on_done(i)
        if self.on_result is not None:
            self.on_result(i, result)

    def died(self, i: int, why: str) -> Any:
        """The result of item ``i`` whose worker died on every attempt (``on_died``)."""
        assert self.on_died is not None
        result = self.on_died(i, why)
        self.finished(i, result)
        return result


def _task_failed(fn: Callable[..., Any], index: int, item: Any, err: BaseException) -> Exception:
    """The error a map raises for a failed task: fieldkit errors as they are, others wrapped."""
    if isinstance(err, FieldkitError):
        return err
    name = getattr(fn, "__qualname__", repr(fn))
    return ClusterError(
        f"task {name} on item {index} ({_describe(item)}) failed with {type(err).__name__}: {err}"
    )


class Executor(abc.ABC):
    """Maps a per-run task over items; results come back in item order.

    Use as a context manager (or call :meth:`close`) so that pools and clusters are shut
    down.
    """

    kind: str = "executor"
    """Short name: ``"serial"``, ``"processes"`` or ``"dask"``."""

    def __init__(self, workers: int) -> None:
        if workers < 1:
            raise ParameterError(f"{type(self).__name__}: workers = {workers} must be >= 1")
        self.workers = workers
        """Tasks that run at the same time."""

    def map(
        self,
        fn: Callable[[T], R],
        items: Sequence[T],
        *,
        on_done: OnDone | None = None,
        on_result: OnResult | None = None,
        on_died: OnDied | None = None,
    ) -> list[R]:
        """``[fn(item) for item in items]``, computed by the workers, each task under
        :func:`task_threads`.

        ``fn`` must be importable by the workers (a module-level function) and ``items``
        picklable. ``on_done(i)`` and ``on_result(i, result)`` are called here as each
        item's task finishes (in the order they finish; a progress bar, a log line).
        ``on_died(i, why)``, when given, is the result of an item whose worker died on
        every attempt, and the map goes on with the other items.

        Raises
        ------
        FieldkitError
            The first failed task's own error (in item order).
        ClusterError
            A task failed with another exception, or its worker died ``retries`` + 1 times
            (without ``on_died``).
        """
        return self._map(fn, items, _Hooks(on_done, on_result, on_died))

    @abc.abstractmethod
    def _map(self, fn: Callable[[T], R], items: Sequence[T], hooks: _Hooks) -> list[R]:
        """:meth:`map` on this executor's workers."""

    def for_tasks(self, n_tasks: int) -> Executor:
        """The executor to run ``n_tasks`` tasks on: this one (a process pool gives a serial
        executor for a single task, whose worker's start-up would cost more than it)."""
        return self

    def workers_for(self, n_tasks: int) -> int:
        """Workers busy with ``n_tasks`` tasks: at most one per task, at least one."""
        return min(self.for_tasks(n_tasks).workers, max(n_tasks, 1))

    def close(self) -> None:  # noqa: B027 - a hook: executors without workers need none
        """Release workers (a no-op for executors that hold none)."""

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"{type(self).__name__}(workers={self.workers})"


class SerialExecutor(Executor):
    """Runs every task in this process, in order."""

    kind = "serial"

    def __init__(self) -> None:
        super().__init__(1)

    def _map(self, fn: Callable[[T], R], items: Sequence[T], hooks: _Hooks) -> list[R]:
        out: list[R] = []
        for i, item in enumerate(items):
            try:
                out.append(_pinned(fn, item))
            except Exception as err:
                failure = _task_failed(fn, i, item, err)
                if failure is err:
                    raise
                raise failure from err
            hooks.finished(i, out[-1])
        return out


def pool_context() -> Any:
    """The ``multiprocessing`` context of every fieldkit process pool: ``spawn``.

    A spawned worker starts a fresh interpreter (no locks inherited from this process's
    threads, e.g. a Dask client's) and takes this process's ``sys.path`` and working
    directory before it unpickles its first task, so it imports the same ``fieldkit``
    package as this process. A ``forkserver`` server imports its preloaded modules with
    its current directory first on ``sys.path``, and every worker forked from it keeps
    them: a folder named ``fieldkit`` in that directory would shadow the package there.
    """
    return multiprocessing.get_context("spawn")


SINGLE_THREAD_ENV: tuple[str, ...] = (
    "OMP_NUM_THREADS",
    "OPENBLAS_NUM_THREADS",
    "MKL_NUM_THREADS",
    "NUMBA_NUM_THREADS",
)
"""Thread-pool sizes set to 1 in every pool worker (unless already set), as Dask's nanny
does: N workers on N cores, each one thread, instead of N x (BLAS threads) fighting."""


def _single_threaded() -> None:
    """Pool initializer: one thread per worker (runs before any task imports numpy)."""
    for name in SINGLE_THREAD_ENV:
        os.environ.setdefault(name, "1")


class ProcessExecutor(Executor):
    """A local process pool (no server); the default executor.

    Parameters
    ----------
    workers
        Processes; None: every core.
    retries
        Times the pool is rebuilt and the unfinished items resubmitted after a worker died.
    """

    kind = "processes"

    def __init__(self, workers: int | None = None, *, retries: int = DEFAULT_RETRIES) -> None:
        super().__init__(workers or os.cpu_count() or 1)
        if retries < 0:
            raise ParameterError(f"ProcessExecutor: retries = {retries} must be >= 0")
        self.retries = retries
        self._pool: ProcessPoolExecutor | None = None

    def _get_pool(self) -> ProcessPoolExecutor:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(
                max_workers=self.workers, mp_context=pool_context(), initializer=_single_threaded
            )
        return self._pool

    def for_tasks(self, n_tasks: int) -> Executor:
        return SerialExecutor() if n_tasks <= 1 else self

    def _map(self, fn: Callable[[T], R], items: Sequence[T], hooks: _Hooks) -> list[R]:
        results: dict[int, R] = {}
        pending = list(range(len(items)))
        for attempt in range(self.retries + 1):
            pool = self._get_pool()
            futures: dict[int, Future[R]] = {i: pool.submit(_pinned, fn, items[i]) for i in pending}
            index = {fut: i for i, fut in futures.items()}
            for fut in as_completed(futures.values()):
                if fut.exception() is None:
                    hooks.finished(index[fut], fut.result())
            broken = False
            for i, fut in futures.items():  # item order: the first failure is deterministic
                err = fut.exception()
                if err is None:
                    results[i] = fut.result()
                elif isinstance(err, BrokenProcessPool):
                    broken = True
                else:
                    failure = _task_failed(fn, i, items[i], err)
                    if failure is err:
                        raise err
                    raise failure from err
            pending = [i for i in pending if i not in results]
            if not broken:
                break
            # A dead worker breaks the whole pool: a fresh one re-runs what did not finish.
            self.close()
            if pending and attempt < self.retries:
                logger.warning(
                    "a pool worker died; re-running %d of %d tasks (attempt %d of %d)",
                    len(pending), len(items), attempt + 2, self.retries + 1,
                )  # fmt: skip
        why = (
            f"its worker process died {self.retries + 1} times; look for a crash or the "
            "out-of-memory killer in the system log"
        )
        for i in pending:
            if hooks.on_died is None:
                raise ClusterError(
                    f"task {getattr(fn, '__qualname__', fn)} on item {i} "
                    f"({_describe(items[i])}): {why}"
                )
            results[i] = hooks.died(i, why)
        return [results[i] for i in range(len(items))]

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class DaskExecutor(Executor):
    """Tasks on a ``dask.distributed`` cluster.

    Build one with :meth:`local` or :meth:`connect` (or from a ready ``Client``).

    Parameters
    ----------
    client
        A connected ``distributed.Client``.
    cluster
        The cluster this executor started and must close (None: not ours).
    retries
        ``Client.map(..., retries=)``: re-runs of a task that raised or whose worker died.
    """

    kind = "dask"

    def __init__(self, client: Any, *, cluster: Any = None, retries: int = DEFAULT_RETRIES) -> None:
        n = len(client.scheduler_info(n_workers=-1).get("workers", {}))
        super().__init__(max(n, 1))
        if retries < 0:
            raise ParameterError(f"DaskExecutor: retries = {retries} must be >= 0")
        self.client = client
        """The ``distributed.Client``."""
        self.address: str = str(client.scheduler.address)
        """The scheduler's address."""
        self.cluster = cluster
        self.retries = retries

    @classmethod
    def local(
        cls,
        n_workers: int,
        *,
        retries: int = DEFAULT_RETRIES,
        memory_limit: str | int = "auto",
        timeout_s: float = CONNECT_TIMEOUT_S,
    ) -> DaskExecutor:
        """Start a ``LocalCluster`` of ``n_workers`` single-threaded worker processes on
        the loopback interface (no dashboard), and connect to it.

        Parameters
        ----------
        n_workers
            Worker processes (``--cluster local:N``).
        retries
            See the class.
        memory_limit
            Per worker (``"auto"``: the machine's memory shared out; bytes or ``"4GB"``).
        timeout_s
            How long to wait for the workers [s].
        """
        dist = _distributed()
        if n_workers < 1:
            raise ParameterError(f"local cluster: n_workers = {n_workers} must be >= 1")
        try:
            cluster = dist.LocalCluster(
                n_workers=n_workers,
                threads_per_worker=1,  # tasks are CPU-bound Python/numba: one per process
                processes=True,
                host=LOOPBACK,
                dashboard_address=None,
                # no dashboard; the scheduler's HTTP routes (health, metrics) on a free
                # loopback port instead of a fixed 8787 that another cluster may hold
                scheduler_kwargs={"dashboard": False, "dashboard_address": f"{LOOPBACK}:0"},
                memory_limit=memory_limit,
                silence_logs=logging.ERROR,
            )
        except Exception as err:  # distributed raises plain exceptions and timeouts
            raise ClusterError(
                f"cannot start a local Dask cluster of {n_workers} workers ({err})"
            ) from err
        try:
            client = dist.Client(cluster, timeout=timeout_s)
            client.wait_for_workers(n_workers, timeout=timeout_s)
        except Exception as err:
            cluster.close()
            raise ClusterError(
                f"the local Dask cluster's {n_workers} workers did not start within "
                f"{timeout_s:g} s ({err})"
            ) from err
        return cls(client, cluster=cluster, retries=retries)

    @classmethod
    def connect(
        cls, address: str, *, retries: int = DEFAULT_RETRIES, timeout_s: float = CONNECT_TIMEOUT_S
    ) -> DaskExecutor:
        """Connect to a running scheduler (``--scheduler tcp://HOST:PORT``).

        The workers must run the same fieldkit version and reach the store's path (a
        shared file system); the store is written by the workers.
        """
        parse_scheduler(address)
        dist = _distributed()
        try:
            client = dist.Client(address, timeout=timeout_s)
        except Exception as err:
            raise ClusterError(
                f"cannot reach the Dask scheduler at {address} within {timeout_s:g} s "
                f"({type(err).__name__}: {err}); is `dask scheduler` running there?"
            ) from err
        return cls(client, retries=retries)

    def worker_pids(self) -> dict[str, int]:
        """Process id of each worker, by worker address."""
        pids: dict[str, int] = self.client.run(os.getpid)
        return pids

    def _map(self, fn: Callable[[T], R], items: Sequence[T], hooks: _Hooks) -> list[R]:
        dist = _distributed()
        if not items:
            return []
        name = getattr(fn, "__name__", "task")
        token = uuid.uuid4().hex[:8]
        # pure=False semantics with readable keys: a second map of the same items (say, a
        # re-ingest) runs again instead of reusing the first one's results.
        futures = self.client.map(
            functools.partial(_pinned, fn), list(items),
            key=[f"{name}-{token}-{i}" for i in range(len(items))],
            retries=self.retries, pure=False,
        )  # fmt: skip
        try:
            index = {fut.key: i for i, fut in enumerate(futures)}
            died: dict[int, Any] = {}
            for fut in dist.as_completed(futures):
                i = index[fut.key]
                if fut.status == "finished":
                    hooks.finished(i, fut.result())
                elif hooks.on_died is not None and _killed(fut.exception()):
                    died[i] = hooks.died(i, f"its workers died too often ({fut.exception()})")
            out: list[R] = []
            for i, fut in enumerate(futures):
                if i in died:
                    out.append(died[i])
                    continue
                if fut.status == "error":
                    err = fut.exception()
                    failure = _task_failed(fn, i, items[i], err)
                    if failure is err:
                        raise err
                    if _killed(err):
                        raise ClusterError(
                            f"task {name} on item {i} ({_describe(items[i])}): its workers "
                            f"died too often ({err}); look for a crash or the out-of-memory "
                            "killer in the workers' logs"
                        ) from err
                    raise failure from err
                out.append(fut.result())
            return out
        finally:
            self.client.cancel(futures)

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()
            self.cluster = None

    def __repr__(self) -> str:
        return f"DaskExecutor({self.address!r}, workers={self.workers})"


def _killed(err: BaseException | None) -> bool:
    """Whether a Dask task failed because its workers died (``KilledWorker``)."""
    return type(err).__name__ == "KilledWorker"


def parse_scheduler(address: str) -> tuple[str, str, int]:
    """Split ``tcp://HOST:PORT`` (or ``tls://``) into scheme, host and port.

    Raises
    ------
    ParameterError
        Not of that form, or the port is outside 1..65535.
    """
    m = _SCHEDULER_RE.match(address.strip())
    if m is None or not 1 <= int(m.group(3)) <= 65535:
        raise ParameterError(
            f"--scheduler {address!r}: expected tcp://HOST:PORT (e.g. tcp://10.0.0.5:8786), "
            "the address `dask scheduler` prints"
        )
    return m.group(1), m.group(2), int(m.group(3))


def parse_cluster(spec: str) -> int:
    """Workers of a ``local:N`` cluster spec.

    Raises
    ------
    ParameterError
        Not ``local:N`` with N >= 1.
    """
    m = _CLUSTER_RE.match(spec.strip())
    if m is None or int(m.group(1)) < 1:
        raise ParameterError(
            f"--cluster {spec!r}: expected local:N with N >= 1 worker processes (e.g. local:2)"
        )
    return int(m.group(1))


def executor_from_options(
    scheduler: str | None = None,
    cluster: str | None = None,
    workers: int | None = None,
    *,
    default_workers: int | None = None,
    retries: int = DEFAULT_RETRIES,
) -> Executor:
    """The executor the CLI options ask for (and the Python API's ``workers=``).

    Parameters
    ----------
    scheduler
        ``tcp://HOST:PORT`` of a running Dask scheduler, or None.
    cluster
        ``local:N``: start a Dask ``LocalCluster`` of N workers (closed with the executor),
        or None.
    workers
        Without a cluster: processes of the local pool (None: every core; 1: this process).
        With ``--cluster local:N`` it may only repeat N.
    default_workers
        Processes of the local pool when ``workers`` is None, at most one per core (None:
        every core).
    retries
        Re-runs of a task whose worker died.

    Raises
    ------
    ParameterError
        Both a scheduler and a cluster, a malformed value, or workers that contradict them.
    ClusterError
        The cluster could not be started or reached.
    """
    if scheduler and cluster:
        raise ParameterError(
            f"--scheduler {scheduler!r} and --cluster {cluster!r}: give one of them "
            "(an existing cluster, or a local one to start)"
        )
    if workers is not None and workers < 1:
        raise ParameterError(f"--workers {workers}: must be >= 1")
    if scheduler:
        if workers is not None:
            raise ParameterError(
                f"--workers {workers} with --scheduler {scheduler!r}: the cluster's "
                "workers are set where the cluster is started; drop --workers"
            )
        return DaskExecutor.connect(scheduler, retries=retries)
    if cluster:
        n = parse_cluster(cluster)
        if workers is not None and workers != n:
            raise ParameterError(
                f"--workers {workers} contradicts --cluster {cluster!r}; drop --workers"
            )
        return DaskExecutor.local(n, retries=retries)
    n_local = workers
    if n_local is None and default_workers is not None:
        n_local = min(default_workers, os.cpu_count() or 1)
    if n_local == 1:
        return SerialExecutor()
    return ProcessExecutor(n_local, retries=retries)


class MapHooks(TypedDict, total=False):
    """The hooks of :meth:`Executor.map`, as keywords of :func:`map_runs`."""

    on_done: OnDone
    on_result: OnResult
    on_died: OnDied


def map_runs(
    executor: Executor | None, fn: Callable[[T], R], items: Sequence[T], **hooks: Unpack[MapHooks]
) -> list[R]:
    """``fn`` over ``items`` on ``executor`` (None: this process); results in item order.
    ``hooks`` (``on_done``, ``on_result``, ``on_died``) as for :meth:`Executor.map`."""
    return (executor or SerialExecutor()).map(fn, items, **hooks)


def _call(task: Callable[[], R]) -> R:
    """``task()``: the task of :func:`run_calls`."""
    return task()


def run_calls(executor: Executor | None, calls: Sequence[Callable[[], R]]) -> list[R]:
    """Different tasks side by side on ``executor`` (None: this process): each call a
    picklable callable of no argument (``functools.partial`` of a module-level function),
    run under :func:`task_threads` like any task; results in the order of ``calls``."""
    return map_runs(executor, _call, calls)
