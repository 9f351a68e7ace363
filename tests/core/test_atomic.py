"""One atomic-write implementation (:mod:`fieldkit.core.atomic`): its options, and the
writers outside the store that use it (their temporaries carry the store's temp mark, so
:func:`~fieldkit.core.atomic.remove_stale_temps` recognises what a killed writer left)."""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pandas as pd
import pytest

from fieldkit.core import atomic
from fieldkit.core.atomic import (
    NEW_FILE_MODE,
    STORE_FILE_MODE,
    TEMP_MARK,
    atomic_path,
    atomic_write_bytes,
    parse_temp_name,
)


@pytest.fixture
def umask_002() -> Iterator[None]:
    old = os.umask(0o002)
    try:
        yield
    finally:
        os.umask(old)


def test_replaces_and_leaves_no_temporary(tmp_path: Path) -> None:
    final = tmp_path / "sub" / "out.bin"
    atomic_write_bytes(final, b"one")
    atomic_write_bytes(final, b"two", durable=False)
    assert final.read_bytes() == b"two"
    assert [p.name for p in final.parent.iterdir()] == ["out.bin"]


def test_failure_keeps_the_old_file_and_removes_the_temporary(tmp_path: Path) -> None:
    final = tmp_path / "out.bin"
    final.write_bytes(b"old")
    seen: list[Path] = []

    def write_half() -> None:
        with atomic_path(final, durable=False) as tmp:
            seen.append(tmp)
            tmp.write_bytes(b"half")
            raise RuntimeError("writer failed")

    with pytest.raises(RuntimeError):
        write_half()
    assert final.read_bytes() == b"old"
    assert not seen[0].exists()
    owner = parse_temp_name(seen[0].name)
    assert seen[0].name.startswith(TEMP_MARK)
    assert owner is not None
    assert owner.pid == os.getpid()
    assert owner.is_this_host


@pytest.mark.parametrize(("durable", "calls"), [(True, 2), (False, 0)])
def test_durable_fsyncs_file_and_directory(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, durable: bool, calls: int
) -> None:
    n: list[int] = []
    real = os.fsync

    def counting(fd: int) -> None:
        n.append(fd)
        real(fd)

    monkeypatch.setattr(os, "fsync", counting)
    atomic_write_bytes(tmp_path / "f", b"x", durable=durable)
    assert len(n) == calls


def test_mode_is_masked_by_the_umask(tmp_path: Path, umask_002: None) -> None:
    atomic_write_bytes(tmp_path / "store", b"x")
    atomic_write_bytes(tmp_path / "out", b"x", mode=NEW_FILE_MODE)
    assert (tmp_path / "store").stat().st_mode & 0o777 == STORE_FILE_MODE & ~0o002
    assert (tmp_path / "out").stat().st_mode & 0o777 == NEW_FILE_MODE & ~0o002
    # NEW_FILE_MODE is what open() gives a new file
    (tmp_path / "plain").write_bytes(b"x")
    assert (tmp_path / "plain").stat().st_mode == (tmp_path / "out").stat().st_mode


def test_uncreated_temporary_for_a_library_that_creates_its_file(tmp_path: Path) -> None:
    """``create=False``: the temporary is only named, so an exclusive create succeeds."""
    final = tmp_path / "bag.bag"
    with atomic_path(final, durable=False, create=False) as tmp:
        assert not tmp.exists()
        with tmp.open("xb") as fh:
            fh.write(b"bag")
    assert final.read_bytes() == b"bag"

    def fail_midway() -> None:
        with atomic_path(final, durable=False, create=False) as tmp:
            tmp.write_bytes(b"half")
            raise RuntimeError("writer failed")

    with pytest.raises(RuntimeError):
        fail_midway()
    assert [p.name for p in tmp_path.iterdir()] == ["bag.bag"]
    assert final.read_bytes() == b"bag"


def test_writers_outside_the_store_use_it(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A writer that fails mid-file leaves nothing; its temporary had the store's mark."""
    from fieldkit.campaign.plan import default_plan, write_plan
    from fieldkit.sim import scenario

    seen: list[Path] = []
    real = atomic.atomic_path

    @contextmanager
    def failing(final: Path, **kw: Any) -> Iterator[Path]:
        with real(final, **kw) as tmp:
            seen.append(tmp)
            yield tmp
            raise OSError("disk full")

    monkeypatch.setattr(atomic, "atomic_path", failing)  # behind atomic_write_bytes
    monkeypatch.setattr(scenario, "atomic_path", failing)
    with pytest.raises(OSError, match="disk full"):
        scenario.write_parquet_atomic(pd.DataFrame({"t": [0.0, 1.0]}), tmp_path / "a.parquet")
    with pytest.raises(OSError, match="disk full"):
        write_plan(default_plan(), tmp_path / "campaign.toml")
    assert len(seen) == 2
    assert all(p.name.startswith(TEMP_MARK) and parse_temp_name(p.name) for p in seen)
    assert list(tmp_path.iterdir()) == []
