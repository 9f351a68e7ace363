"""The CLI where a newcomer meets it first: unwritable outputs, a full disk, an empty
folder, exit statuses, a short campaign's spectra, a preset's road, the written file."""

from __future__ import annotations

import json
import os
import shutil
import stat
import subprocess
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from fieldkit.cli import main
from tests.hostile import fieldkit_capped

REPO = Path(__file__).resolve().parents[2]
SAMPLE = REPO / "recordings" / "sample"
MISSING = "/proc/none"
"""A folder that cannot be created, for root too (procfs takes no new entries)."""


def _one_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


# --- item 3: outputs that cannot be written --------------------------------------------
UNWRITABLE = [
    ["simulate", "--duration", "1", "--out", f"{MISSING}/a.parquet"],
    ["road", "--duration", "1", "--out", f"{MISSING}/road.parquet"],
    ["road", "--duration", "1", "--out", "/proc/version"],  # an existing read-only target
    ["study", "table3", "--out", f"{MISSING}/t3.csv"],
    ["study", "fig8", "--seeds", "1", "--out", f"{MISSING}/fig8.json"],
    ["train", "--out", f"{MISSING}/model.json"],
    ["report", str(SAMPLE), "--out", f"{MISSING}/report"],
    ["ingest", str(SAMPLE), "--store", f"{MISSING}/store"],
    ["campaign", "simulate", "--out", f"{MISSING}/campaign", "--runs", "1"],
    ["campaign", "sample", f"{MISSING}/sample"],
    ["demo", "--root", MISSING],
]


@pytest.mark.parametrize("argv", UNWRITABLE, ids=lambda a: " ".join(a[:2]))
def test_an_unwritable_output_is_one_line_before_any_work(
    argv: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 1
    line = _one_line(capsys.readouterr().err)
    assert line.startswith("fieldkit ")
    assert ": error: " in line
    assert "/proc" in line  # names the path
    assert "no such file or folder" in line or "read-only" in line or "denied" in line


def test_a_missing_output_folder_is_one_line_in_a_real_process(tmp_path: Path) -> None:
    done = fieldkit_capped("simulate", "--duration", "1", "--out", f"{MISSING}/a.parquet")
    done.assert_clean_failure()
    assert done.returncode == 1
    line = _one_line(done.stderr)
    assert f"--out {MISSING}/a.parquet" in line
    assert "check the path or create the folder first" in line


def test_an_output_that_is_a_folder_or_under_a_file_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["simulate", "--duration", "1", "--out", str(tmp_path)]) == 1
    assert "is a folder; give a file name" in _one_line(capsys.readouterr().err)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["report", str(SAMPLE), "--out", str(blocker / "r")]) == 1
    assert "is a file, so no folder can be created under it" in capsys.readouterr().err


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes read-only files")
def test_a_read_only_target_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    target = tmp_path / "a.parquet"
    target.write_bytes(b"")
    target.chmod(0o444)
    assert main(["simulate", "--duration", "1", "--out", str(target)]) == 1
    assert "is read-only" in _one_line(capsys.readouterr().err)


@pytest.mark.skipif(
    not (Path("/dev/full").exists() and stat.S_ISCHR(os.stat("/dev/full").st_mode)),
    reason="no /dev/full device",
)
@pytest.mark.parametrize("command", ["simulate", "road"])
def test_a_full_disk_is_one_line_and_leaves_the_device_alone(command: str, tmp_path: Path) -> None:
    # through a link: a writer that renamed over its target would replace the link only
    target = tmp_path / "full.parquet"
    target.symlink_to("/dev/full")
    done = fieldkit_capped(command, "--duration", "1", "--out", target)
    done.assert_clean_failure()
    assert done.returncode == 1
    line = _one_line(done.stderr)
    assert "no space left on the device; free space or write elsewhere" in line
    assert str(target) in line or "/dev/full" in line
    # written in place: the device is never renamed over or deleted
    assert target.is_symlink()
    assert stat.S_ISCHR(os.stat("/dev/full").st_mode)


@pytest.fixture
def full_folder(tmp_path: Path) -> Iterator[Path]:
    """A folder on a 64 KiB tmpfs (root only; skipped where it cannot be mounted)."""
    folder = tmp_path / "tiny"
    folder.mkdir()
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(folder)],
        capture_output=True,
        check=False,
    )
    if done.returncode != 0:
        pytest.skip("cannot mount a tmpfs here")
    try:
        yield folder
    finally:
        subprocess.run(["umount", str(folder)], check=False)


@pytest.mark.parametrize(
    "argv",
    [["simulate", "--duration", "2", "--out", "{}/a.parquet"], ["campaign", "sample", "{}/s"]],
    ids=["simulate", "campaign sample"],
)
def test_a_full_file_system_is_one_line(argv: list[str], full_folder: Path) -> None:
    done = fieldkit_capped(*(a.format(full_folder) for a in argv))
    done.assert_clean_failure()
    assert done.returncode == 1
    line = _one_line(done.stderr)
    assert "no space left on" in line.lower()
    assert str(full_folder) in line


def test_a_fifo_is_refused_where_the_file_is_replaced_atomically(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    fifo = tmp_path / "model.json"
    os.mkfifo(fifo)
    assert main(["train", "--out", str(fifo)]) == 1
    assert f"--out {fifo}: is not a regular file" in _one_line(capsys.readouterr().err)
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)


@pytest.mark.parametrize(
    ("kind", "needle"),
    [
        ("fifo", "is not a regular file (a FIFO)"),
        ("device", "is not a regular file (a character device)"),
        ("huge", "bytes allowed for it"),
        ("binary", "is not UTF-8 text"),
        ("deep", "cannot read controller file"),
    ],
)
@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", "--duration", "1", "--controller", "{}"],
        ["study", "table4", "--seeds", "1", "--controllers", "{}"],
    ],
)
def test_a_hostile_controller_file_is_refused_unread(
    kind: str, needle: str, argv: list[str], tmp_path: Path
) -> None:
    """A controller file named on the command line is read only if it is a regular file of
    bounded size: a FIFO or a device would block or never end, a huge file would fill
    memory, nested brackets would exhaust the parser's stack."""
    model = tmp_path / "model.json"
    if kind == "fifo":
        os.mkfifo(model)
    elif kind == "device":
        model.symlink_to("/dev/zero")
    elif kind == "huge":
        with model.open("wb") as f:
            f.truncate(64 * 1024**2)  # sparse: 64 MiB of zeros, above the 16 MiB limit
    elif kind == "binary":
        model.write_bytes(bytes(range(128, 256)))
    else:
        model.write_text("[" * 200_000)
    done = fieldkit_capped(*(a.format(model) for a in argv), timeout_s=120)
    done.assert_clean_failure()
    assert done.returncode == 1
    line = _one_line(done.stderr)
    assert needle in line
    assert str(model) in line


# --- item 3: exit statuses and what ingest finds ----------------------------------------
def test_ingest_of_an_empty_folder_is_a_usage_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "notes.txt").write_text("no recordings here")
    assert main(["ingest", str(empty), "--store", str(tmp_path / "s")]) == 2
    line = _one_line(capsys.readouterr().err)
    assert f"{empty}: no recordings found" in line
    assert main(["report", str(empty), "--out", str(tmp_path / "r")]) == 2
    assert "no recordings found" in capsys.readouterr().err


def test_ingest_exits_1_however_many_recordings_failed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    campaign = tmp_path / "campaign"
    campaign.mkdir()
    shutil.copy(SAMPLE / "passive-00.mcap", campaign / "passive-00.mcap")
    for name in ("broken-a.mcap", "broken-b.mcap"):
        (campaign / name).write_bytes(b"this is not an MCAP file")
    # two failures: 1 (some recordings failed), never 2 (the usage-error status)
    assert main(["ingest", str(campaign), "--store", str(tmp_path / "s"), "--workers", "1"]) == 1
    assert "2 failed" in capsys.readouterr().out


def test_a_foreign_csv_points_to_the_channel_map_option(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = tmp_path / "foreign"
    folder.mkdir()
    (folder / "run.csv").write_text("t,ax\n0.0,0.1\n0.005,0.2\n")
    assert main(["ingest", str(folder), "--store", str(tmp_path / "s"), "--workers", "1"]) == 1
    out = capsys.readouterr().out
    assert "fieldkit ingest DIR --store STORE --channel-map MAP.toml" in out
    assert "open_recording" not in out


# --- item 5: the committed sample's spectra ---------------------------------------------
def test_report_psd_segment_longer_than_the_runs_names_the_option(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["report", str(SAMPLE), "--out", str(tmp_path / "r"), "--workers", "1"]
    assert main([*argv, "--psd-segment", "10"]) == 1
    line = _one_line(capsys.readouterr().err)
    assert "shorter than one PSD segment" in line
    assert "--psd-segment" in line
    assert "WelchSettings" not in line


@pytest.mark.slow
def test_report_of_the_committed_sample_states_the_shortened_segment(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "r"
    assert main(["report", str(SAMPLE), "--out", str(out), "--workers", "1"]) == 0
    html = (out / "report.html").read_text()
    assert "shortened from 10 s to fit the 8 s signal" in html
    assert "resolution df 0.391 Hz" in html


# --- item 6: a preset carries its road ---------------------------------------------------
@pytest.mark.parametrize("preset", ["paper", "ordinary"])
def test_road_writes_the_road_simulate_drives_for_the_same_preset(
    preset: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    road, run = tmp_path / "road.parquet", tmp_path / "run.parquet"
    common = ["--duration", "2", "--seed", "4", "--preset", preset]
    assert main(["road", *common, "--out", str(road)]) == 0
    assert main(["simulate", "--road", "class-d", *common, "--out", str(run)]) == 0
    wheels = ["q_fl", "q_fr", "q_rl", "q_rr"]
    np.testing.assert_array_equal(
        pd.read_parquet(road)[wheels].to_numpy(), pd.read_parquet(run)[wheels].to_numpy()
    )
    expected = "paper" if preset == "paper" else "iso"
    assert f"convention={expected}" in capsys.readouterr().out


# --- item 7: the written file -------------------------------------------------------------
def test_simulate_writes_the_results_exact_values_readable_by_everyone(
    tmp_path: Path,
) -> None:
    from fieldkit.sim.scenario import run_simulation

    out = tmp_path / "run.parquet"
    argv = ["simulate", "--duration", "1", "--seed", "2", "--controller", "skyhook"]
    assert main([*argv, "--actuator", "ideal", "--out", str(out)]) == 0
    res = run_simulation(
        road="class-d", duration_s=1.0, seed=2, controller="skyhook", actuator="ideal"
    ).result
    table = pq.read_table(out)
    # bit for bit the (n, 4) properties the library computes
    for prop, prefix in (
        (res.deflection_m, "defl"),
        (res.deflection_rate_mps, "defl_rate"),
        (res.actuator_power_w, "act_power"),
        (res.chamber_pressure_pa, "pressure"),
        (res.hydraulic_power_w, "hyd_power"),
        (res.valve_voltage_v, "valve_cmd"),
    ):
        for i, c in enumerate(("fl", "fr", "rl", "rr")):
            assert table.column(f"{prefix}_{c}").to_numpy().tobytes() == prop[:, i].tobytes()
    assert table.column("body_acc").to_numpy().tobytes() == res.acc[:, 0].tobytes()
    frame = pd.read_parquet(out)
    assert frame.attrs["units"]["body_acc"] == "m/s^2"
    assert list(frame.columns) == list(res.to_pandas().columns)
    # an ordinary new file: the permissions the umask gives, not a private temporary's
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(out.stat().st_mode) == 0o666 & ~umask
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
    json.dumps(frame.attrs)  # the attributes survive as plain JSON
