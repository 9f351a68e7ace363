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
:mod:`fieldkit.store.runstore`), so a re-run task leaves one run, not two.

Examples
--------
>>> with executor_from_options(None, "local:2", None) as ex:   # doctest: +SKIP
...     squares = map_runs(ex, pow2, [1, 2, 3])
"""

from __future__ import annotations

import abc
import contextlib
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
from typing import Any, TypeVar

from fieldkit.core.errors import FieldkitError, ParameterError

T = TypeVar("T")
R = TypeVar("R")

logger = logging.getLogger("fieldkit.cluster")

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
    """An item as an error message names it: its ``str`` (tasks' items define a short one),
    cut to 120 characters."""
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

    @abc.abstractmethod
    def map(
        self, fn: Callable[[T], R], items: Sequence[T], *, on_done: OnDone | None = None
    ) -> list[R]:
        """``[fn(item) for item in items]``, computed by the workers, each task under
        :func:`task_threads`.

        ``fn`` must be importable by the workers (a module-level function) and ``items``
        picklable. ``on_done(i)`` is called here as each item's task finishes (in the
        order they finish; a progress bar).

        Raises
        ------
        FieldkitError
            The first failed task's own error (in item order).
        ClusterError
            A task failed with another exception, or its worker died ``retries`` + 1 times.
        """

    def close(self) -> None:  # noqa: B027 - a hook: executors without workers need none
        """Release workers (a no-op for executors that hold none)."""

    def __enter__(self) -> Executor:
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

    def map(
        self, fn: Callable[[T], R], items: Sequence[T], *, on_done: OnDone | None = None
    ) -> list[R]:
        out: list[R] = []
        for i, item in enumerate(items):
            try:
                out.append(_pinned(fn, item))
            except Exception as err:
                failure = _task_failed(fn, i, item, err)
                if failure is err:
                    raise
                raise failure from err
            if on_done is not None:
                on_done(i)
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

    def map(
        self, fn: Callable[[T], R], items: Sequence[T], *, on_done: OnDone | None = None
    ) -> list[R]:
        results: dict[int, R] = {}
        pending = list(range(len(items)))
        for attempt in range(self.retries + 1):
            pool = self._get_pool()
            futures: dict[int, Future[R]] = {i: pool.submit(_pinned, fn, items[i]) for i in pending}
            index = {fut: i for i, fut in futures.items()}
            for fut in as_completed(futures.values()):
                if on_done is not None and fut.exception() is None:
                    on_done(index[fut])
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
        if pending:
            first = pending[0]
            raise ClusterError(
                f"task {getattr(fn, '__qualname__', fn)} on item {first} "
                f"({_describe(items[first])}): its worker process died "
                f"{self.retries + 1} times; look for a crash or the out-of-memory killer "
                "in the system log"
            )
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

    def map(
        self, fn: Callable[[T], R], items: Sequence[T], *, on_done: OnDone | None = None
    ) -> list[R]:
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
            for fut in dist.as_completed(futures):
                if on_done is not None and fut.status == "finished":
                    on_done(index[fut.key])
            out: list[R] = []
            for i, fut in enumerate(futures):
                if fut.status == "error":
                    err = fut.exception()
                    failure = _task_failed(fn, i, items[i], err)
                    if failure is err:
                        raise err
                    if type(err).__name__ == "KilledWorker":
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
    retries: int = DEFAULT_RETRIES,
) -> Executor:
    """The executor the CLI options ask for.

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
    if workers == 1:
        return SerialExecutor()
    return ProcessExecutor(workers, retries=retries)


def map_runs(
    executor: Executor | None,
    fn: Callable[[T], R],
    items: Sequence[T],
    *,
    on_done: OnDone | None = None,
) -> list[R]:
    """``fn`` over ``items`` on ``executor`` (None: this process); results in item order.
    ``on_done(i)`` is called here as item ``i`` finishes (see :meth:`Executor.map`)."""
    return (executor or SerialExecutor()).map(fn, items, on_done=on_done)
