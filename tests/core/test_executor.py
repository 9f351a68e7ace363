"""Executors without Dask: option parsing, result order, errors, a pool worker that dies."""

from __future__ import annotations

import functools
import os

import pytest

from fieldkit.core.errors import AnalysisError, ParameterError
from fieldkit.core.executor import (
    SINGLE_THREAD_ENV,
    ClusterError,
    DaskExecutor,
    ProcessExecutor,
    SerialExecutor,
    executor_from_options,
    map_runs,
    parse_cluster,
    parse_scheduler,
    run_calls,
)
from tests.core.executor_helpers import (
    always_die,
    die_on_one,
    die_once,
    fail_on_three,
    square_after,
    thread_env,
)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("tcp://10.0.0.5:8786", ("tcp", "10.0.0.5", 8786)),
        ("tcp://sched.example.org:1", ("tcp", "sched.example.org", 1)),
        ("tls://[::1]:8786", ("tls", "[::1]", 8786)),
    ],
)
def test_parse_scheduler(text: str, expected: tuple[str, str, int]) -> None:
    assert parse_scheduler(text) == expected


@pytest.mark.parametrize(
    "text", ["10.0.0.5:8786", "tcp://host", "http://h:80", "tcp://h:0", "tcp://h:70000"]
)
def test_parse_scheduler_rejects(text: str) -> None:
    with pytest.raises(ParameterError, match=r"expected tcp://HOST:PORT .*`dask scheduler`"):
        parse_scheduler(text)


def test_parse_cluster() -> None:
    assert parse_cluster("local:3") == 3
    for bad in ("local:0", "local", "remote:2", "local:-1"):
        with pytest.raises(ParameterError, match=r"expected local:N with N >= 1"):
            parse_cluster(bad)


def test_options_conflicts() -> None:
    with pytest.raises(ParameterError, match=r"give one of them"):
        executor_from_options("tcp://h:1", "local:2", None)
    with pytest.raises(ParameterError, match=r"--workers 2 with --scheduler .* drop --workers"):
        executor_from_options("tcp://h:1", None, 2)
    with pytest.raises(ParameterError, match=r"--workers 3 contradicts --cluster 'local:2'"):
        executor_from_options(None, "local:2", 3)
    with pytest.raises(ParameterError, match=r"--workers 0: must be >= 1"):
        executor_from_options(None, None, 0)


def test_options_local_defaults() -> None:
    with executor_from_options(None, None, 1) as ex:
        assert isinstance(ex, SerialExecutor)
    with executor_from_options(None, None, 2) as ex:
        assert isinstance(ex, ProcessExecutor)
        assert ex.workers == 2


def test_results_in_item_order() -> None:
    # The first item sleeps longest: it finishes last, and still comes back first.
    items = [(n, 0.3 if n == 0 else 0.0) for n in range(6)]
    with ProcessExecutor(2) as ex:
        assert ex.map(square_after, items) == [n * n for n in range(6)]
    assert map_runs(None, square_after, items) == [n * n for n in range(6)]


@pytest.mark.parametrize("make", [SerialExecutor, lambda: ProcessExecutor(2)])
def test_errors(make: object) -> None:
    with make() as ex:  # type: ignore[operator]
        with pytest.raises(AnalysisError, match=r"^run 3: no such channel$"):
            ex.map(fail_on_three, [1, 2, 3, 4])
        with pytest.raises(
            ClusterError, match=r"task fail_on_three on item 1 \(0\) failed with ZeroDivisionError"
        ):
            ex.map(fail_on_three, [1, 0, 3])


def test_dead_worker_is_retried(tmp_path: object) -> None:
    marker = str(tmp_path) + "/died"  # type: ignore[operator]
    with ProcessExecutor(2) as ex:
        assert ex.map(die_once, [(marker, n) for n in range(4)]) == [0, 1, 2, 3]


def test_worker_that_always_dies() -> None:
    with (
        ProcessExecutor(1, retries=1) as ex,
        pytest.raises(ClusterError, match=r"its worker process died 2 times"),
    ):
        ex.map(always_die, [7])


def test_a_dead_item_gives_its_on_died_result_and_the_map_goes_on(tmp_path: object) -> None:
    # Item 1 kills its worker every time; the other items still come back, in item order.
    marker = str(tmp_path) + "/never"  # type: ignore[operator]
    done: list[int] = []
    with ProcessExecutor(2, retries=1) as ex:
        out = ex.map(
            die_on_one,
            [(marker, n) for n in range(4)],
            on_result=lambda i, r: done.append(i),
            on_died=lambda i, why: f"item {i}: {why}",
        )
    assert out[0] == 0
    assert out[2:] == [2, 3]
    assert str(out[1]).startswith("item 1: its worker process died 2 times; look for a crash")
    assert sorted(done) == [0, 1, 2, 3]  # every item reported once


def test_one_task_of_a_pool_runs_here_and_the_calls_keep_their_order() -> None:
    pool = ProcessExecutor(4)
    assert isinstance(pool.for_tasks(1), SerialExecutor)
    assert pool.for_tasks(3) is pool
    assert (pool.workers_for(0), pool.workers_for(3), pool.workers_for(9)) == (1, 3, 4)
    calls = [functools.partial(square_after, (n, 0.0)) for n in range(3)]
    assert run_calls(None, calls) == [0, 1, 4]
    with pytest.raises(ClusterError, match=r"on item 0 \(fail_on_three\(0\)\)"):
        run_calls(SerialExecutor(), [functools.partial(fail_on_three, 0)])


def test_unreachable_scheduler() -> None:
    # Port 9 (discard) on loopback: nothing listens there in a test environment.
    with pytest.raises(ClusterError, match=r"cannot reach the Dask scheduler at tcp://127.0.0.1:9"):
        DaskExecutor.connect("tcp://127.0.0.1:9", timeout_s=1.0)


def test_pool_workers_are_single_threaded() -> None:
    # BLAS/OpenMP/numba pools of one thread per worker (unless the user set them).
    expected = [os.environ.get(name, "1") for name in SINGLE_THREAD_ENV]
    with ProcessExecutor(2) as ex:
        assert ex.map(thread_env, list(SINGLE_THREAD_ENV)) == expected
