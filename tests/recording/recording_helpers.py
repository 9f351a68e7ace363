"""Helpers for the recording tests."""

from __future__ import annotations

import numpy as np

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
