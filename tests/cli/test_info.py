"""``fieldkit info``: streams, counts, rates, gaps and clock offsets against what the files
were built with; the channel map template loads once its TODOs are filled and reads the
file; hostile paths end in one line and exit status 1."""

from __future__ import annotations

import os
import re
import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fieldkit.cli import main
from fieldkit.ingest.info import (
    PLACEHOLDER,
    TODO,
    channel_map_template,
    guess_channel,
    inspect_file,
)
from fieldkit.recording import open_recording, schemas, write_recording
from fieldkit.recording.channelmap import ChannelMap
from fieldkit.recording.model import AnalogStream, MessageStream, Recording
from tests.hostile import fieldkit_capped
from tests.ingest.ingest_helpers import START_NS, make_recording

REPO = Path(__file__).resolve().parents[2]
SAMPLE = REPO / "recordings" / "sample" / "passive-00.mcap"


def _fill(template: str, values: dict[str, list[str]]) -> str:
    """Complete every TODO line: drop the mark, put ``values[key]`` in for the ``"?"``s;
    a TODO line whose key ``values`` lacks is deleted (as the template allows)."""
    out = []
    for line in template.splitlines():
        if line.startswith(TODO):
            body = line.removeprefix(TODO)
            key = body.split(" = ", 1)[0].strip()
            if key not in values:
                continue
            for v in values[key]:
                body = body.replace(PLACEHOLDER, f'"{v}"', 1)
            assert PLACEHOLDER not in body.split("#", 1)[0], line
            line = body
        out.append(line)
    return "\n".join(out) + "\n"


def _stream_block(text: str, topic: str) -> str:
    m = re.search(rf"^  {re.escape(topic)}  .*?(?=^  /|^\S|\Z)", text, re.M | re.S)
    assert m, f"{topic} not in:\n{text}"
    return m.group(0)


def test_info_on_a_fieldkit_mcap_lists_every_stream(capsys: pytest.CaptureFixture[str]) -> None:
    rec = open_recording(SAMPLE)
    assert main(["info", str(SAMPLE)]) == 0
    text = capsys.readouterr().out
    assert f"run_id = {rec.metadata['run_id']!r}" in text
    for topic, s in rec.streams.items():
        block = _stream_block(text, topic)
        assert f" {len(s)} samples " in block
        steps = np.diff(s.stamp_ns)
        assert f"{1e9 / np.median(steps):.3f} Hz" in block
        offset = float(np.median(s.log_time_ns - s.stamp_ns)) * 1e-9
        assert f"median {offset:.6f} s" in block
    assert "acc_fl float32 [V]" in text  # the DAQ's volts
    assert "calibration: 20 channels" in text


def test_gaps_and_offsets_of_a_damaged_stream(tmp_path: Path) -> None:
    rec = make_recording(4.0)
    imu = rec.messages("/imu")
    keep = np.ones(len(imu), dtype=bool)
    keep[300:340] = False  # 40 samples at 200 Hz: 0.2 s missing
    keep[500:505] = False  # 0.025 s
    cut = replace(
        imu,
        log_time_ns=imu.log_time_ns[keep],
        stamp_ns=imu.stamp_ns[keep],
        fields={k: v[keep] for k, v in imu.fields.items()},
    )
    path = tmp_path / "gaps.mcap"
    write_recording(replace(rec, streams={**rec.streams, "/imu": cut}), path)
    info = {s.topic: s for s in inspect_file(path).streams}
    s = info["/imu"]
    assert s.n_samples == int(keep.sum())
    assert s.n_gaps == 2
    assert s.longest_gap_s == pytest.approx(40 / 200.0, abs=1e-9)
    assert s.gap_total_s == pytest.approx(45 / 200.0, abs=1e-9)
    assert s.offset_median_s == pytest.approx(1e-3)  # make_recording logs the IMU 1 ms late
    assert s.offset_spread_s == pytest.approx(0.0)
    assert info["/daq/analog"].n_gaps == 0


def _foreign_csv(path: Path, n: int = 500, fs_hz: float = 100.0) -> pd.DataFrame:
    t = np.arange(n) / fs_hz
    rng = np.random.default_rng(3)
    table = pd.DataFrame(
        {
            "time [s]": t,
            "Accel FL [g]": rng.normal(1.0, 0.1, n),
            "Accel FR": rng.normal(1.0, 0.1, n),
            "Press RR [bar]": rng.normal(80.0, 1.0, n),
            "Strain 1 [um/m]": rng.normal(0.0, 5.0, n),
            "ax": rng.normal(0, 0.1, n),
            "ay": rng.normal(0, 0.1, n),
            "az": rng.normal(9.81, 0.1, n),
            "gx": rng.normal(0, 0.01, n),
            "gy": rng.normal(0, 0.01, n),
            "gz": rng.normal(0, 0.01, n),
        }
    )
    table.to_csv(path, index=False)
    return table


def test_info_and_template_on_a_foreign_csv(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "logger.csv"
    table = _foreign_csv(path)
    assert main(["info", str(path)]) == 0
    text = capsys.readouterr().out
    assert f" {len(table)} samples  100.000 Hz  4.990 s" in text
    assert "Accel FL [g] float64 [g]" in text
    assert main(["info", str(path), "--channel-map-template"]) == 0
    template = capsys.readouterr().out
    assert all(line.startswith("#") or "#" in line for line in template.splitlines() if line)
    assert 'time_column = "time [s]"' in template
    assert 'linear_acceleration = ["ax", "ay", "az"]' in template
    filled = _fill(template, {"calibration": ["table5"], "acc_fr": ["g"]})
    cmap = ChannelMap.from_dict(tomllib.loads(filled), source="filled")
    assert cmap.csv["time_column"] == "time [s]"
    assert re.search(r'^acc_fl = (\{ name = )?"Accel FL \[g\]"', template, re.M)
    assert re.search(r'^press_rr = (\{ name = )?"Press RR \[bar\]"', template, re.M)
    rec = cmap.read_csv(path)  # the completed map reads the file it was made from
    analog = rec.analog("/daq/analog")
    assert len(analog) == len(table)
    assert set(analog.channels) == set(cmap.analog_channels)
    np.testing.assert_allclose(rec.messages("/imu")["linear_acceleration"][:, 2], table["az"])
    for name, column in (("acc_fl", "Accel FL [g]"), ("acc_fr", "Accel FR")):
        # engineering units converted to SI by the map (g = 9.80665 m/s^2)
        np.testing.assert_allclose(
            analog.channel(name), table[column] * 9.80665, rtol=1e-6, err_msg=name
        )


def _foreign_bag(path: Path) -> Recording:
    """A recording of another logger: two IMUs, unnamed analog inputs, no calibration."""
    base = make_recording(2.0)
    imu = base.messages("/imu")
    daq = base.analog("/daq/analog")
    analog = AnalogStream(
        "/logger/ai",
        tuple(f"AI{i}" for i in range(4)),
        daq.sample_period_ns,
        daq.stamp_ns,
        daq.log_time_ns,
        np.ascontiguousarray(daq.volts[:, :4]),
        daq.block_starts,
    )
    speed = base.messages("/vehicle/speed")
    streams = {
        "/sensors/imu_a": replace(imu, topic="/sensors/imu_a"),
        "/sensors/imu_b": replace(imu, topic="/sensors/imu_b"),
        "/logger/ai": analog,
        "/odom/ground_speed": replace(speed, topic="/odom/ground_speed"),
    }
    rec = Recording({}, None, streams)
    write_recording(rec, path)
    return rec


def test_template_of_a_foreign_recording_loads_and_maps_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "foreign.mcap"
    _foreign_bag(path)
    assert main(["info", str(path), "--channel-map-template"]) == 0
    template = capsys.readouterr().out
    assert f"{TODO}topic = {PLACEHOLDER}" in template  # two IMUs: the user picks one
    assert '"/vehicle/speed" = "/odom/ground_speed"' in template
    filled = _fill(
        template,
        {
            "topic": ["/sensors/imu_a"],
            "calibration": ["table5"],
            **{f"acc_{c}": [f"AI{i}"] for i, c in enumerate(("fl", "fr", "rl", "rr"))},
        },
    )
    cmap = ChannelMap.from_dict(tomllib.loads(filled), source="filled")
    rec = open_recording(path, cmap)
    assert rec.analog("/daq/analog").channels == ("acc_fl", "acc_fr", "acc_rl", "acc_rr")
    assert rec.messages("/imu").msgtype == schemas.IMU
    assert isinstance(rec.streams["/vehicle/speed"], MessageStream)
    assert rec.calibration is not None


def test_template_of_a_fieldkit_file_loads_as_it_is() -> None:
    template = channel_map_template(inspect_file(SAMPLE))
    assert TODO not in template
    cmap = ChannelMap.from_dict(tomllib.loads(template), source="template")
    assert cmap.imu_topic == "/imu"
    assert cmap.mag_topic == "/imu/mag"


@pytest.mark.parametrize(
    ("name", "unit", "want"),
    [
        ("Accel FL", "g", "acc_fl"),
        ("press_rr", "", "press_rr"),
        ("Front Left Stroke", "mm", "disp_fl"),
        ("LVDT_RL", "", "disp_rl"),
        ("AI3", "V", None),
        ("defl_vel_fr", "m/s", None),
        ("FR", "bar", "press_fr"),
    ],
)
def test_channel_names_are_guessed_from_name_and_unit(name: str, unit: str, want: str) -> None:
    assert guess_channel(name, unit) == want


def test_several_files_and_one_bad_one(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"\x00" * 64)
    assert main(["info", str(SAMPLE), str(bad)]) == 1
    got = capsys.readouterr()
    assert "/daq/analog" in got.out
    assert len(got.err.strip().splitlines()) == 1
    assert str(bad) in got.err
    assert main(["info", str(SAMPLE), str(bad), "--channel-map-template"]) == 2


@pytest.mark.parametrize("kind", ["fifo", "directory", "garbage"])
def test_hostile_paths_are_one_line_and_exit_1(tmp_path: Path, kind: str) -> None:
    target = tmp_path / kind
    if kind == "fifo":
        os.mkfifo(target)
    elif kind == "directory":
        target.mkdir()
    else:
        target.write_bytes(np.random.default_rng(0).bytes(4096))
    done = fieldkit_capped("info", target, timeout_s=60.0)
    done.assert_clean_failure()
    assert done.returncode == 1
    lines = [ln for ln in done.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, done.stderr
    assert str(target) in lines[0]


def test_template_of_a_foreign_tdms_reads_it_in_si(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from nptdms import ChannelObject, GroupObject, RootObject, TdmsWriter

    n, dt_s = 400, 1e-3
    rng = np.random.default_rng(5)
    values = {
        "Accel FL": ("g", rng.normal(1.0, 0.1, n)),
        "Press RR": ("bar", rng.normal(80.0, 1.0, n)),
        "Thermo 1": ("degC", rng.normal(40.0, 0.1, n)),
    }
    wf = {"wf_start_time": np.datetime64("2026-06-01T08:00:00", "ns"), "wf_increment": dt_s}
    objects = [
        ChannelObject("Measurement", name, v, properties={"unit_string": u, **wf})
        for name, (u, v) in values.items()
    ]
    path = tmp_path / "daq.tdms"
    with TdmsWriter(str(path)) as w:
        w.write_segment([RootObject(), GroupObject("Measurement"), *objects])
    assert main(["info", str(path)]) == 0
    text = capsys.readouterr().out
    assert f"/Measurement  fieldkit_msgs/msg/AnalogBlock  {n} samples  1000.000 Hz" in text
    assert "Accel FL float32 [g]" in text
    assert main(["info", str(path), "--channel-map-template"]) == 0
    template = capsys.readouterr().out
    assert 'acc_fl = { name = "Accel FL", unit = "g" }' in template
    cmap = ChannelMap.from_dict(tomllib.loads(_fill(template, {})), source="filled")
    rec = open_recording(path, cmap)
    analog = rec.analog("/daq/analog")
    assert analog.channels == ("acc_fl", "press_rr")
    np.testing.assert_allclose(analog.channel("acc_fl"), values["Accel FL"][1] * 9.80665, rtol=1e-6)
    np.testing.assert_allclose(analog.channel("press_rr"), values["Press RR"][1] * 1e5, rtol=1e-6)


@pytest.mark.parametrize("fmt", ["csv", "mf4", "tdms", "mcap"])
def test_info_reads_what_export_writes(fmt: str, tmp_path: Path) -> None:
    from fieldkit.export import export_run
    from fieldkit.ingest.pipeline import recording_to_run

    run = recording_to_run(make_recording(1.0))
    path = export_run(run, fmt, tmp_path / f"run.{fmt}")
    info = inspect_file(path)
    held = {f.name: f.unit for s in info.streams for f in s.fields}
    names = [c for c in run.data.columns if c != "t"]
    if fmt == "mcap":  # one topic per channel, the unit in the channel record
        assert {s.topic for s in info.streams} == {f"/fieldkit/{n}" for n in names}
        assert all(s.n_samples == len(run.data) for s in info.streams)
    elif fmt == "csv":
        assert held == {f"{n} [{run.units[n]}]": run.units[n] for n in ["t", *names]}
    else:
        assert held == {n: run.units[n] for n in names}
    if fmt in ("tdms", "mcap"):  # the run's identity as run metadata
        assert info.metadata["run_id"] == run.meta.run_id


def test_info_on_a_can_log_with_and_without_its_dbc(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from fieldkit.core.data import data_path
    from fieldkit.recording.can import write_can_log

    n = 50  # 5 s of GroundSpeed at 10 Hz
    t_ns = START_NS + np.arange(n, dtype=np.int64) * 100_000_000
    speed = np.round(np.linspace(10.0, 15.0, n) * 256) / 256  # km/h on the DBC's grid
    ground = MessageStream(
        "/can/GroundSpeed",
        "dbc/GroundSpeed",
        t_ns,
        t_ns.copy(),
        {"speed": speed, "counter": (np.arange(n) % 16).astype(np.float64)},
    )
    dbc = data_path("sprayer.dbc")
    path = tmp_path / "bus.blf"
    write_can_log(path, {ground.topic: ground}, dbc)
    assert main(["info", str(path)]) == 0
    block = _stream_block(capsys.readouterr().out, "/can/frames")
    assert f" {n} samples  10.000 Hz  4.900 s" in block
    cmap = tmp_path / "map.toml"
    cmap.write_text(f'[can]\ndbc = "{dbc}"\n')
    assert main(["info", str(path), "--channel-map", str(cmap)]) == 0
    block = _stream_block(capsys.readouterr().out, "/can/GroundSpeed")
    assert "speed float64 [km/h]" in block
    info = inspect_file(path, cmap)
    template = channel_map_template(info)
    assert '# speed = { message = "GroundSpeed", signal = "speed", unit = "km/h" }' in template
    assert "#   /can/GroundSpeed (50 frames, 10.0 Hz): speed [km/h], counter [-]" in template
    assert ChannelMap.from_dict(tomllib.loads(template), source="template").imu_topic is None
