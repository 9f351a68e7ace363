"""Bad input: each case gives a clear error or problem naming the file and topic."""

from __future__ import annotations

import dataclasses
import struct
from pathlib import Path

import numpy as np
import pytest
from mcap.writer import CompressionType, Writer

from fieldkit.core.errors import RecordingError
from fieldkit.recording import MessageStream, Recording, open_recording, write_recording
from fieldkit.recording.mcap import MAGIC, read_mcap
from tests.recording.example import example_recording


def _records(data: bytes) -> list[tuple[int, int, int]]:
    """(opcode, start, end) of each top-level MCAP record."""
    out, pos = [], len(MAGIC)
    while pos + 9 <= len(data):
        op = data[pos]
        (length,) = struct.unpack_from("<Q", data, pos + 1)
        out.append((op, pos, pos + 9 + length))
        pos += 9 + length
    return out


def _chunks(data: bytes) -> list[tuple[int, int]]:
    return [(a, b) for op, a, b in _records(data) if op == 0x06]


def test_empty_file(tmp_path: Path) -> None:
    path = tmp_path / "empty.mcap"
    path.touch()
    with pytest.raises(RecordingError, match=r"empty\.mcap: the file is empty"):
        open_recording(path)
    with pytest.raises(RecordingError, match=r"empty\.mcap: the file is empty"):
        read_mcap(path)


def test_not_a_recording(tmp_path: Path) -> None:
    path = tmp_path / "photo.mcap"
    path.write_bytes(b"\xff\xd8\xff\xe0JFIF" + bytes(100))
    with pytest.raises(RecordingError, match=r"photo\.mcap: not a recording fieldkit reads"):
        open_recording(path)
    with pytest.raises(RecordingError, match=r"photo\.mcap: not an MCAP file"):
        read_mcap(path)
    with pytest.raises(RecordingError, match=r"nothing\.mcap: no such file"):
        open_recording(tmp_path / "nothing.mcap")


def test_bad_crc_drops_the_chunk_with_a_problem(tmp_path: Path, small_rec: Recording) -> None:
    path = write_recording(small_rec, tmp_path / "run.mcap", compression="none", chunk_size=8192)
    data = bytearray(path.read_bytes())
    start, end = _chunks(bytes(data))[2]
    data[(start + end) // 2] ^= 0x5A  # one flipped byte inside the third chunk's data
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    rec = open_recording(bad)
    crc = [p for p in rec.problems if "CRC" in p.what]
    assert len(crc) == 1
    assert crc[0].file == str(bad)
    assert f"chunk at byte {start}" in crc[0].where
    assert len(rec.analog()) < len(small_rec.analog())  # that chunk's blocks are gone
    with pytest.raises(RecordingError, match=r"bad\.mcap.*fails its CRC check"):
        open_recording(bad, strict=True)


def test_truncated_mid_chunk_keeps_the_readable_part(tmp_path: Path) -> None:
    # 1 MB chunks hold several zstd blocks (128 kB each): the blocks before the cut decode
    full_rec = example_recording(8.0, seed=5)
    path = write_recording(full_rec, tmp_path / "run.mcap", chunk_size=1 << 20)
    data = path.read_bytes()
    chunks = _chunks(data)
    start, end = chunks[1]
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: (start + end) // 2])
    rec = open_recording(cut)
    assert rec.truncated_at is not None
    assert rec.truncated_at.byte_offset == start
    assert "inside a chunk" in rec.truncated_at.what
    got, full = rec.analog(), full_rec.analog()
    n = len(got)
    np.testing.assert_array_equal(got.stamp_ns, full.stamp_ns[:n])  # a prefix of the run
    np.testing.assert_array_equal(got.volts, full.volts[:n])
    whole = read_mcap(_prefix(tmp_path, data, start))  # what the complete chunks alone give
    assert n > len(whole.analog())  # part of the cut chunk was recovered
    assert rec.truncated_at.log_time_ns is not None
    assert rec.metadata == full_rec.metadata
    assert rec.calibration == full_rec.calibration
    with pytest.raises(RecordingError, match=r"cut\.mcap: truncated at byte"):
        open_recording(cut, strict=True)


def _prefix(tmp_path: Path, data: bytes, n: int) -> Path:
    p = tmp_path / f"prefix{n}.mcap"
    p.write_bytes(data[:n])
    return p


def test_missing_topic_names_file_and_topic(tmp_path: Path, small_rec: Recording) -> None:
    rec = open_recording(write_recording(small_rec, tmp_path / "run.mcap"))
    with pytest.raises(
        RecordingError,
        match=r"run\.mcap: topic '/wheel/odom' is missing; topics held: /control/command",
    ):
        rec.stream("/wheel/odom")
    with pytest.raises(RecordingError, match=r"topic '/imu' holds sensor_msgs/msg/Imu, not analog"):
        rec.analog("/imu")


def test_unknown_schema(tmp_path: Path) -> None:
    path = tmp_path / "foreign.mcap"
    with path.open("wb") as fh:
        w = Writer(fh, compression=CompressionType.NONE)
        w.start(profile="ros2")
        w.add_metadata("run", {"run_id": "x"})
        js = w.register_schema(name="acme.Thing", encoding="jsonschema", data=b"{}")
        bad = w.register_schema(
            name="acme_msgs/msg/Gadget",
            encoding="ros2msg",
            data=b"this is not @@ a message definition ###",
        )
        c1 = w.register_channel(topic="/acme/json", message_encoding="json", schema_id=js)
        c2 = w.register_channel(topic="/acme/gadget", message_encoding="cdr", schema_id=bad)
        for i in range(3):
            w.add_message(c1, log_time=i, data=b"{}", publish_time=i)
            w.add_message(c2, log_time=i, data=b"\x00\x01\x00\x00", publish_time=i)
        w.finish()
    rec = open_recording(path)
    topics = {p.topic for p in rec.problems if "unknown schema" in p.what}
    assert topics == {"/acme/json", "/acme/gadget"}
    with pytest.raises(
        RecordingError,
        match=r"foreign\.mcap: topic '/acme/gadget' is missing "
        r"\(unknown schema: 'acme_msgs/msg/Gadget' needs",
    ):
        rec.stream("/acme/gadget")


def test_duplicate_and_backward_stamps(tmp_path: Path, small_rec: Recording) -> None:
    imu = small_rec.messages("/imu")
    stamps = imu.stamp_ns.copy()
    stamps[10] = stamps[9]  # a duplicate
    stamps[20] = stamps[18]  # back in time
    bad = dataclasses.replace(imu, stamp_ns=stamps)
    rec = dataclasses.replace(small_rec, streams={**small_rec.streams, "/imu": bad})
    back = open_recording(write_recording(rec, tmp_path / "stamps.mcap"))
    found = {p.what.split(" ", 1)[1] for p in back.problems if p.topic == "/imu"}
    assert found == {
        "duplicate header stamps",
        "non-monotonic header stamps (time goes back by up to 5.000 ms)",
    }
    assert isinstance(back.stream("/imu"), MessageStream)  # the rest is usable
    with pytest.raises(
        RecordingError, match=r"stamps\.mcap \[/imu\] at row 10.*duplicate header stamps"
    ):
        open_recording(tmp_path / "stamps.mcap", strict=True)


def test_damaged_bags_and_csv_without_sidecar(tmp_path: Path, small_rec: Recording) -> None:
    bag = tmp_path / "broken.bag"
    bag.write_bytes(b"#ROSBAG V2.0\n" + bytes(range(256)) * 4)
    with pytest.raises(RecordingError, match=r"broken\.bag: cannot read the ROS 1 bag"):
        open_recording(bag)
    b2 = write_recording(small_rec, tmp_path / "b2", format="rosbag2")
    (b2 / "metadata.yaml").write_text("rosbag2_bagfile_information: [unclosed", encoding="utf-8")
    with pytest.raises(RecordingError, match=r"b2: cannot read the ROS 2 bag"):
        open_recording(b2)
    csv = tmp_path / "logger.csv"
    csv.write_text("time,ax,ay\n0.0,1,2\n", encoding="utf-8")
    with pytest.raises(
        RecordingError,
        match=r"logger\.csv: no sidecar logger\.csv\.json; "
        r"a CSV from another logger needs a channel map",
    ):
        open_recording(csv)
