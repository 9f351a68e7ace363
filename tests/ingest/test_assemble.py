"""Runs of several files: the manifest's errors, the merge onto the reference clock, the
alignment against the simulator's clocks, flagged failures and the batch integration."""

from __future__ import annotations

import dataclasses
import os
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from fieldkit.campaign.plan import default_plan
from fieldkit.campaign.runs import plan_runs
from fieldkit.campaign.split import write_split
from fieldkit.campaign.synth import run_one
from fieldkit.core.errors import IngestError
from fieldkit.ingest.assemble import (
    assemble,
    assembly_to_run,
    group_by_stem,
    load_manifest,
)
from fieldkit.ingest.batch import ingest_directory
from fieldkit.recording.model import Recording
from fieldkit.recording.tdms import read_tdms, write_tdms
from fieldkit.store import RunStore

RUN_S = 24.0
"""Duration of the test's split run [s]."""


@pytest.fixture(scope="module")
def split_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    """One run of :data:`RUN_S` of the default plan written as separate loggers' files."""
    plan = default_plan().with_runs(1)
    plan = dataclasses.replace(plan, runs=dataclasses.replace(plan.runs, duration_s=RUN_S))
    out = tmp_path_factory.mktemp("split")
    entry = run_one(plan, plan_runs(plan)[0], out, write=write_split)
    return out, entry


def _write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def test_the_run_is_merged_onto_the_reference_clock(split_run: tuple[Path, dict]) -> None:
    out, entry = split_run
    asm = assemble(out / entry["file"])
    rec = asm.recording
    assert {"/daq/analog", "/daq/sync", "/imu", "/control/command", "/vehicle/speed"} <= set(
        rec.streams
    )
    for fit in asm.fits:
        truth = entry["clocks"]["imu" if ".imu." in fit.file else "can"]
        assert fit.quality == "good", fit.reason
        assert abs(fit.offset_s - truth["offset_s"]) < 1e-3
        assert abs(fit.drift_ppm - truth["drift_ppm"]) < 10.0
    # the IMU's stamps land on the DAQ's samples they were taken at (every 5th, 1 kHz)
    imu = rec.messages("/imu").stamp_ns
    daq = rec.analog().stamp_ns
    assert np.max(np.abs(imu[1:] - daq[5 : 5 * imu.size : 5])) < 500_000
    run = assembly_to_run(asm)
    assert set(run.meta.extra["alignment"]) == {f.file for f in asm.fits}
    assert run.meta.run_id == entry["run_id"]
    assert not [q for q in run.quality if q.severity == "error"]
    assert run.data["speed"].mean() == pytest.approx(entry["speed_mean_mps"], rel=0.01)


def test_manifest_errors_name_the_manifest_and_key(
    split_run: tuple[Path, dict], tmp_path: Path
) -> None:
    out, entry = split_run
    text = (out / entry["file"]).read_text()
    text = text.replace('path = "', f'path = "{out}/').replace('map = "', f'map = "{out}/')
    imu = str(out / entry["files"]["imu"])
    fifo = tmp_path / "x.fifo"
    os.mkfifo(fifo)
    cases = [
        ("bad-key", text.replace('role = "imu"', 'role = "imu"\nrate = 2'),
         r"bad-key\.run\.toml \[files\.imu\] has unknown key 'rate'"),
        ("gone", text.replace(".imu.mcap", ".missing.mcap"),
         r"gone\.run\.toml \[files\.imu\] path: .* does not exist"),
        ("top", text + "\n[extra]\nx = 1\n", r"top\.run\.toml has unknown table 'extra'"),
        ("noref", text.replace('reference = "daq"\n', "").replace('role = "daq"', 'role = "other"'),
         r"noref\.run\.toml: 0 reference files"),
        ("badref", text.replace('reference = "daq"', 'reference = "gps"'),
         r"badref\.run\.toml \[run\] reference = 'gps' names no file"),
        ("fifo", text.replace(imu, str(fifo)),
         r"fifo\.run\.toml \[files\.imu\] path: .* is not a regular file \(a FIFO\)"),
        ("type", text.replace("[run]", '[run]\nrun_index = "3"'),
         r"type\.run\.toml \[run\] run_index must be an integer"),
    ]  # fmt: skip
    for name, body, pattern in cases:
        path = _write(tmp_path / f"{name}.run.toml", body)
        with pytest.raises(IngestError, match=pattern) as info:
            load_manifest(path)
        assert "\n" not in str(info.value)


def test_a_topic_in_two_files_is_an_error_naming_both(split_run: tuple[Path, dict]) -> None:
    out, entry = split_run
    stem = entry["run_id"].rsplit("/", 2)[1] + "-" + entry["run_id"].rsplit("/", 1)[1]
    shutil.copy(out / f"{stem}.imu.mcap", out / "twin.mcap")
    text = (out / entry["file"]).read_text() + '\n[files.twin]\npath = "twin.mcap"\nrole = "imu"\n'
    dup = _write(out / "dup.run.toml", text)
    try:
        with pytest.raises(
            IngestError, match=r"topic '/imu' is in both .*imu\.mcap and .*twin\.mcap"
        ):
            assemble(dup)
    finally:
        dup.unlink()
        (out / "twin.mcap").unlink()


def _no_pulses(out: Path, entry: dict[str, Any], where: Path) -> Path:
    """The run with a DAQ file whose sync channel never pulses."""
    where.mkdir()
    stem = Path(entry["file"]).name.split(".", 1)[0]
    for f in out.iterdir():
        if f.name.startswith(stem) or f.name in ("can.toml", "sprayer.dbc"):
            shutil.copy(f, where / f.name)
    daq = read_tdms(where / f"{stem}.daq.tdms")
    sync = daq.analog("/daq/sync")
    streams = {**daq.streams, "/daq/sync": dataclasses.replace(sync, volts=sync.volts * 0)}
    write_tdms(Recording(daq.metadata, daq.calibration, streams), where / f"{stem}.daq.tdms")
    return where / entry["file"]


def test_a_failed_alignment_is_a_flagged_unusable_run(
    split_run: tuple[Path, dict], tmp_path: Path
) -> None:
    out, entry = split_run
    manifest = _no_pulses(out, entry, tmp_path / "nopulse")
    store = RunStore(tmp_path / "store")
    batch = ingest_directory(manifest.parent, store, workers=1, progress=False)
    assert [r.status for r in batch.reports] == ["ok"]  # one run, not three files
    (report,) = batch.reports
    assert not report.usable
    errors = [q for q in report.flags if q.severity == "error"]
    assert [q.code for q in errors] == ["alignment"]
    assert "0 sync pulses" in errors[0].message
    assert ".can.blf" in errors[0].message
    run = store.get(report.run_id)
    (can,) = [v for k, v in run.meta.extra["alignment"].items() if k.endswith(".can.blf")]
    assert can["quality"] == "failed"
    assert "pulses" in can["reason"]


def test_batch_ingests_a_manifest_once_and_skips_it_unchanged(
    split_run: tuple[Path, dict], tmp_path: Path
) -> None:
    out, _ = split_run
    store = RunStore(tmp_path / "store")
    first = ingest_directory(out, store, workers=1, progress=False)
    assert [(Path(r.source).name, r.status) for r in first.reports] == [
        ("passive-00.run.toml", "ok")
    ]
    again = ingest_directory(out, store, workers=1, progress=False)
    assert [r.status for r in again.reports] == ["skipped"]
    manifest = out / "passive-00.run.toml"
    original = manifest.read_text()
    try:
        manifest.write_text(original.replace("latency_s = 0.0003", "latency_s = 0.0002"))
        changed = ingest_directory(out, store, workers=1, progress=False)
        assert [r.status for r in changed.reports] == ["ok"]
    finally:
        manifest.write_text(original)


def test_files_of_one_stem_without_a_manifest_make_one_run(
    split_run: tuple[Path, dict], tmp_path: Path
) -> None:
    out, entry = split_run
    stem = Path(entry["file"]).name.split(".", 1)[0]
    d = tmp_path / "loose"
    d.mkdir()
    for f in out.glob(f"{stem}.*"):
        if not f.name.endswith(".run.toml"):
            shutil.copy(f, d / f.name)
    twice = [Path("/x/run.mcap"), Path("/x/run.tdms")]  # one run in two formats: not grouped
    assert group_by_stem(twice) == ([], twice)
    runs, alone = group_by_stem(sorted(d.iterdir()))
    assert alone == []
    assert len(runs) == 1
    assert {f.role: f.method for f in runs[0].files} == {
        "daq": "reference",
        "imu": "xcorr",
        "can": "sync",
    }
    store = RunStore(tmp_path / "store")
    batch = ingest_directory(d, store, out / "can.toml", workers=1, progress=False)
    (report,) = batch.reports
    assert report.status == "ok", report
    assert report.usable, report
    assert len(store.get(report.run_id).meta.extra["alignment"]) == 2


def test_a_bad_manifest_never_stops_the_batch(split_run: tuple[Path, dict], tmp_path: Path) -> None:
    out, entry = split_run
    d = tmp_path / "two"
    d.mkdir()
    for f in out.iterdir():
        if f.is_file():
            shutil.copy(f, d / f.name)
    (d / "zz-broken.run.toml").write_text('[run]\nreference = "daq"\nspeed = 3\n')
    batch = ingest_directory(d, RunStore(tmp_path / "store"), workers=1, progress=False)
    assert [(Path(r.source).name, r.status) for r in batch.reports] == [
        (Path(entry["file"]).name, "ok"),
        ("zz-broken.run.toml", "failed"),
    ]
    assert "zz-broken.run.toml [run] has unknown key 'speed'" in batch.reports[1].error


# --- hostile runs, in a child under a memory cap ------------------------------------------
PEAK_BOUND_BYTES = 2 * 1024**3
"""Peak resident memory a hostile split run may cost the ingesting child [bytes]."""


def _copy_run(out: Path, d: Path) -> None:
    d.mkdir()
    for f in out.iterdir():
        if f.is_file():
            shutil.copy(f, d / f.name)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_hostile_manifests_fail_alone_in_bounded_time_and_memory(
    split_run: tuple[Path, dict], tmp_path: Path
) -> None:
    """A manifest naming a FIFO or /dev/zero, one past the size limit, one nested a
    hundred thousand tables deep, and a run whose DAQ and CAN files are cut short: each is
    one line naming its manifest or file, and the good run is still stored."""
    from fieldkit.ingest.assemble import MANIFEST_MAX_BYTES
    from tests.hostile import fieldkit_capped

    out, entry = split_run
    d = tmp_path / "trial"
    _copy_run(out, d)
    good = Path(entry["file"]).name
    text = (d / good).read_text(encoding="utf-8")
    daq = next(p.name for p in d.iterdir() if p.name.endswith(".daq.tdms"))
    os.mkfifo(d / "pipe.daq.tdms")
    (d / "a-fifo.run.toml").write_text(text.replace(daq, "pipe.daq.tdms"), encoding="utf-8")
    (d / "zero.daq.tdms").symlink_to("/dev/zero")
    (d / "b-zero.run.toml").write_text(text.replace(daq, "zero.daq.tdms"), encoding="utf-8")
    (d / "c-huge.run.toml").write_bytes(b"#" * (MANIFEST_MAX_BYTES + 1))
    (d / "d-deep.run.toml").write_text("a = " + "[" * 100_000 + "]" * 100_000, encoding="utf-8")
    result = fieldkit_capped(
        "ingest", d, "--store", tmp_path / "store", "--workers", "1", timeout_s=150.0
    )
    result.assert_clean_failure()
    assert result.peak_rss_bytes < PEAK_BOUND_BYTES, result.peak_rss_bytes
    assert result.returncode == 1, result.stdout + result.stderr
    out_text = result.stdout + result.stderr
    for name in ("a-fifo.run.toml", "b-zero.run.toml", "c-huge.run.toml", "d-deep.run.toml"):
        lines = [ln for ln in out_text.splitlines() if name in ln and "failed" in ln]
        assert lines, (name, out_text)
    assert "not a regular file" in out_text
    stored = RunStore(tmp_path / "store").runs()
    assert [Path(m.source_file).name for m in stored] == [good], out_text

    # the DAQ's and the CAN logger's files cut in half: the readable part is the run
    cut = tmp_path / "cut"
    _copy_run(out, cut)
    for f in cut.iterdir():
        if f.name.endswith((".daq.tdms", ".can.blf")):
            f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])
    result = fieldkit_capped(
        "ingest", cut, "--store", tmp_path / "cut-store", "--workers", "1", timeout_s=150.0
    )
    result.assert_clean_failure()
    assert result.peak_rss_bytes < PEAK_BOUND_BYTES, result.peak_rss_bytes
    (meta,) = RunStore(tmp_path / "cut-store").runs()
    run = RunStore(tmp_path / "cut-store").get(meta.run_id)
    assert {q.code for q in run.quality} >= {"truncated"}, run.quality
    assert 0.3 * RUN_S < run.data["t"].iloc[-1] < 0.7 * RUN_S
