"""Fixtures shared by several test folders: the committed sample recordings and a Dask
LocalCluster of 2 worker processes on 127.0.0.1 (always closed).

Every tests folder is a package, so pytest's default import mode puts the repository root
on ``sys.path`` and test modules import their helpers as ``tests.<folder>.<module>``.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import pytest

from tests.dask_helpers import SHORT_TIMEOUTS

if TYPE_CHECKING:
    from fieldkit.core.executor import DaskExecutor

REPO = Path(__file__).resolve().parents[1]
SAMPLE_DIR = REPO / "recordings" / "sample"


@pytest.fixture(scope="session")
def sample_recordings() -> list[Path]:
    """The six sample recordings (a truncated and a dropout one among them)."""
    paths = sorted(SAMPLE_DIR.glob("*.mcap"))
    assert len(paths) == 6, f"expected 6 sample recordings in {SAMPLE_DIR}"
    return paths


@pytest.fixture(scope="module")
def dask_executor() -> Iterator[DaskExecutor]:
    """A LocalCluster with 2 single-threaded worker processes, closed after the module
    (Dask is imported here: the other folders' sessions do not load it)."""
    import dask
    import distributed  # noqa: F401 - loads its config defaults before dask.config.set

    from fieldkit.core.executor import DaskExecutor

    with dask.config.set(SHORT_TIMEOUTS), DaskExecutor.local(2, timeout_s=30.0) as ex:
        yield ex
