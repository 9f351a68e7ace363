"""Every executor runs a task with the same thread settings, so results are bit-identical
by construction: OpenBLAS picks kernels and block orders by its thread count, and on some
processors the observer's ``scipy.linalg`` design then differs in the last bits between a
parent with several BLAS threads and single-threaded workers."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from threadpoolctl import threadpool_limits

from fieldkit.core.executor import DaskExecutor, ProcessExecutor, SerialExecutor, map_runs
from tests.core.executor_helpers import blas_threads

FIELDKIT = Path(__file__).resolve().parents[2] / "fieldkit"
TASK_THREADS = 1
"""BLAS threads every task runs with (``fieldkit.core.executor.TASK_THREADS``)."""


def test_serial_pool_and_dask_tasks_see_the_same_blas_threads(
    dask_executor: DaskExecutor,
) -> None:
    # This process with more BLAS threads than a worker: the serial executor must not
    # inherit them.
    with threadpool_limits(limits=2):
        here = SerialExecutor().map(blas_threads, [0])[0]
        default = map_runs(None, blas_threads, [0])[0]
        outside = blas_threads(0)
    with ProcessExecutor(2) as pool:
        pooled = pool.map(blas_threads, [0, 1])
    there = dask_executor.map(blas_threads, [0, 1])
    assert here, "no BLAS library is loaded"
    assert {n for _, n in here} == {TASK_THREADS}, here
    assert default == here
    assert pooled == [here, here]
    assert [sorted(x) for x in there] == [here, here]
    assert {n for _, n in outside} == {2}  # the limit holds only inside the task


def test_no_numba_kernel_is_parallel() -> None:
    # numba's thread count can change a result only through parallel kernels; fieldkit's
    # compiled loops are serial, so one numba thread in a worker and several here agree.
    offenders = [
        f"{p.relative_to(FIELDKIT.parent)}:{i}"
        for p in sorted(FIELDKIT.rglob("*.py"))
        for i, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1)
        if re.search(r"parallel\s*=\s*True|\bprange\b", line)
    ]
    assert offenders == []


@pytest.mark.parametrize("limit", [1, 2])
def test_serial_result_does_not_depend_on_this_process_threads(limit: int) -> None:
    # The same task run serially under different thread settings of this process gives
    # the same threads inside the task.
    with threadpool_limits(limits=limit):
        seen = SerialExecutor().map(blas_threads, [0])[0]
    assert {n for _, n in seen} == {TASK_THREADS}
