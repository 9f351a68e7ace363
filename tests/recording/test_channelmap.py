"""Foreign recordings through a channel map: a rotated IMU on another topic at another rate,
header stamps offset from log time, renamed analog channels and topics, a foreign CSV."""

from __future__ import annotations

import dataclasses
import os
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.spatial.transform import Rotation

from fieldkit.core.errors import RecordingError
from fieldkit.recording import (
    AnalogStream,
    ChannelMap,
    MessageStream,
    Recording,
    open_recording,
    write_recording,
)
from fieldkit.recording.channelmap import matrix_from_rpy, quat_from_matrix
from fieldkit.sensors.imu import quat_multiply

EXAMPLE = Path(__file__).parents[2] / "recordings" / "channelmap.example.toml"
MOUNT_RPY_DEG = (180.0, 0.0, 90.0)  # upside down, x pointing left (the example map's mount)
OFFSET_NS = 250_000_000  # the IMU's clock runs 250 ms ahead of the logger


def _to_imu_frame(s: MessageStream, r: np.ndarray, topic: str, step: int) -> MessageStream:
    """What an IMU mounted with ``R_body_imu = r`` would have logged (every ``step``-th)."""
    q_bi = quat_from_matrix(r)
    fields = {}
    for name, v in s.fields.items():
        v = np.asarray(v)[::step]
        if name == "orientation":
            fields[name] = quat_multiply(v, np.broadcast_to(q_bi, v.shape))  # q_wi = q_wb q_bi
        else:
            fields[name] = v @ r  # v_imu = R^T v_body, row-wise
    return dataclasses.replace(
        s,
        topic=topic,
        fields=fields,
        frame_id="imu_sensor",
        stamp_ns=s.stamp_ns[::step] + OFFSET_NS,
        log_time_ns=s.log_time_ns[::step],
    )


def _foreign(rec: Recording) -> Recording:
    r = matrix_from_rpy(*np.radians(MOUNT_RPY_DEG))
    a = rec.analog()
    extra = np.zeros((len(a), 1), np.float32)
    analog = dataclasses.replace(
        a,
        topic="/logger/analog",
        channels=tuple(f"AI{i}" for i in range(13)),
        volts=np.hstack([a.volts, extra]),
    )
    streams = {
        "/sensors/imu/data": _to_imu_frame(rec.messages("/imu"), r, "/sensors/imu/data", 2),
        "/sensors/imu/mag": _to_imu_frame(rec.messages("/imu/mag"), r, "/sensors/imu/mag", 2),
        "/logger/analog": analog,
        "/can/ground_speed": dataclasses.replace(
            rec.messages("/vehicle/speed"), topic="/can/ground_speed"
        ),
        "/tank/oil_temp": dataclasses.replace(
            rec.messages("/hydraulics/oil_temperature"), topic="/tank/oil_temp"
        ),
    }
    return Recording({"run_id": "foreign/1"}, None, streams)


@pytest.mark.parametrize("time_base", ["header", "log"])
def test_example_map_recovers_the_body_frame(
    tmp_path: Path, small_rec: Recording, time_base: str
) -> None:
    path = write_recording(_foreign(small_rec), tmp_path / "foreign.mcap")
    text = EXAMPLE.read_text(encoding="utf-8").replace(
        'time_base = "header"', f'time_base = "{time_base}"'
    )
    cmap_path = tmp_path / "map.toml"
    cmap_path.write_text(text, encoding="utf-8")
    rec = open_recording(path, channel_map=cmap_path)
    imu, ref = rec.messages("/imu"), small_rec.messages("/imu")
    for name in ("linear_acceleration", "angular_velocity"):
        # a rotation and its inverse in float64: equal to rounding
        np.testing.assert_allclose(imu[name], ref[name][::2], atol=1e-12)
    dots = np.abs(np.sum(imu["orientation"] * ref["orientation"][::2], axis=1))
    np.testing.assert_allclose(dots, 1.0, atol=1e-12)  # same rotation (q and -q alike)
    np.testing.assert_allclose(
        rec.messages("/imu/mag")["magnetic_field"],
        small_rec.messages("/imu/mag")["magnetic_field"][::2],
        atol=1e-18,
    )
    want = ref.stamp_ns[::2] + OFFSET_NS if time_base == "header" else ref.log_time_ns[::2]
    np.testing.assert_array_equal(imu.stamp_ns, want)
    analog = rec.analog()
    assert analog.channels == small_rec.analog().channels
    np.testing.assert_array_equal(analog.volts, small_rec.analog().volts)
    assert set(rec.streams) >= {"/vehicle/speed", "/hydraulics/oil_temperature"}
    assert rec.calibration is not None  # "table5" from the map: the file has none
    assert rec.calibration.sensor_set == "table5"


def test_mount_matrix_equals_rpy_and_scipy() -> None:
    rpy = ChannelMap.from_dict({"imu": {"mount_rpy_deg": [10.0, -20.0, 35.0]}})
    ref = Rotation.from_euler("ZYX", [35.0, -20.0, 10.0], degrees=True).as_matrix()
    np.testing.assert_allclose(rpy.mount.r, ref, atol=1e-15)
    mat = ChannelMap.from_dict({"imu": {"mount_matrix": ref.tolist()}})
    np.testing.assert_allclose(mat.mount.r, rpy.mount.r, atol=1e-15)
    q = quat_from_matrix(ref)
    np.testing.assert_allclose(Rotation.from_quat(q).as_matrix(), ref, atol=1e-12)


def test_foreign_csv_with_seconds(tmp_path: Path) -> None:
    t = np.arange(50) * 0.005
    rng = np.random.default_rng(0)
    acc = rng.normal(size=(50, 3))
    df = pd.DataFrame(
        {
            "time": t,
            "ax": acc[:, 0],
            "ay": acc[:, 1],
            "az": acc[:, 2],
            "gx": 0.0,
            "gy": 0.0,
            "gz": 0.0,
            "qx": 0.0,
            "qy": 0.0,
            "qz": 0.0,
            "qw": 1.0,
            "AI0": 3.0,
        }
    )
    path = tmp_path / "logger.csv"
    df.to_csv(path, index=False)
    cmap = ChannelMap.from_dict(
        {
            "imu": {"mount_rpy_deg": [0.0, 0.0, 90.0]},
            "analog": {"channels": {"acc_fl": "AI0"}},
            "csv": {
                "time_column": "time",
                "time_unit": "s",
                "time_origin_ns": 1_000,
                "imu": {
                    "linear_acceleration": ["ax", "ay", "az"],
                    "angular_velocity": ["gx", "gy", "gz"],
                    "orientation": ["qx", "qy", "qz", "qw"],
                },
            },
        }
    )
    rec = open_recording(path, channel_map=cmap)
    imu = rec.messages("/imu")
    np.testing.assert_array_equal(imu.stamp_ns, np.arange(50) * 5_000_000 + 1_000)
    # yaw 90 deg: IMU x points left, so body = (-y_imu, x_imu, z)
    np.testing.assert_allclose(
        imu["linear_acceleration"], np.column_stack([-acc[:, 1], acc[:, 0], acc[:, 2]]), atol=1e-12
    )
    analog = rec.analog()
    assert isinstance(analog, AnalogStream)
    assert analog.sample_period_ns == 5_000_000
    assert analog.channels == ("acc_fl",)


def test_channel_map_errors(tmp_path: Path, small_rec: Recording) -> None:
    with pytest.raises(RecordingError, match=r"the top level has unknown key 'imu_topic'"):
        ChannelMap.from_dict({"imu_topic": "/x"})
    with pytest.raises(RecordingError, match=r"mount_matrix must be a 3x3 rotation"):
        ChannelMap.from_dict({"imu": {"mount_matrix": [[1, 0, 0], [0, 1, 0], [0, 0, -1]]}})
    with pytest.raises(RecordingError, match=r"time_base 'gps' must be one of"):
        ChannelMap.from_dict({"time_base": "gps"})
    bad = tmp_path / "bad.toml"
    bad.write_text("imu = [", encoding="utf-8")
    with pytest.raises(RecordingError, match=r"channel map .*bad\.toml: not valid TOML"):
        ChannelMap.load(bad)
    path = write_recording(small_rec, tmp_path / "run.mcap")
    cmap = ChannelMap.from_dict({"imu": {"topic": "/sensors/imu"}}, source="m.toml")
    with pytest.raises(
        RecordingError,
        match=r"run\.mcap \(channel map m\.toml\): topic "
        r"'/sensors/imu' is missing; topics held",
    ):
        open_recording(path, channel_map=cmap)
    cmap = ChannelMap.from_dict(
        {"analog": {"topic": "/daq/analog", "channels": {"acc_fl": "AI0"}}}, source="m.toml"
    )
    with pytest.raises(RecordingError, match=r"analog channels \['AI0'\] are not in"):
        open_recording(path, channel_map=cmap)


def test_example_map_parses() -> None:
    cmap = ChannelMap.load(EXAMPLE)
    assert cmap.imu_topic == "/sensors/imu/data"
    assert len(cmap.analog_channels) == 12


# --- hostile and faulty channel maps (issue 11, item 7) ----------------------------------


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (
            {"imu": {"topic": "/i", "mount_rpy_dg": [180.0, 0.0, 90.0]}},
            (
                r"\[imu\] has unknown key 'mount_rpy_dg' \(did you mean 'mount_rpy_deg'\?\); "
                r"valid keys: topic, mount_rpy_deg, mount_matrix"
            ),
        ),
        ({"calibraton": "table5"}, r"unknown key 'calibraton' \(did you mean 'calibration'\?\)"),
        ({"csv": {"time_colum": "t"}}, r"\[csv\] has unknown key 'time_colum' \(did you mean"),
        (
            {"csv": {"imu": {"linear_accel": ["a", "b", "c"]}}},
            r"\[csv\.imu\] has unknown key 'linear_accel' \(did you mean 'linear_acceleration'",
        ),
        ({"analog": {"chanels": {}}}, r"\[analog\] has unknown key 'chanels' \(did you mean"),
        ({"mag": {"topik": "/m"}}, r"\[mag\] has unknown key 'topik' \(did you mean 'topic'\?\)"),
    ],
)
def test_unknown_keys_name_the_nearest_valid_key(data: dict, message: str) -> None:
    with pytest.raises(RecordingError, match=r"channel map m\.toml: .*" + message):
        ChannelMap.from_dict(data, source="m.toml")


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"imu": "a string"}, r"\[imu\] must be a table, got 'a string'"),
        (
            {"imu": {"mount_rpy_deg": ["a", 0.0, 0.0]}},
            r"\[imu\] mount_rpy_deg \[roll, pitch, yaw\]\[0\] must be a number, got 'a'",
        ),
        ({"imu": {"mount_rpy_deg": [1.0, 2.0]}}, r"mount_rpy_deg .* must list 3 numbers, got 2"),
        ({"imu": {"mount_rpy_deg": [1.0, 2.0, float("nan")]}}, r"\[2\] must be finite"),
        ({"imu": {"mount_matrix": [[1, 0, 0], [0, 1, 0], "x"]}}, r"mount_matrix\[2\] must be"),
        ({"imu": {"topic": 5}}, r"\[imu\] topic must be a string, got 5"),
        ({"topics": {"/vehicle/speed": 1}}, r"\[topics\] '/vehicle/speed' must be a string"),
        ({"topics": "x"}, r"\[topics\] must be a table"),
        ({"analog": {"channels": ["AI0"]}}, r"\[analog\.channels\] must be a table"),
        ({"version": "1"}, r"version must be an integer, got '1'"),
        ({"time_base": 3}, r"time_base must be a string, got 3"),
        ({"calibration": 5}, r"calibration must be a string, got 5"),
        ({"calibration": "table5", "calibration_file": "c.json"}, r"gives both calibration"),
        ({"csv": {"time_unit": "fortnight"}}, r"\[csv\] time_unit 'fortnight' must be one of"),
        ({"csv": {"time_origin_ns": 1.5}}, r"\[csv\] time_origin_ns must be an integer"),
        ({"csv": {"time_origin_ns": 2**70}}, r"time_origin_ns = .* must be <="),
        (
            {"csv": {"imu": {"orientation": ["qx", "qy", "qz"]}}},
            r"\[csv\.imu\] orientation must list 4 strings, got 3",
        ),
        ([1, 2], r"the map must be a table"),
    ],
)
def test_values_are_type_checked(data: object, message: str) -> None:
    with pytest.raises(RecordingError, match=r"channel map m\.toml: .*" + message):
        ChannelMap.from_dict(data, source="m.toml")  # type: ignore[arg-type]


def test_calibration_file_must_be_a_small_regular_file(tmp_path: Path) -> None:
    big = tmp_path / "big.json"
    with big.open("wb") as fh:  # sparse: no disk used
        fh.truncate(64 * 1024**2)
    fifo = tmp_path / "cal.fifo"
    os.mkfifo(fifo)
    link = tmp_path / "zero.json"
    link.symlink_to("/dev/zero")
    for name, why in (
        ("/dev/zero", r"is not a regular file \(a character device\)"),
        (str(link), r"is not a regular file \(a character device\)"),
        (str(fifo), r"is not a regular file \(a FIFO\)"),
        (str(tmp_path), r"is not a regular file \(a directory\)"),
        (str(big), r"is 67108864 bytes, more than the 4194304 bytes allowed"),
        (str(tmp_path / "missing.json"), r"cannot be read: No such file"),
    ):
        with pytest.raises(
            RecordingError, match=r"channel map .*m\.toml: calibration: calibration file .*: " + why
        ):
            ChannelMap.from_dict({"calibration_file": name}, source=str(tmp_path / "m.toml"))


def test_channel_map_file_itself_is_read_bounded(tmp_path: Path) -> None:
    fifo = tmp_path / "map.toml"
    os.mkfifo(fifo)
    with pytest.raises(RecordingError, match=r"channel map .*map\.toml: is not a regular file"):
        ChannelMap.load(fifo)


def test_foreign_csv_with_a_corrupt_cell_names_line_and_column(tmp_path: Path) -> None:
    path = tmp_path / "other.csv"
    path.write_text("time,AI0\n0.000,1.5\n0.001,oops\n0.002,1.7\n", encoding="utf-8")
    cmap = ChannelMap.from_dict(
        {
            "analog": {"channels": {"acc_fl": "AI0"}},
            "csv": {"time_column": "time", "time_unit": "s"},
        },
        source="m.toml",
    )
    with pytest.raises(RecordingError, match=r"other\.csv .*line 3, column 'AI0': 'oops' is not"):
        open_recording(path, channel_map=cmap)
    path.write_text("time,AI0\n0.000,1.5\nlater,1.6\n", encoding="utf-8")
    with pytest.raises(RecordingError, match=r"line 3, column 'time': 'later' is not a number"):
        open_recording(path, channel_map=cmap)
    path.write_text("time,AI0\n0.000,1.5\n1e300,1.6\n", encoding="utf-8")
    with pytest.raises(RecordingError, match=r"line 3, time column 'time': 1e\+300 s is empty"):
        open_recording(path, channel_map=cmap)


@pytest.fixture(scope="module")
def ingest_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder with one small good recording, for the CLI tests of bad channel maps."""
    from tests.recording.example import example_recording

    d = tmp_path_factory.mktemp("cm_ingest")
    (d / "recs").mkdir()
    write_recording(example_recording(0.5, seed=5), d / "recs" / "run.mcap")
    return d


@pytest.mark.parametrize(
    ("body", "message"),
    [
        (
            '[imu]\ntopic = "/imu"\nmount_rpy_dg = [180.0, 0.0, 90.0]\n',
            "did you mean 'mount_rpy_deg'",
        ),
        ('imu = "a string"\n', r"\[imu\] must be a table, got 'a string'"),
        ('[imu]\nmount_rpy_deg = ["a", 0.0, 0.0]\n', r"must be a number, got 'a'"),
        ('calibration_file = "cal.fifo"\n', r"is not a regular file \(a FIFO\)"),
    ],
    ids=["misspelt-key", "imu-string", "rpy-string", "fifo"],
)
def test_cli_ingest_rejects_a_bad_channel_map(ingest_dir: Path, body: str, message: str) -> None:
    from tests.hostile import fieldkit_capped

    cmap = ingest_dir / f"map-{abs(hash(body))}.toml"
    cmap.write_text(body, encoding="utf-8")
    fifo = ingest_dir / "cal.fifo"
    if not fifo.exists():
        os.mkfifo(fifo)
    store = ingest_dir / f"store-{cmap.stem}"
    res = fieldkit_capped(
        "ingest", ingest_dir / "recs", "--store", store, "--channel-map", cmap, timeout_s=120
    )
    res.assert_clean_failure()
    assert res.returncode != 0
    assert re.search(message, res.stderr), res.stderr
    assert str(cmap) in res.stderr
