"""Every format: write a recording built in memory, read it back, get the same bits."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from fieldkit.core.errors import ParameterError, RecordingError
from fieldkit.recording import Recording, open_recording, sniff, write_recording
from tests.recording.recording_helpers import assert_same_streams

CASES = [
    ("run.mcap", "mcap", {"compression": "zstd"}),
    ("run_lz4.mcap", "mcap", {"compression": "lz4"}),
    ("run_raw.mcap", "mcap", {"compression": "none", "chunk_size": 4096}),
    ("run.bag", "rosbag1", {}),
    ("run_sqlite", "rosbag2", {"storage": "sqlite3"}),
    ("run_mcapbag", "rosbag2", {"storage": "mcap"}),
    ("run.csv", "csv", {}),
]


@pytest.mark.parametrize(("name", "fmt", "options"), CASES, ids=[c[0] for c in CASES])
def test_round_trip(
    tmp_path: Path, small_rec: Recording, name: str, fmt: str, options: dict[str, object]
) -> None:
    path = write_recording(small_rec, tmp_path / name, format=fmt, **options)
    assert sniff(path) == fmt
    rec = open_recording(path)
    assert rec.format == fmt
    assert rec.problems == []
    assert rec.truncated_at is None
    assert rec.metadata == small_rec.metadata
    assert rec.calibration == small_rec.calibration
    # a CSV export has one clock: its log times are the stamps
    assert_same_streams(small_rec, rec, log_times=fmt != "csv")


def test_format_is_found_by_content_not_name(tmp_path: Path, small_rec: Recording) -> None:
    src = write_recording(small_rec, tmp_path / "run.mcap")
    disguised = tmp_path / "run.dat"
    shutil.copy(src, disguised)
    assert open_recording(disguised).format == "mcap"
    bag = write_recording(small_rec, tmp_path / "b2", format="rosbag2")
    db3 = next(bag.glob("*.db3"))
    assert open_recording(db3).format == "rosbag2"  # the .db3 is read as its bag
    bag = write_recording(small_rec, tmp_path / "b2m", format="rosbag2", storage="mcap")
    inner = open_recording(next(bag.glob("*.mcap")))
    assert inner.format == "rosbag2"
    assert inner.metadata == small_rec.metadata


def test_reading_never_modifies_the_source(tmp_path: Path, small_rec: Recording) -> None:
    path = write_recording(small_rec, tmp_path / "run.mcap")
    before = (path.read_bytes(), path.stat().st_mtime_ns)
    path.chmod(0o444)
    open_recording(path)
    assert (path.read_bytes(), path.stat().st_mtime_ns) == before


def test_writer_errors(tmp_path: Path, small_rec: Recording) -> None:
    with pytest.raises(ParameterError, match=r"unknown recording format 'hdf5'; valid names"):
        write_recording(small_rec, tmp_path / "x.h5", format="hdf5")
    with pytest.raises(ParameterError, match=r"give format="):
        write_recording(small_rec, tmp_path / "x.h5")
    with pytest.raises(RecordingError, match=r"unknown MCAP compression 'bz2'"):
        write_recording(small_rec, tmp_path / "x.mcap", compression="bz2")
    write_recording(small_rec, tmp_path / "b.bag")
    with pytest.raises(RecordingError, match=r"b\.bag exists already"):
        write_recording(small_rec, tmp_path / "b.bag")


def test_same_recording_same_bytes(tmp_path: Path, small_rec: Recording) -> None:
    (tmp_path / "one").mkdir()
    (tmp_path / "two").mkdir()
    for fmt, name in (("mcap", "a.mcap"), ("rosbag1", "a.bag"), ("csv", "a.csv")):
        first = write_recording(small_rec, tmp_path / "one" / name, format=fmt)
        second = write_recording(small_rec, tmp_path / "two" / name, format=fmt)
        assert first.read_bytes() == second.read_bytes(), fmt


def test_streams_to_pandas(small_rec: Recording) -> None:
    imu = small_rec.messages("/imu").to_pandas()
    assert list(imu.columns[:4]) == ["stamp_ns", "log_time_ns", "orientation.0", "orientation.1"]
    assert len(imu) == len(small_rec.messages("/imu"))
    daq = small_rec.analog().to_pandas()
    assert list(daq.columns[2:]) == list(small_rec.analog().channels)
    assert (daq["acc_fl"].to_numpy() == small_rec.analog().channel("acc_fl")).all()
    text = small_rec.summary()
    assert "/daq/analog" in text
    assert "1000.0 Hz" in text
