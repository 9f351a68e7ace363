"""Helpers for the recording tests."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from fieldkit.core.errors import RecordingError
from fieldkit.recording import AnalogStream, MessageStream, Recording


def assert_same_streams(a: Recording, b: Recording, *, log_times: bool = True) -> None:
    """Every stream of ``a`` is in ``b`` with identical values and stamps.

    Values are compared exactly: volts are float32 and fields float64 in both the model and
    every format, so a lossless round trip gives back the same bits.
    """
    assert set(a.streams) <= set(b.streams)
    for topic, x in a.streams.items():
        y = b.streams[topic]
        assert type(x) is type(y), topic
        np.testing.assert_array_equal(x.stamp_ns, y.stamp_ns, err_msg=topic)
        if log_times:
            np.testing.assert_array_equal(x.log_time_ns, y.log_time_ns, err_msg=topic)
        if isinstance(x, AnalogStream):
            assert isinstance(y, AnalogStream)
            assert x.channels == y.channels
            assert x.sample_period_ns == y.sample_period_ns
            np.testing.assert_array_equal(x.volts, y.volts)
        else:
            assert isinstance(x, MessageStream)
            assert isinstance(y, MessageStream)
            assert x.msgtype == y.msgtype
            assert x.frame_id == y.frame_id
            for name, value in x.fields.items():
                np.testing.assert_array_equal(
                    np.asarray(value), y.fields[name], err_msg=f"{topic} {name}"
                )


def assert_damage_reads_or_fails_in_one_line(
    whole: Path, read: Callable[[Path], object], *, cases: int = 60, seed: int = 7
) -> None:
    """Random byte damage (seeded) to ``whole``: ``read`` gives a recording or a one-line
    RecordingError, nothing else."""
    data = np.frombuffer(whole.read_bytes(), dtype=np.uint8)
    rng = np.random.default_rng(seed)
    bad = whole.with_name("bad" + whole.suffix)
    for _ in range(cases):
        d = data.copy()
        at = rng.integers(0, len(d), rng.integers(1, 8))
        d[at] = rng.integers(0, 256, len(at))
        bad.write_bytes(d.tobytes())
        try:
            read(bad)
        except RecordingError as err:
            message = str(err)
            assert "\n" not in message, message
