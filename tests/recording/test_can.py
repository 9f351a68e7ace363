"""CAN logs (BLF, ASC) read with python-can and decoded with cantools against a DBC.

Logs are written two ways: by python-can's own writers from frames cantools encodes (an
independent writer) and by :func:`fieldkit.recording.can.write_can_log`. Decoded values are
checked against cantools' decode of the same frames and against the values encoded (within
half the DBC's resolution).
"""

from __future__ import annotations

import os
import struct
import zlib
from pathlib import Path
from typing import Any

import can
import cantools
import numpy as np
import pytest

from fieldkit.core.errors import RecordingError
from fieldkit.ingest.batch import RECORDING_SUFFIXES
from fieldkit.recording import open_recording
from fieldkit.recording.can import (
    EXTENDED_FLAG,
    FRAMES_TOPIC,
    SPRAYER_DBC,
    decode_frames,
    read_can_log,
    write_can_log,
)
from fieldkit.recording.channelmap import ChannelMap
from fieldkit.recording.model import MessageStream
from fieldkit.recording.reader import sniff
from tests.hostile import python_capped

DB: Any = cantools.database.load_file(str(SPRAYER_DBC))
GS = DB.get_message_by_name("GroundSpeed")
GT = DB.get_message_by_name("GnssTime")
SPEED_LSB_KMH = GS.get_signal_by_name("speed").scale
T0_NS = 1_765_965_363_123_456_789
"""A wall-clock start (2025-12-17) [ns since the Unix epoch]."""


def _streams(seed: int, n: int = 600, t0_ns: int = T0_NS) -> dict[str, MessageStream]:
    """Ground speed at 10 Hz and GNSS time at 1 Hz, 5 ms after each whole second."""
    rng = np.random.default_rng(seed)
    t = t0_ns + np.arange(n, dtype=np.int64) * 100_000_000 + rng.integers(0, 2000, n) * 1000
    speed = np.clip(12.0 + np.cumsum(rng.normal(0.0, 0.2, n)), 0.0, 250.0)
    m = n // 10
    tg = t0_ns + 5_000_000 + np.arange(m, dtype=np.int64) * 1_000_000_000
    return {
        "/can/GroundSpeed": MessageStream(
            "/can/GroundSpeed",
            "dbc/GroundSpeed",
            t,
            t.copy(),
            {"speed": speed, "counter": (np.arange(n) % 16).astype(float)},
        ),
        "/can/GnssTime": MessageStream(
            "/can/GnssTime",
            "dbc/GnssTime",
            tg,
            tg.copy(),
            {
                "tow_s": 345_600.0 + np.arange(m),
                "week": np.full(m, 2397.0),
                "counter": (np.arange(m) % 256).astype(float),
            },
        ),
    }


def _frames(streams: dict[str, MessageStream]) -> list[can.Message]:
    """The streams as python-can frames encoded by cantools, in time order."""
    out = []
    for topic, s in streams.items():
        msg = DB.get_message_by_name(topic.removeprefix("/can/"))
        for i in range(len(s)):
            values = {k: float(v[i]) for k, v in s.fields.items()}
            out.append(
                can.Message(
                    timestamp=int(s.log_time_ns[i]) / 1e9,
                    arbitration_id=msg.frame_id,
                    is_extended_id=msg.is_extended_frame,
                    data=msg.encode(values),
                    channel=0,
                )
            )
    return sorted(out, key=lambda m: m.timestamp)


def _write_with_python_can(path: Path, frames: list[can.Message]) -> None:
    writer = can.BLFWriter(path) if path.suffix == ".blf" else can.ASCWriter(path)
    for m in frames:
        writer.on_message_received(m)
    writer.stop()


def _check_decoded(rec: Any, streams: dict[str, MessageStream], frames: list[can.Message]) -> None:
    """Decoded streams equal cantools' decode of the frames and the values encoded."""
    for topic, s in streams.items():
        got = rec.messages(topic)
        msg = DB.get_message_by_name(topic.removeprefix("/can/"))
        mine = [f for f in frames if f.arbitration_id == msg.frame_id]
        assert len(got) == len(s) == len(mine)
        for name, want in s.fields.items():
            theirs = np.array([msg.decode(f.data)[name] for f in mine], dtype=float)
            np.testing.assert_array_equal(got[name], theirs)
            lsb = msg.get_signal_by_name(name).scale
            np.testing.assert_allclose(got[name], want, rtol=0, atol=lsb / 2 + 1e-9)
        assert got.msgtype == "dbc/" + msg.name
        assert got.units == {g.name: g.unit for g in msg.signals if g.unit}


@pytest.mark.parametrize("suffix", [".blf", ".asc"])
def test_log_written_by_python_can_decodes_as_cantools_does(tmp_path: Path, suffix: str) -> None:
    streams = _streams(1)
    frames = _frames(streams)
    path = tmp_path / f"bus{suffix}"
    _write_with_python_can(path, frames)
    rec = read_can_log(path, dbc=SPRAYER_DBC)
    assert rec.format == suffix[1:]
    assert not rec.problems
    assert rec.truncated_at is None
    _check_decoded(rec, streams, frames)
    t = rec.messages("/can/GroundSpeed").log_time_ns
    want = streams["/can/GroundSpeed"].log_time_ns
    # relative times to the microsecond; absolute ones to the millisecond python-can's ASC
    # writer keeps of the first frame's time
    np.testing.assert_allclose((t - t[0]).astype(float), (want - want[0]).astype(float), atol=1e3)
    assert np.max(np.abs(t - want)) < 1_000_000


@pytest.mark.parametrize("suffix", [".blf", ".asc"])
def test_write_can_log_round_trip(tmp_path: Path, suffix: str) -> None:
    streams = _streams(2)
    path = tmp_path / f"bus{suffix}"
    write_can_log(path, streams, SPRAYER_DBC)
    assert [p.name for p in tmp_path.iterdir()] == [path.name]  # no temporary left
    rec = read_can_log(path, dbc=SPRAYER_DBC)
    assert not rec.problems
    assert rec.truncated_at is None
    frames = list(can.LogReader(path))  # python-can's own reader of the same file
    _check_decoded(rec, streams, frames)
    for topic, s in streams.items():
        assert np.max(np.abs(rec.messages(topic).log_time_ns - s.log_time_ns)) < 1000  # 1 us
    first_ns = min(int(s.log_time_ns[0]) for s in streams.values())
    assert rec.metadata["start_time_ns"] == first_ns // 1_000_000 * 1_000_000


def test_times_before_1990_are_kept_relative(tmp_path: Path) -> None:
    streams = _streams(3, t0_ns=12_345_678)
    for suffix in (".blf", ".asc"):
        path = tmp_path / f"sim{suffix}"
        write_can_log(path, streams, SPRAYER_DBC)
        rec = read_can_log(path, dbc=SPRAYER_DBC)
        got = rec.messages("/can/GnssTime").log_time_ns
        assert np.max(np.abs(got - streams["/can/GnssTime"].log_time_ns)) < 1000, suffix
        assert "start_time_ns" not in rec.metadata


def test_write_can_log_is_deterministic(tmp_path: Path) -> None:
    for suffix in (".blf", ".asc"):
        a, b = tmp_path / f"a{suffix}", tmp_path / f"b{suffix}"
        write_can_log(a, _streams(4), SPRAYER_DBC)
        write_can_log(b, _streams(4), SPRAYER_DBC)
        assert a.read_bytes() == b.read_bytes(), suffix


@pytest.mark.parametrize("suffix", [".blf", ".asc"])
def test_without_dbc_the_raw_frames(tmp_path: Path, suffix: str) -> None:
    frames = _frames(_streams(5))
    frames.insert(3, can.Message(timestamp=frames[3].timestamp, arbitration_id=0x123, data=b"ab"))
    fd = bytes(range(64))  # a CAN FD frame of the longest payload
    frames.insert(
        5, can.Message(timestamp=frames[5].timestamp, arbitration_id=0x7E, data=fd, is_fd=True)
    )
    path = tmp_path / f"raw{suffix}"
    _write_with_python_can(path, frames)
    raw = read_can_log(path).messages(FRAMES_TOPIC)
    assert raw.msgtype == "can/frames"
    assert len(raw) == len(frames)
    for k, m in enumerate(frames):
        flag = EXTENDED_FLAG if m.is_extended_id else 0
        assert raw["arbitration_id"][k] == m.arbitration_id | flag
        assert raw["dlc"][k] == len(m.data)
        assert bytes(raw["data"][k, : len(m.data)]) == bytes(m.data)
        assert not raw["data"][k, len(m.data) :].any()
    assert raw["data"].shape == (len(frames), 64)


def test_decode_frames_counts_unknown_ids_and_short_frames(tmp_path: Path) -> None:
    frames = _frames(_streams(6, n=100))
    frames.append(can.Message(timestamp=frames[-1].timestamp + 0.01, arbitration_id=0x7FF))
    frames.append(
        can.Message(
            timestamp=frames[-1].timestamp + 0.01,
            arbitration_id=GS.frame_id,
            is_extended_id=True,
            data=b"\x01\x02",
        )
    )
    path = tmp_path / "mixed.asc"
    _write_with_python_can(path, frames)
    rec = read_can_log(path, dbc=SPRAYER_DBC)
    text = " | ".join(str(p) for p in rec.problems)
    assert "1 frames with 1 CAN ids not in DBC" in text
    assert "0x7FF" in text
    assert "1 frames of GroundSpeed (0x18FEF127) are shorter than its 8 bytes" in text
    assert len(rec.messages("/can/GroundSpeed")) == 100


def test_decode_frames_takes_ids_with_the_mdf_extended_flag() -> None:
    payload = GS.encode({"speed": 20.0, "counter": 1})
    data = np.zeros((2, 64), dtype=np.uint8)
    data[:, :8] = np.frombuffer(payload, dtype=np.uint8)
    ids = np.array([GS.frame_id, GS.frame_id | EXTENDED_FLAG], dtype=np.int64)
    out = decode_frames(
        np.array([0, 1], dtype=np.int64), ids, data, np.array([8, 8]), SPRAYER_DBC, source="x"
    )
    np.testing.assert_array_equal(out["/can/GroundSpeed"]["speed"], [20.0, 20.0])


def test_dbc_that_matches_no_frame_is_one_line(tmp_path: Path) -> None:
    other = tmp_path / "other.dbc"
    other.write_text(
        'VERSION ""\n\nBU_: A\n\nBO_ 256 Engine: 8 A\n SG_ rpm : 0|16@1+ (1,0) [0|65535] "rpm" A\n'
    )
    path = tmp_path / "bus.blf"
    write_can_log(path, _streams(7, n=50), SPRAYER_DBC)
    with pytest.raises(RecordingError) as err:
        read_can_log(path, dbc=other)
    line = str(err.value)
    assert "\n" not in line
    for part in ("bus.blf", "other.dbc", "0x18FEF127", "0x100", "give the DBC"):
        assert part in line, line


@pytest.mark.parametrize(
    "text", ["garbage \x00 not a dbc", 'BO_ 12 X: 8 A\n SG_ s : 0|99@1+ (1,0) [0|1] "" A\n']
)
def test_garbage_dbc_is_one_line(tmp_path: Path, text: str) -> None:
    bad = tmp_path / "bad.dbc"
    bad.write_text(text)
    path = tmp_path / "bus.asc"
    write_can_log(path, _streams(8, n=20), SPRAYER_DBC)
    with pytest.raises(RecordingError, match=r"^DBC .*bad\.dbc: not a DBC cantools reads") as err:
        read_can_log(path, dbc=bad)
    assert "\n" not in str(err.value)


def test_special_files_are_refused(tmp_path: Path) -> None:
    fifo = tmp_path / "bus.blf"
    os.mkfifo(fifo)
    with pytest.raises(RecordingError, match=r"not a regular file \(a FIFO\)"):
        read_can_log(fifo)
    path = tmp_path / "bus.asc"
    write_can_log(path, _streams(9, n=20), SPRAYER_DBC)
    with pytest.raises(RecordingError, match=r"DBC .*not a regular file"):
        read_can_log(path, dbc=tmp_path)
    with pytest.raises(RecordingError, match="not a Vector BLF or ASC CAN log"):
        read_can_log(SPRAYER_DBC)


@pytest.mark.parametrize("suffix", [".blf", ".asc"])
def test_cut_logs_give_their_readable_part(tmp_path: Path, suffix: str) -> None:
    streams = _streams(10, n=4000)
    whole = tmp_path / f"whole{suffix}"
    write_can_log(whole, streams, SPRAYER_DBC)
    blob = whole.read_bytes()
    n_whole = len(read_can_log(whole, dbc=SPRAYER_DBC).messages("/can/GroundSpeed"))
    counts = []
    errors: list[tuple[str, str]] = []
    for cut in (0, 3, 100, 144, 150, len(blob) // 3, len(blob) // 2, len(blob) - 5):
        path = tmp_path / f"cut{cut}{suffix}"
        path.write_bytes(blob[:cut])
        try:
            rec = read_can_log(path, dbc=SPRAYER_DBC)
        except RecordingError as err:
            errors.append((path.name, str(err)))
            continue
        assert rec.truncated_at is not None or not rec.streams, cut
        if "/can/GroundSpeed" not in rec.streams:
            counts.append(0)
            continue
        got = rec.messages("/can/GroundSpeed")
        counts.append(len(got))
        assert len(got) <= n_whole
        want = streams["/can/GroundSpeed"]
        np.testing.assert_allclose(
            got["speed"], want["speed"][: len(got)], atol=SPEED_LSB_KMH / 2 + 1e-9
        )
    assert counts
    assert max(counts) > 0
    for name, line in errors:
        assert "\n" not in line
        assert name in line


def test_a_cut_blf_container_keeps_the_frames_before_the_cut(tmp_path: Path) -> None:
    """A log of one container cut at 20, 50 and 90 %: zlib inflates the cut stream as far
    as it goes, so about that share of the frames comes back, equal to the log's first."""
    streams = _streams(10, n=1000)
    whole = tmp_path / "whole.blf"
    write_can_log(whole, streams, SPRAYER_DBC)
    blob = whole.read_bytes()
    n_whole = len(read_can_log(whole, dbc=SPRAYER_DBC).messages("/can/GroundSpeed"))
    want = streams["/can/GroundSpeed"]["speed"]
    for share in (0.2, 0.5, 0.9):
        path = tmp_path / f"cut{share}.blf"
        path.write_bytes(blob[: int(len(blob) * share)])
        rec = read_can_log(path, dbc=SPRAYER_DBC)
        assert rec.truncated_at is not None
        got = rec.messages("/can/GroundSpeed")["speed"]
        assert share - 0.15 < len(got) / n_whole <= share, (share, len(got), n_whole)
        np.testing.assert_allclose(got, want[: len(got)], atol=SPEED_LSB_KMH / 2 + 1e-9)


def _blf_with_container(payload: bytes, *, declared: int | None = None) -> bytes:
    """A BLF file holding one zlib container of ``payload`` (declared size as given)."""
    from can.io import blf

    packed = zlib.compress(payload)
    size = len(payload) if declared is None else declared
    body = blf.LOG_CONTAINER_STRUCT.pack(blf.ZLIB_DEFLATE, size) + packed
    obj = blf.OBJ_HEADER_BASE_STRUCT.pack(b"LOBJ", 16, 1, 16 + len(body), blf.LOG_CONTAINER)
    header = blf.FILE_HEADER_STRUCT.pack(
        b"LOGG", 144, 5, 0, 0, 0, 2, 6, 8, 1, 0, 0, 0, 0, *([0] * 16)
    )
    return header + bytes(144 - len(header)) + obj + body + bytes(len(body) % 4)


def test_hostile_blf_objects_end_in_bounded_time_and_memory(tmp_path: Path) -> None:
    from can.io import blf

    # a CAN object declaring 0 bytes: python-can's parser would stay on it for ever
    can_obj = blf.OBJ_HEADER_BASE_STRUCT.pack(b"LOBJ", 32, 1, 0, blf.CAN_MESSAGE)
    can_obj += blf.OBJ_HEADER_V1_STRUCT.pack(2, 0, 0, 0) + blf.CAN_MSG_STRUCT.pack(1, 0, 8, 5, b"x")
    (tmp_path / "loop.blf").write_bytes(_blf_with_container(can_obj))
    # a container that inflates far beyond what it declares
    (tmp_path / "bomb.blf").write_bytes(_blf_with_container(bytes(64 << 20), declared=1024))
    code = (
        "from fieldkit.recording.can import read_can_log\n"
        "from fieldkit.core.errors import RecordingError\n"
        f"for name in ('loop.blf', 'bomb.blf'):\n"
        f"    try:\n        rec = read_can_log({str(tmp_path)!r} + '/' + name)\n"
        "        print(name, len(rec.streams['/can/frames']), rec.truncated_at.what)\n"
        "    except RecordingError as err:\n        print(name, 'error', err)\n"
    )
    out = python_capped(code, cap_bytes=2 << 30, timeout_s=120)
    out.assert_clean_failure()
    lines = out.stdout.strip().splitlines()
    assert len(lines) == 2, out.stderr
    assert lines[0].startswith("loop.blf 1 damaged: an object in the container at byte 144 "), (
        lines[0]
    )
    assert "inflates beyond its 1024 bytes" in lines[1], lines[1]
    assert out.peak_rss_bytes < 1 << 30, out.peak_rss_bytes


def test_damaged_blf_object_signature_keeps_frames_before_it(tmp_path: Path) -> None:
    path = tmp_path / "bus.blf"
    write_can_log(path, _streams(11, n=3000), SPRAYER_DBC)
    blob = bytearray(path.read_bytes())
    at = blob.rfind(b"LOBJ")  # the last container
    blob[at : at + 4] = b"XXXX"
    path.write_bytes(bytes(blob))
    rec = read_can_log(path, dbc=SPRAYER_DBC)
    assert rec.truncated_at is not None
    assert rec.truncated_at.byte_offset == at
    assert 0 < len(rec.messages("/can/GroundSpeed")) < 3000


def _map(tmp_path: Path, can_table: str) -> Path:
    (tmp_path / "sprayer.dbc").write_bytes(SPRAYER_DBC.read_bytes())
    path = tmp_path / "map.toml"
    path.write_text(f"version = 1\n[can]\n{can_table}\n")
    return path


@pytest.mark.parametrize("unit", ["", ', unit = "km/h"'])
def test_vehicle_speed_from_can_via_the_channel_map(tmp_path: Path, unit: str) -> None:
    cmap = _map(
        tmp_path,
        f'dbc = "sprayer.dbc"\nspeed = {{ message = "GroundSpeed", signal = "speed"{unit} }}',
    )
    streams = _streams(12)
    log = tmp_path / "bus.blf"
    write_can_log(log, streams, SPRAYER_DBC)
    assert sniff(log) == "blf"
    rec = open_recording(log, cmap)
    sp = rec.messages("/vehicle/speed")
    assert sp.msgtype == "geometry_msgs/msg/TwistStamped"
    want_mps = streams["/can/GroundSpeed"]["speed"] / 3.6
    np.testing.assert_allclose(sp["linear"][:, 0], want_mps, atol=SPEED_LSB_KMH / 3.6)
    assert not sp["linear"][:, 1:].any()
    assert not sp["angular"].any()
    assert "/can/GnssTime" in rec.streams
    assert ChannelMap.load(cmap).dbc_path == tmp_path / "sprayer.dbc"


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ('dbc = "sprayer.dbc"\nspeeed = 1', "unknown key 'speeed' (did you mean 'speed'?)"),
        (
            'dbc = "sprayer.dbc"\nspeed = { message = "GroundSpeed", signal = "v" }',
            "signal 'v' is not in message 'GroundSpeed' of DBC",
        ),
        (
            'dbc = "sprayer.dbc"\nspeed = { message = "Speed", signal = "speed" }',
            "message 'Speed' is not in DBC",
        ),
        (
            'dbc = "sprayer.dbc"\nspeed = { message = "GnssTime", signal = "week" }',
            "GnssTime.week is in ''",
        ),
        ('speed = { message = "GroundSpeed", signal = "speed" }', "needs [can] dbc"),
        (
            'dbc = "sprayer.dbc"\nspeed = { message = "GroundSpeed", signal = "speed", u = 1 }',
            "[can] speed has unknown key 'u'",
        ),
        (
            (
                'dbc = "sprayer.dbc"\nspeed = { message = "GroundSpeed", signal = "speed", '
                'unit = "furlong" }'
            ),
            "unit 'furlong' must be one of",
        ),
    ],
)
def test_bad_can_table_is_one_line(tmp_path: Path, table: str, message: str) -> None:
    with pytest.raises(RecordingError) as err:
        ChannelMap.load(_map(tmp_path, table))
    assert message in str(err.value)
    assert "map.toml" in str(err.value)
    assert "\n" not in str(err.value)


def test_asc_is_sniffed_and_batch_takes_can_suffixes(tmp_path: Path) -> None:
    path = tmp_path / "bus.asc"
    write_can_log(path, _streams(13, n=20), SPRAYER_DBC)
    assert sniff(path) == "asc"
    assert open_recording(path).format == "asc"
    assert ".blf" in RECORDING_SUFFIXES
    assert ".asc" in RECORDING_SUFFIXES


def test_write_can_log_refuses_what_the_dbc_cannot_hold(tmp_path: Path) -> None:
    streams = _streams(14, n=20)
    streams["/can/GroundSpeed"].fields["speed"][3] = 400.0  # beyond 250.996 km/h
    with pytest.raises(RecordingError, match=r"/can/GroundSpeed row 3: .*DBC's ranges"):
        write_can_log(tmp_path / "x.blf", streams, SPRAYER_DBC)
    with pytest.raises(RecordingError, match="names no message of DBC"):
        write_can_log(tmp_path / "x.blf", {"/can/Nope": streams["/can/GnssTime"]}, SPRAYER_DBC)
    with pytest.raises(RecordingError, match="suffix must be one of"):
        write_can_log(tmp_path / "x.log", streams, SPRAYER_DBC)
    assert list(tmp_path.iterdir()) == []


def test_blf_header_struct_is_what_python_can_writes(tmp_path: Path) -> None:
    """The hand-made BLF of the hostile tests has python-can's header layout."""
    path = tmp_path / "ok.blf"
    path.write_bytes(_blf_with_container(b""))
    assert struct.unpack_from("<4s", path.read_bytes())[0] == b"LOGG"
    assert len(read_can_log(path).messages(FRAMES_TOPIC)) == 0


def test_asc_date_python_can_cannot_read_gives_relative_times(tmp_path: Path) -> None:
    streams = _streams(15, n=50)
    path = tmp_path / "bus.asc"
    write_can_log(path, streams, SPRAYER_DBC)
    lines = path.read_text().splitlines(keepends=True)
    assert lines[0].startswith("date ")
    assert lines[3].startswith("Begin Triggerblock ")
    lines[0], lines[3] = "date Someday at noon\n", "Begin Triggerblock Someday at noon\n"
    path.write_text("".join(lines))
    rec = read_can_log(path, dbc=SPRAYER_DBC)
    assert "is not a date python-can reads" in str(rec.problems[0])
    assert "start_time_ns" not in rec.metadata
    first_ms = min(int(s.log_time_ns[0]) for s in streams.values()) // 1_000_000 * 1_000_000
    got = rec.messages("/can/GroundSpeed").log_time_ns
    want = streams["/can/GroundSpeed"].log_time_ns - first_ms
    assert np.max(np.abs(got - want)) < 1000


def test_damaged_asc_lines_are_skipped_and_counted(tmp_path: Path) -> None:
    streams = _streams(16, n=200)
    path = tmp_path / "bus.asc"
    write_can_log(path, streams, SPRAYER_DBC)
    lines = path.read_text().splitlines(keepends=True)
    bad = [k for k, line in enumerate(lines) if "18FEF127x" in line][50:53]
    for k in bad:  # a payload byte that is no hex number
        lines[k] = lines[k][:-4] + "ZZ\n"
    path.write_text("".join(lines))
    rec = read_can_log(path, dbc=SPRAYER_DBC)
    assert rec.truncated_at is None
    assert "3 damaged lines skipped" in str(rec.problems[0])
    assert f"byte {len(''.join(lines[: bad[0]]).encode())}" in str(rec.problems[0])
    got = rec.messages("/can/GroundSpeed")
    keep = np.setdiff1d(np.arange(200), [50, 51, 52])
    want = streams["/can/GroundSpeed"]
    np.testing.assert_allclose(got["speed"], want["speed"][keep], atol=SPEED_LSB_KMH / 2 + 1e-9)
    assert np.max(np.abs(got.log_time_ns - want.log_time_ns[keep])) < 1000


def test_frames_beyond_the_bound_end_the_read(tmp_path: Path, monkeypatch: Any) -> None:
    import fieldkit.recording.can as can_module

    for suffix in (".blf", ".asc"):
        path = tmp_path / f"bus{suffix}"
        write_can_log(path, _streams(17, n=300), SPRAYER_DBC)
        monkeypatch.setattr(can_module, "frame_limit", lambda _size: 100)
        rec = read_can_log(path)
        monkeypatch.undo()
        assert len(rec.messages(FRAMES_TOPIC)) == 100
        assert rec.truncated_at is not None
        assert rec.truncated_at.what.startswith("more than 100 frames"), suffix


def test_multiplexed_message_decodes_as_cantools_does(tmp_path: Path) -> None:
    dbc = tmp_path / "mux.dbc"
    dbc.write_text(
        'VERSION ""\n\nBU_: A\n\nBO_ 256 Mux: 8 A\n'
        ' SG_ sel M : 0|8@1+ (1,0) [0|255] "" A\n'
        ' SG_ volt m0 : 8|16@1+ (0.1,0) [0|6553.5] "V" A\n'
        ' SG_ count m1 : 8|16@1+ (1,0) [0|65535] "" A\n'
    )
    mux = cantools.database.load_file(str(dbc)).get_message_by_name("Mux")
    payloads = [
        mux.encode({"sel": 0, "volt": 12.5}),
        mux.encode({"sel": 1, "count": 999}),
        bytes([7, 1, 2, 0, 0, 0, 0, 0]),  # a multiplexer value the DBC lacks
    ]
    data = np.zeros((3, 64), dtype=np.uint8)
    for k, p in enumerate(payloads):
        data[k, :8] = np.frombuffer(p, dtype=np.uint8)
    problems: list[Any] = []
    out = decode_frames(
        np.arange(3, dtype=np.int64),
        np.full(3, 256),
        data,
        np.full(3, 8),
        dbc,
        source="bus.blf",
        problems=problems,
    )["/can/Mux"]
    want = [mux.decode(p) for p in payloads[:2]]
    np.testing.assert_array_equal(out["sel"][:2], [w["sel"] for w in want])
    assert out["volt"][0] == want[0]["volt"]
    assert out["count"][1] == want[1]["count"]
    assert np.isnan([out["count"][0], out["volt"][1], out["sel"][2]]).all()
    assert "1 frames of Mux did not decode" in str(problems[0])
    assert out.units == {"volt": "V"}


@pytest.mark.parametrize("suffix", [".blf", ".asc"])
def test_mutated_logs_read_or_raise_a_recording_error(tmp_path: Path, suffix: str) -> None:
    """Seeded byte flips and cuts of a good log: a Recording or a RecordingError, never else."""
    good = tmp_path / f"good{suffix}"
    write_can_log(good, _streams(18, n=300), SPRAYER_DBC)
    blob = good.read_bytes()
    rng = np.random.default_rng(18)
    outcomes = {"read": 0, "error": 0}
    lines: list[str] = []
    for k in range(60):
        b = bytearray(blob)
        for at in rng.integers(0, len(b), int(rng.integers(1, 6))):
            b[int(at)] = int(rng.integers(0, 256))
        if k % 3 == 0:
            b = b[: int(rng.integers(0, len(b)))]
        path = tmp_path / f"m{k}{suffix}"
        path.write_bytes(bytes(b))
        for dbc in (None, SPRAYER_DBC):
            try:
                rec = read_can_log(path, dbc=dbc)
            except RecordingError as err:
                outcomes["error"] += 1
                lines.append(str(err))
                continue
            outcomes["read"] += 1
            for s in rec.streams.values():
                assert np.all(np.diff(s.log_time_ns) >= 0)
    assert outcomes["read"] > 0
    assert not [line for line in lines if "\n" in line]


def test_asc_with_relative_timestamps_sums_the_steps(tmp_path: Path) -> None:
    """``timestamps relative``: each time is the step since the event before it (Vector)."""
    path = tmp_path / "rel.asc"
    payloads = [GS.encode({"speed": v, "counter": k}) for k, v in enumerate((1.0, 2.0, 3.0))]
    steps = (0.25, 0.1, 0.1)
    body = "".join(
        f"{s:11.6f} 1  18FEF127x       Rx   d 8 {p.hex(' ').upper()}\n"
        for s, p in zip(steps, payloads, strict=True)
    )
    path.write_text(
        "date Wed Dec 17 09:56:03.000 2025\nbase hex  timestamps relative\n"
        "internal events logged\nBegin Triggerblock Wed Dec 17 09:56:03.000 2025\n"
        f"{body}End TriggerBlock\n"
    )
    rec = read_can_log(path, dbc=SPRAYER_DBC)
    got = rec.messages("/can/GroundSpeed")
    start = rec.metadata["start_time_ns"]
    assert isinstance(start, int)
    want_ns = [250_000_000, 350_000_000, 450_000_000]
    np.testing.assert_allclose(got.log_time_ns - start, want_ns, rtol=0, atol=1000)  # 1 us
    np.testing.assert_array_equal(got["speed"], [1.0, 2.0, 3.0])
