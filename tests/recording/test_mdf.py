"""ASAM MDF: fieldkit MDF4 round trip, foreign MDF4/MDF3 as asammdf writes them, CAN bus
logging decoded with a DBC, cut files."""

from __future__ import annotations

import datetime as dt
import struct
from pathlib import Path

import can
import cantools
import numpy as np
import pytest
from asammdf import MDF, Signal
from can.io.mf4 import MF4Writer

from fieldkit.core.errors import RecordingError
from fieldkit.recording import open_recording, sniff
from fieldkit.recording.mdf import read_mdf, write_mdf4
from fieldkit.recording.model import AnalogStream
from tests.hostile import python_capped
from tests.recording.example import START_NS, example_recording
from tests.recording.recording_helpers import (
    assert_damage_reads_or_fails_in_one_line,
    assert_same_streams,
)

DBC = Path(__file__).resolve().parents[2] / "fieldkit" / "data" / "sprayer.dbc"
G = 9.80665  # standard gravity [m/s^2]
START = dt.datetime.fromtimestamp(START_NS / 1e9, tz=dt.UTC)


def test_round_trip_gives_the_recording_back(tmp_path: Path) -> None:
    rec = example_recording(2.0, seed=5)
    path = tmp_path / "run.mf4"
    write_mdf4(rec, path)
    assert sniff(path) == "mdf4"
    back = open_recording(path)
    assert back.format == "mdf4"
    assert not back.problems
    assert_same_streams(rec, back)
    assert back.metadata == rec.metadata
    assert back.calibration == rec.calibration
    for topic, s in rec.streams.items():
        assert back.streams[topic].units == s.units
    # asammdf alone opens it with its units, its run metadata and its time base
    mdf = MDF(path)
    try:
        sig = mdf.get("acc_fl")
        assert sig.unit == "V"
        np.testing.assert_array_equal(sig.samples, rec.analog().channel("acc_fl"))
        t0 = rec.analog().stamp_ns[0]
        expect_s = (rec.analog().stamp_ns - (t0 // 1000) * 1000) * 1e-9
        np.testing.assert_allclose(sig.timestamps, expect_s, atol=1e-9)
        assert f">{rec.metadata['run_id']}</e>" in mdf.header.comment
    finally:
        mdf.close()


def _foreign(path: Path, version: str = "4.10") -> dict[str, np.ndarray]:
    """A logger's MDF: a 1 kHz group in g and bar, a 100 Hz group of raw int16 counts with
    a linear conversion to degC, as asammdf writes them."""
    t_fast = np.arange(1000) / 1000.0
    t_slow = np.arange(100) / 100.0
    acc_g = (0.5 * np.sin(2 * np.pi * 3 * t_fast)).astype(np.float32)
    press = 80.0 + 5.0 * np.cos(2 * np.pi * t_fast)
    counts = np.arange(100, dtype=np.int16) * 3
    mdf = MDF(version=version)
    mdf.header.start_time = START
    mdf.append(
        [
            Signal(acc_g, t_fast, name="Accel FL", unit="g"),
            Signal(press, t_fast, name="Pressure FL", unit="bar"),
        ],
        acq_name="fast",
    )
    mdf.append(
        [
            Signal(
                counts,
                t_slow,
                name="Oil",
                unit="degC",
                conversion={"a": 0.1, "b": -40.0},
            )
        ],
        acq_name="slow",
    )
    mdf.save(path, overwrite=True)
    mdf.close()
    return {"t_fast": t_fast, "t_slow": t_slow, "acc_g": acc_g, "press": press, "counts": counts}


def test_foreign_mdf4_groups_become_streams(tmp_path: Path) -> None:
    path = tmp_path / "log.mf4"
    truth = _foreign(path)
    rec = read_mdf(path)
    assert rec.format == "mdf4"
    assert set(rec.streams) == {"/fast", "/slow"}
    fast = rec.analog("/fast")
    assert fast.units == {"Accel FL": "g", "Pressure FL": "bar"}
    np.testing.assert_array_equal(fast.stamp_ns, START_NS + np.rint(truth["t_fast"] * 1e9))
    np.testing.assert_array_equal(fast.channel("Accel FL"), truth["acc_g"])
    slow = rec.analog("/slow")
    assert slow.sample_period_ns == 10_000_000
    # the conversion is applied: physical = 0.1 * counts - 40
    np.testing.assert_allclose(slow.channel("Oil"), 0.1 * truth["counts"] - 40.0, rtol=1e-6)


def test_mdf3_file_is_read(tmp_path: Path) -> None:
    path = tmp_path / "log.mdf"
    truth = _foreign(path, version="3.30")
    assert sniff(path) == "mdf3"
    rec = open_recording(path)
    assert rec.format == "mdf3"
    np.testing.assert_allclose(rec.analog("/group0").channel("Pressure FL"), truth["press"], 1e-6)
    assert rec.analog("/group0").units["Pressure FL"] == "bar"


def test_channel_map_converts_an_mdf_group_to_si(tmp_path: Path) -> None:
    path = tmp_path / "log.mf4"
    truth = _foreign(path)
    cmap = tmp_path / "map.toml"
    cmap.write_text(
        'version = 1\n[analog]\ntopic = "/fast"\n'
        'channels = { acc_fl = { name = "Accel FL" }, press_fl = { name = "Pressure FL", '
        'unit = "bar", scale = 1.0, offset = 1.0 } }\n'
    )
    a = open_recording(path, cmap).analog()
    np.testing.assert_allclose(a.channel("acc_fl"), truth["acc_g"] * G, rtol=1e-6)
    np.testing.assert_allclose(a.channel("press_fl"), (truth["press"] + 1.0) * 1e5, rtol=1e-6)
    cmap.write_text(
        'version = 1\n[analog]\ntopic = "/fast"\nchannels = { acc_fl = { name = "Acc" } }\n'
    )
    with pytest.raises(RecordingError) as err:
        open_recording(path, cmap)
    assert "\n" not in str(err.value)
    for part in (str(path), str(cmap), "'Acc'", "Accel FL"):
        assert part in str(err.value)


def test_group_without_master_is_a_problem_naming_it(tmp_path: Path) -> None:
    path = tmp_path / "log.mf4"
    _foreign(path)
    mdf = MDF(path)
    master = mdf.groups[1].channels[0]  # the time channel of group 1 ("slow")
    assert master.channel_type == 2
    address = master.address
    mdf.close()
    data = bytearray(path.read_bytes())
    assert data[address : address + 4] == b"##CN"
    links = struct.unpack_from("<Q", data, address + 16)[0]
    data[address + 24 + 8 * links : address + 26 + 8 * links] = b"\0\0"  # cn_type, sync_type
    path.write_bytes(bytes(data))
    rec = read_mdf(path)
    assert set(rec.streams) == {"/fast"}
    [problem] = rec.problems
    assert problem.topic == "/slow"
    assert "no master (time) channel" in problem.what


def _can_log(path: Path, n: int = 50) -> np.ndarray:
    """A CAN bus logging MDF4 of GroundSpeed frames (python-can's MF4Writer)."""
    db = cantools.database.load_file(DBC)
    msg = db.get_message_by_name("GroundSpeed")
    speed = 10.0 + 0.25 * np.arange(n)  # [km/h], a multiple of the 1/256 km/h resolution
    writer = MF4Writer(path)
    for k in range(n):
        data = msg.encode({"speed": speed[k], "counter": k % 16})
        writer.on_message_received(
            can.Message(
                timestamp=START_NS / 1e9 + 0.1 * k,
                arbitration_id=msg.frame_id,
                is_extended_id=True,
                data=data,
                channel=0,
            )
        )
    writer.stop()
    return speed


def test_can_bus_logging_is_decoded_with_the_dbc(tmp_path: Path) -> None:
    path = tmp_path / "can.mf4"
    speed = _can_log(path)
    rec = read_mdf(path, dbc=DBC)
    gs = rec.messages("/can/GroundSpeed")
    assert gs.msgtype == "dbc/GroundSpeed"
    assert gs.units["speed"] == "km/h"
    np.testing.assert_allclose(gs["speed"], speed)
    np.testing.assert_allclose(gs.stamp_ns - START_NS, np.arange(50) * 1e8, atol=2e3)
    raw = read_mdf(path).messages("/can/frames")
    db = cantools.database.load_file(DBC)
    assert set(raw["arbitration_id"].tolist()) == {db.get_message_by_name("GroundSpeed").frame_id}
    assert raw["data"].shape == (50, 64)


def test_dbc_matching_no_frame_is_one_line(tmp_path: Path) -> None:
    path = tmp_path / "can.mf4"
    _can_log(path, n=5)
    other = tmp_path / "other.dbc"
    other.write_text(
        'VERSION ""\n\nNS_ :\n\nBS_:\n\nBU_: ECU\n\n'
        'BO_ 256 Other: 8 ECU\n SG_ x : 0|16@1+ (1,0) [0|65535] "" ECU\n'
    )
    with pytest.raises(RecordingError) as err:
        read_mdf(path, dbc=other)
    msg = str(err.value)
    assert "\n" not in msg
    assert str(other) in msg
    assert str(path) in msg
    assert "0x18FEF127" in msg


def test_cut_files_fail_in_one_line(tmp_path: Path) -> None:
    whole = tmp_path / "run.mf4"
    write_mdf4(example_recording(1.0, seed=2), whole)
    data = whole.read_bytes()
    cuts = []
    for k, n in enumerate((8, 64, 300, len(data) // 4, len(data) // 2, len(data) - 9)):
        p = tmp_path / f"c{k}.mf4"
        p.write_bytes(data[:n])
        cuts.append(str(p))
    for p in cuts[:3]:
        with pytest.raises(RecordingError) as err:
            read_mdf(p)
        assert "\n" not in str(err.value)
        assert p in str(err.value)
    code = (
        "from fieldkit.core.errors import RecordingError\n"
        "from fieldkit.recording import open_recording\n"
        f"for p in {cuts!r}:\n"
        "    try:\n"
        "        rec = open_recording(p)\n"
        "        print('ok', rec.truncated_at is not None or bool(rec.problems))\n"
        "    except RecordingError as err:\n"
        "        print('error', str(err).count(chr(10)))\n"
    )
    out = python_capped(code, timeout_s=120)
    out.assert_clean_failure()
    assert out.returncode == 0, out.stderr
    lines = out.stdout.strip().splitlines()
    assert len(lines) == len(cuts)
    assert all(line in ("error 0", "ok True") for line in lines), lines
    assert out.stderr.strip() == "", out.stderr  # asammdf's noise stays out of the output


def test_limit_and_fifo_are_refused(tmp_path: Path) -> None:
    import os

    path = tmp_path / "run.mf4"
    write_mdf4(example_recording(0.5, seed=1), path)
    with pytest.raises(RecordingError, match="max-decompressed"):
        read_mdf(path, max_decompressed=1000)
    fifo = tmp_path / "pipe.mf4"
    os.mkfifo(fifo)
    with pytest.raises(RecordingError, match="not a regular file"):
        read_mdf(fifo)
    assert isinstance(read_mdf(path).streams["/daq/analog"], AnalogStream)


def test_damaged_bytes_give_a_recording_or_one_line(tmp_path: Path) -> None:
    """Random byte damage (seeded): a Recording or a one-line RecordingError, nothing else."""
    whole = tmp_path / "run.mf4"
    write_mdf4(example_recording(0.3, seed=1), whole)
    assert_damage_reads_or_fails_in_one_line(whole, read_mdf)
