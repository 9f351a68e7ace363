"""Quality checks on their own: what each flag says and when it is an error."""

from __future__ import annotations

import numpy as np
import pytest

from fieldkit.ingest.pipeline import recording_to_run
from fieldkit.ingest.quality import (
    QualityThresholds,
    analog_flags,
    speed_flags,
    truncation_flags,
)
from fieldkit.recording.model import MessageStream, Truncation
from fieldkit.sensors import sensor_set
from tests.ingest.ingest_helpers import make_recording

TH = QualityThresholds()
CAL = sensor_set("table5").calibration()


def test_broken_wire_reads_out_of_range() -> None:
    volts = np.full(1000, 3.0)  # 0 g on a 1-5 V accelerometer
    volts[500:] = 0.0  # the wire breaks: a live zero reads 0 V
    [flag] = analog_flags("acc_fl", volts, CAL["acc_fl"], TH)
    assert flag.code == "out_of_range"
    assert flag.severity == "error"
    assert "500 samples (50.00%)" in flag.message
    assert "broken wire" in flag.message
    assert analog_flags("acc_fl", np.full(1000, 3.0), CAL["acc_fl"], TH) == []


def test_brief_saturation_warns_long_saturation_is_an_error() -> None:
    volts = np.full(10_000, 3.0)
    volts[:5] = 5.0  # 0.05 % at the top of the span
    [flag] = analog_flags("acc_fl", volts, CAL["acc_fl"], TH)
    assert (flag.code, flag.severity) == ("saturation", "warning")
    volts[:500] = 5.0  # 5 %
    [flag] = analog_flags("acc_fl", volts, CAL["acc_fl"], TH)
    assert flag.severity == "error"


@pytest.mark.parametrize(("factor", "flagged"), [(1.0, False), (1.09, False), (0.85, True)])
def test_speed_band(factor: float, flagged: bool) -> None:
    target = 15 / 3.6
    flags = speed_flags(np.full(100, target * factor), target, TH)
    assert bool(flags) is flagged


def test_truncation_says_where_the_file_stops() -> None:
    trunc = Truncation(byte_offset=123_456, log_time_ns=3_500_000_000, what="cut inside a chunk")
    [flag] = truncation_flags(trunc, "a.mcap", start_ns=1_000_000_000)
    assert flag.severity == "error"
    assert flag.message.startswith("a.mcap: cut inside a chunk at byte 123456")
    assert "t=2.500 s" in flag.message


def test_imu_without_orientation_gets_it_estimated() -> None:
    rec = make_recording(2.0)
    imu = rec.messages("/imu")
    fields = dict(imu.fields, orientation=np.zeros((len(imu), 4)))
    rec.streams["/imu"] = MessageStream("/imu", imu.msgtype, imu.log_time_ns, imu.stamp_ns, fields)
    run = recording_to_run(rec)  # tests/ingest/test_orientation.py checks it against truth
    assert run.meta.extra["orientation"]["source"] == "estimated"
    assert run.meta.extra["orientation"]["reason"] == "all 400 quaternions are zero or not unit"


def test_optional_stream_with_one_message_is_dropped_not_fatal() -> None:
    rec = make_recording(2.0)
    oil = rec.messages("/hydraulics/oil_temperature")
    rec.streams[oil.topic] = MessageStream(
        oil.topic,
        oil.msgtype,
        oil.log_time_ns[:1],
        oil.stamp_ns[:1],
        {k: v[:1] for k, v in oil.fields.items()},
    )
    run = recording_to_run(rec)
    assert "oil_temperature" not in run.data.columns
    [flag] = [q for q in run.quality if q.code == "missing_topic"]
    assert flag.channel == "/hydraulics/oil_temperature"
    assert run.usable
