"""Failures in their own key space, run names validated, stale temporaries removed safely."""

from __future__ import annotations

import os
import subprocess
import textwrap
import time
from pathlib import Path

import pytest

from fieldkit.core.atomic import STALE_AGE_S, TEMP_MARK, remove_stale_temps
from fieldkit.core.errors import StoreError
from fieldkit.core.run import Run, RunMeta
from fieldkit.store import RunStore, validate_run_name
from tests.store.store_helpers import dead_writer_temps, make_run, python_child


def _renamed(run: Run, **changes: object) -> Run:
    data = run.meta.to_dict()
    data.update(changes)
    return Run(meta=RunMeta.from_dict(data), data=run.data, quality=run.quality)


def test_a_failure_never_erases_a_run(tmp_path: Path) -> None:
    """A run whose id spells another file's failure key, then that file fails: the run is
    refused up front, and failures and runs never share keys."""
    store = RunStore(tmp_path / "s")
    other = "/nowhere/b.mcap"
    hostile = _renamed(make_run(0), run_id=f"failed:{other}")
    with pytest.raises(StoreError, match=r"run id 'failed:/nowhere/b\.mcap' is not valid"):
        store.put(hostile)
    store.put(make_run(1))
    store.record_failure(other, "b: bad CRC")
    store.record_failure(other, "b: bad CRC again")  # replaces its own failure only
    assert [m.run_id for m in store.runs()] == ["demo/passive/01"]
    [failure] = store.failures()
    assert (failure.source_file, failure.error) == (other, "b: bad CRC again")
    assert store.verify().complete, str(store.verify())


def test_a_run_supersedes_only_its_own_files_failure(tmp_path: Path) -> None:
    store = RunStore(tmp_path / "s")
    run = make_run(0)
    store.record_failure(run.meta.source_file, "first attempt failed")
    store.record_failure("/nowhere/other.mcap", "other failed")
    store.put(run)
    assert [f.source_file for f in store.failures()] == ["/nowhere/other.mcap"]


@pytest.mark.parametrize(
    ("value", "why"),
    [
        ("", "empty"),
        ("x" * 129, "129 characters"),
        ("a:b", "character ':'"),
        ("a\nb", r"character '\n'"),
        ("a//b", "part ''"),
        ("/a", "part ''"),
        ("a/../b", "part '..'"),
        (" a", "starts or ends with a space"),
        ("caf\u00e9", "character '\u00e9'"),
        (7, "int, not a string"),
    ],
)
def test_invalid_names_say_why(value: object, why: str) -> None:
    with pytest.raises(StoreError, match="is not valid") as err:
        validate_run_name("run id", value)
    assert why in str(err.value)
    assert "allowed" in str(err.value)


@pytest.mark.parametrize("value", ["paper-field/passive/00", "demo/afsa-bp-ts/07", "run 1"])
def test_valid_names_pass(value: str) -> None:
    assert validate_run_name("run id", value) == value


def test_run_index_beyond_int64_is_refused_before_writing(tmp_path: Path) -> None:
    store = RunStore(tmp_path / "s")
    with pytest.raises(StoreError, match="run index"):
        store.put(_renamed(make_run(0), run_index=10**30))
    assert store.verify().complete


_LIVE_WRITER = textwrap.dedent(
    """
    from tests.store.store_helpers import make_run
    from fieldkit.store import RunStore
    store = RunStore({root!r})
    for i in range({n}):
        store.put(make_run(i % 4, n=20000, seed=i, sha=f"{{i:064x}}"))
    print("done", flush=True)
    """
)


def test_cleaning_while_another_process_writes_never_breaks_it(tmp_path: Path) -> None:
    """One process keeps replacing runs while this one removes stale temporaries in a
    loop: every put of the writer succeeds, and the killed writers' leftovers go."""
    root = tmp_path / "s"
    store = RunStore(root)
    part = store.runs_dir / "campaign=demo" / "controller=passive" / "run=demo%2Fpassive%2F00"
    leftovers = dead_writer_temps(part, 3)
    for p in leftovers:
        p.write_bytes(b"half a parquet file")
    script = _LIVE_WRITER.format(root=str(root), n=60)
    proc = python_child(script, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    removed: list[Path] = []
    while proc.poll() is None:
        removed += remove_stale_temps(store.runs_dir)
        time.sleep(0.001)
    out, err = proc.communicate()
    assert proc.returncode == 0, err
    assert out.strip() == "done"
    assert sorted(removed) == sorted(leftovers)
    assert store.verify().complete, str(store.verify())


def test_unattributed_temporaries_go_only_when_old(tmp_path: Path) -> None:
    d = tmp_path / "runs"
    d.mkdir()
    young = d / f"{TEMP_MARK}0123456789ab-part-0.parquet"
    old = d / f"{TEMP_MARK}ba9876543210-part-0.parquet"
    for p in (young, old):
        p.write_bytes(b"x")
    then = time.time() - 2 * STALE_AGE_S
    os.utime(old, (then, then))
    assert remove_stale_temps(d) == [old]
    assert young.exists()
