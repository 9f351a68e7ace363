"""NI TDMS: fieldkit round trip, foreign files as npTDMS writes them, channel maps, cut files."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from nptdms import ChannelObject, GroupObject, RootObject, TdmsFile, TdmsWriter

from fieldkit.core.errors import RecordingError
from fieldkit.ingest.pipeline import ingest_path
from fieldkit.recording import ChannelMap, open_recording, sniff
from fieldkit.recording.model import AnalogStream
from fieldkit.recording.tdms import read_tdms, write_tdms
from fieldkit.sensors import ANALOG_CHANNELS, sensor_set
from fieldkit.store import RunStore
from tests.hostile import python_capped
from tests.ingest.ingest_helpers import CORNER, HEAVE, PITCH, PRESS, ROLL, make_recording
from tests.recording.example import START_NS, example_recording
from tests.recording.recording_helpers import (
    assert_damage_reads_or_fails_in_one_line,
    assert_same_streams,
)

G = 9.80665  # standard gravity [m/s^2], the definition of the unit g


def test_round_trip_gives_the_recording_back(tmp_path: Path) -> None:
    rec = example_recording(2.0, seed=5)
    path = tmp_path / "run.tdms"
    write_tdms(rec, path)
    assert sniff(path) == "tdms"
    back = open_recording(path)
    assert back.format == "tdms"
    assert not back.problems
    assert back.truncated_at is None
    assert_same_streams(rec, back)
    assert back.metadata == rec.metadata
    assert back.calibration == rec.calibration
    for topic, s in rec.streams.items():
        assert back.streams[topic].frame_id == s.frame_id
        assert back.streams[topic].units == (
            s.units
            if s.units or not isinstance(s, AnalogStream)
            else dict.fromkeys(s.channels, "V")
        )
    # npTDMS itself sees the DAQ group with its units and waveform timing
    f = TdmsFile.read(path)
    ch = f["daq_analog"]["acc_fl"]
    assert ch.properties["unit_string"] == "V"
    assert ch.properties["wf_increment"] == pytest.approx(1e-3)
    np.testing.assert_array_equal(ch[:], rec.analog().channel("acc_fl"))
    assert f.properties["fieldkit.run.run_id"] == rec.metadata["run_id"]


def _foreign(path: Path) -> dict[str, np.ndarray]:
    """A DAQ's own TDMS: a 1 kHz group with a time channel in s and engineering units, a
    100 Hz waveform group, a group with a TDMS timestamp channel, a group without time."""
    t = np.arange(2000) / 1000.0
    slow = np.arange(100)
    acc_g = 0.5 * np.sin(2 * np.pi * 3 * t)
    press_bar = 80.0 + 5.0 * np.cos(2 * np.pi * 1 * t)
    disp_mm = 400.0 + 20.0 * np.sin(2 * np.pi * 0.5 * t)
    start = np.datetime64(START_NS, "ns").astype("<M8[us]")
    stamps = start + (slow * 50_000).astype("timedelta64[us]")
    with TdmsWriter(path) as w:
        w.write_segment(
            [
                RootObject({"name": "sprayer trial"}),
                GroupObject("Fast", {"wf_start_time": start}),
                ChannelObject("Fast", "Time", t, {"unit_string": "s"}),
                ChannelObject("Fast", "Accel FL", acc_g, {"unit_string": "g"}),
                ChannelObject("Fast", "Pressure FL", press_bar, {"NI_UnitDescription": "bar"}),
                ChannelObject("Fast", "Disp FL", disp_mm, {"unit_string": "mm"}),
                GroupObject("Slow"),
                ChannelObject(
                    "Slow",
                    "Oil",
                    40.0 + 0.1 * slow,
                    {
                        "unit_string": "degC",
                        "wf_start_time": start,
                        "wf_increment": 0.01,
                        "wf_start_offset": 0.5,
                    },
                ),
                GroupObject("Stamped"),
                ChannelObject("Stamped", "Stamp", stamps),
                ChannelObject("Stamped", "Flow", 1.0 + slow * 0.01, {"unit_string": "l/min"}),
                GroupObject("Notes"),
                ChannelObject("Notes", "x", slow.astype(np.float64)),
            ]
        )
    return {"t": t, "acc_g": acc_g, "press_bar": press_bar, "disp_mm": disp_mm}


def test_foreign_groups_become_streams_with_their_times(tmp_path: Path) -> None:
    path = tmp_path / "daq.tdms"
    truth = _foreign(path)
    rec = read_tdms(path)
    assert set(rec.streams) == {"/Fast", "/Slow", "/Stamped"}
    fast = rec.analog("/Fast")
    assert fast.channels == ("Accel FL", "Pressure FL", "Disp FL")
    assert fast.units == {"Accel FL": "g", "Pressure FL": "bar", "Disp FL": "mm"}
    np.testing.assert_array_equal(fast.stamp_ns, START_NS + np.rint(truth["t"] * 1e9))
    assert fast.sample_period_ns == 1_000_000
    np.testing.assert_array_equal(fast.channel("Accel FL"), truth["acc_g"].astype(np.float32))
    slow = rec.analog("/Slow")  # waveform: start + offset + k * increment
    np.testing.assert_array_equal(
        slow.stamp_ns, START_NS + 500_000_000 + np.arange(100) * 10_000_000
    )
    assert slow.units == {"Oil": "degC"}
    stamped = rec.analog("/Stamped")  # a TDMS timestamp channel
    np.testing.assert_array_equal(stamped.stamp_ns, START_NS + np.arange(100) * 50_000_000)
    assert stamped.channels == ("Flow",)
    [problem] = [p for p in rec.problems if p.topic == "/Notes"]
    assert "'Notes'" in problem.what
    assert "no time channel" in problem.what


def _map(tmp_path: Path, channels: str) -> Path:
    cmap = tmp_path / "map.toml"
    cmap.write_text(f'version = 1\n[analog]\ntopic = "/Fast"\nchannels = {{ {channels} }}\n')
    return cmap


def test_channel_map_converts_engineering_units_to_si(tmp_path: Path) -> None:
    path = tmp_path / "daq.tdms"
    truth = _foreign(path)
    cmap = _map(
        tmp_path,
        'acc_fl = { name = "Accel FL" }, press_fl = { name = "Pressure FL", unit = "bar", '
        'range = [0.0, 3.0e7] }, disp_fl = { name = "Disp FL", unit = "mm", scale = 2.0, '
        "offset = -10.0 }",
    )
    rec = open_recording(path, cmap)
    a = rec.analog()
    assert a.channels == ("acc_fl", "press_fl", "disp_fl")
    assert a.units == {"acc_fl": "m/s^2", "press_fl": "Pa", "disp_fl": "m"}
    np.testing.assert_allclose(a.channel("acc_fl"), truth["acc_g"] * G, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(a.channel("press_fl"), truth["press_bar"] * 1e5, rtol=1e-6)
    np.testing.assert_allclose(
        a.channel("disp_fl"), (2.0 * truth["disp_mm"] - 10.0) * 1e-3, rtol=1e-6
    )
    cal = rec.calibration
    assert cal is not None
    assert cal["press_fl"].from_volts(1.0) == 1.0  # identity: the values are SI already
    assert (cal["press_fl"].range_lo, cal["press_fl"].range_hi) == (0.0, 3.0e7)
    assert (cal["acc_fl"].kind, cal["acc_fl"].unit) == ("accelerometer", "m/s^2")


def test_map_naming_a_missing_channel_is_one_line(tmp_path: Path) -> None:
    path = tmp_path / "daq.tdms"
    _foreign(path)
    cmap = _map(tmp_path, 'acc_fl = { name = "Accel FR", unit = "g" }')
    with pytest.raises(RecordingError) as err:
        open_recording(path, cmap)
    msg = str(err.value)
    assert "\n" not in msg
    for part in (str(path), str(cmap), "Accel FR", "/Fast", "Accel FL", "Pressure FL"):
        assert part in msg


def test_map_with_an_unknown_unit_names_it(tmp_path: Path) -> None:
    cmap = _map(tmp_path, 'acc_fl = { name = "Accel FL", unit = "furlong" }')
    with pytest.raises(RecordingError, match="'furlong'"):
        ChannelMap.load(cmap)
    cmap = _map(tmp_path, 'acc_fl = { name = "Accel FL", units = "g" }')
    with pytest.raises(RecordingError, match="units"):
        ChannelMap.load(cmap)


def test_cut_file_keeps_its_readable_part(tmp_path: Path) -> None:
    rec = example_recording(1.0, seed=2)
    whole = tmp_path / "run.tdms"
    write_tdms(rec, whole)
    data = whole.read_bytes()
    daq = rec.analog()
    seen_partial = 0
    errors: list[str] = []
    for frac in (0.02, 0.2, 0.45, 0.7, 0.9, 0.999):
        cut = tmp_path / f"cut{frac}.tdms"
        cut.write_bytes(data[: int(len(data) * frac)])
        try:
            part = read_tdms(cut)
        except RecordingError as err:
            message = str(err)
            errors.append(message)
            continue
        assert part.truncated_at is not None
        assert part.metadata == rec.metadata  # the root segment comes first
        for topic, s in part.streams.items():
            full = rec.streams[topic]
            n = len(s)
            np.testing.assert_array_equal(s.stamp_ns, full.stamp_ns[:n])
            if topic == "/daq/analog":
                assert isinstance(s, AnalogStream)
                np.testing.assert_array_equal(s.volts, daq.volts[:n])
                seen_partial += 1
    assert seen_partial >= 1
    # a cut exactly between two segments, and one inside a lead-in, are seen as cuts too
    third = data.index(b"TDSm", data.index(b"TDSm", 1) + 1)
    for n in (third, third + 10):
        cut = tmp_path / f"boundary{n}.tdms"
        cut.write_bytes(data[:n])
        part = read_tdms(cut)
        assert part.truncated_at is not None
        assert set(part.streams) < set(rec.streams)
    assert all("\n" not in m and "cut" in m for m in errors), errors


def test_cut_file_in_a_capped_child_fails_cleanly(tmp_path: Path) -> None:
    whole = tmp_path / "run.tdms"
    write_tdms(example_recording(1.0, seed=2), whole)
    data = whole.read_bytes()
    cuts = []
    for k, n in enumerate((5, 30, 200, len(data) // 3, len(data) - 3)):
        p = tmp_path / f"c{k}.tdms"
        p.write_bytes(data[:n])
        cuts.append(str(p))
    code = (
        "from fieldkit.core.errors import RecordingError\n"
        "from fieldkit.recording import open_recording\n"
        f"for p in {cuts!r}:\n"
        "    try:\n"
        "        rec = open_recording(p)\n"
        "        print('ok', p, rec.truncated_at is not None)\n"
        "    except RecordingError as err:\n"
        "        print('error', str(err).count(chr(10)))\n"
    )
    out = python_capped(code, timeout_s=120)
    out.assert_clean_failure()
    assert out.returncode == 0, out.stderr
    lines = out.stdout.strip().splitlines()
    assert len(lines) == len(cuts)
    assert all(line == "error 0" or line.endswith(" True") for line in lines), lines
    assert "nptdms" not in out.stderr  # npTDMS's warnings stay out of the user's output


def test_fifo_and_limit_are_refused(tmp_path: Path) -> None:
    fifo = tmp_path / "pipe.tdms"
    os.mkfifo(fifo)
    with pytest.raises(RecordingError, match="not a regular file"):
        read_tdms(fifo)
    path = tmp_path / "run.tdms"
    write_tdms(example_recording(0.5, seed=1), path)
    with pytest.raises(RecordingError, match="max-decompressed"):
        read_tdms(path, max_decompressed=1000)


def test_fieldkit_tdms_ingests_into_a_store(tmp_path: Path) -> None:
    path = tmp_path / "run.tdms"
    write_tdms(example_recording(3.0, seed=4), path)
    store = RunStore(tmp_path / "store")
    report = ingest_path(path, store)
    assert report.status == "ok", report.error
    run = store.get(report.run_id)
    assert run.meta.extra["source_format"] == "tdms"
    assert "corner_acc_fl" in run.data.columns


def _sprayer_daq(path: Path) -> None:
    """The analytic test run as a sprayer DAQ's own TDMS: group "DAQ" of volts on AI0..AI11
    with a time channel in s, group "IMU" of the IMU's channels in g and deg/s with a
    quaternion, each under its own waveform start time (no fieldkit properties)."""
    rec = make_recording(6.0)
    daq = rec.analog()
    imu = rec.messages("/imu")
    start = np.datetime64(START_NS, "ns").astype("<M8[us]")
    t_daq = (daq.stamp_ns - START_NS) * 1e-9
    t_imu = (imu.stamp_ns - START_NS) * 1e-9
    acc = imu["linear_acceleration"] / G
    gyro = np.degrees(imu["angular_velocity"])
    q = imu["orientation"]
    objects = [RootObject({}), GroupObject("DAQ", {"wf_start_time": start})]
    objects.append(ChannelObject("DAQ", "Time", t_daq, {"unit_string": "s"}))
    objects += [
        ChannelObject("DAQ", f"AI{j}", daq.volts[:, j], {"unit_string": "V"})
        for j in range(len(daq.channels))
    ]
    # a transducer the DAQ logs in engineering units: front-left pressure in bar
    press_bar = PRESS["fl"](t_daq) / 1e5
    objects.append(ChannelObject("DAQ", "P FL", press_bar, {"unit_string": "bar"}))
    objects += [
        GroupObject("IMU", {"wf_start_time": start}),
        ChannelObject("IMU", "t", t_imu, {"unit_string": "s"}),
    ]
    for j, axis in enumerate("xyz"):
        objects.append(ChannelObject("IMU", f"acc_{axis}", acc[:, j], {"unit_string": "g"}))
        objects.append(ChannelObject("IMU", f"gyr_{axis}", gyro[:, j], {"unit_string": "deg/s"}))
    objects += [ChannelObject("IMU", f"q{a}", q[:, j]) for j, a in enumerate("xyzw")]
    with TdmsWriter(path) as w:
        w.write_segment(objects)


def test_foreign_tdms_with_imu_group_ingests_end_to_end(tmp_path: Path) -> None:
    path = tmp_path / "trial.tdms"
    _sprayer_daq(path)
    names = ", ".join(f'{ch} = "AI{j}"' for j, ch in enumerate(ANALOG_CHANNELS) if ch != "press_fl")
    names += ', press_fl = { name = "P FL", range = [0.0, 3.0e7] }'
    cmap = tmp_path / "map.toml"
    cmap.write_text(
        'version = 1\ncalibration = "table5"\n'
        '[imu]\ngroup = "/IMU"\n'
        'fields = { linear_acceleration = ["acc_x", "acc_y", "acc_z"], '
        'angular_velocity = ["gyr_x", "gyr_y", "gyr_z"], orientation = ["qx", "qy", "qz", "qw"] }\n'
        '[analog]\ntopic = "/DAQ"\n'
        f"channels = {{ {names} }}\n"
    )
    rec = open_recording(path, cmap)
    imu = rec.messages("/imu")
    assert imu.units["linear_acceleration"] == "m/s^2"
    store = RunStore(tmp_path / "store")
    report = ingest_path(path, store, cmap)
    assert report.status == "ok", report.error
    run = store.get(report.run_id)
    assert run.meta.extra["source_format"] == "tdms"
    d = run.data
    t = d["t"].to_numpy()
    inner = slice(20, -20)
    # float32 in the file: a few 1e-7 relative of g and of the angles
    np.testing.assert_allclose(d["body_acc"], HEAVE(t), atol=1e-4)
    np.testing.assert_allclose(d["pitch"], PITCH(t), atol=1e-6)
    np.testing.assert_allclose(d["roll"], ROLL(t), atol=1e-6)
    np.testing.assert_allclose(d["pitch_rate"], PITCH(t, 1), atol=1e-5)
    # the DAQ volts through the Table 5 calibration: the strut accelerometer's truth
    step = 10 * sensor_set("table5").calibration()["acc_fl"].step
    np.testing.assert_allclose(
        d["corner_acc_fl"].to_numpy()[inner], CORNER["fl"](t)[inner], atol=step + 0.02
    )
    # bar in the file -> Pa in the store through the identity calibration entry
    ripple = 1e-3  # anti-aliasing pass-band ripple (timebase.antialias_taps, 60 dB design)
    np.testing.assert_allclose(
        d["pressure_fl"].to_numpy()[inner],
        PRESS["fl"](t)[inner],
        atol=ripple * PRESS["fl"].amp + 1e-6 * PRESS["fl"].mean,
    )
    assert run.units["pressure_fl"] == "Pa"


def test_imu_group_naming_a_missing_channel_is_one_line(tmp_path: Path) -> None:
    path = tmp_path / "trial.tdms"
    _sprayer_daq(path)
    cmap = tmp_path / "map.toml"
    cmap.write_text(
        'version = 1\n[imu]\ngroup = "/IMU"\n'
        'fields = { linear_acceleration = ["ax", "acc_y", "acc_z"], '
        'angular_velocity = ["gyr_x", "gyr_y", "gyr_z"] }\n'
    )
    with pytest.raises(RecordingError) as err:
        open_recording(path, cmap)
    msg = str(err.value)
    assert "\n" not in msg
    for part in (str(path), str(cmap), "'ax'", "/IMU", "acc_x"):
        assert part in msg


def test_damaged_bytes_give_a_recording_or_one_line(tmp_path: Path) -> None:
    """Random byte damage (seeded): a Recording or a one-line RecordingError, nothing else."""
    whole = tmp_path / "run.tdms"
    write_tdms(example_recording(0.3, seed=1), whole)
    assert_damage_reads_or_fails_in_one_line(whole, read_tdms)
