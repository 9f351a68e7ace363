"""A run as an SI MCAP for PlotJuggler and Foxglove: one topic per channel.

Every channel of the run (the derived ones, ``body_acc``, ``pitch``, ``corner_acc_fl`` ...,
and the calibrated analog channels by their names) is a topic :data:`TOPIC_PREFIX` +
name with messages of type :data:`SAMPLE_TYPE` (``std_msgs/Header header``, ``float64
value``), ROS 2 CDR with the ``ros2msg`` schema embedded, so ``mcap_ros2``, ``rosbags``,
PlotJuggler and Foxglove decode it without fieldkit. A message's header stamp, log time and
publish time are the run's start plus its ``t`` [ns]. Each channel record's metadata holds
``unit`` (the value's SI unit) and ``channel`` (the run's column name). Metadata records:
``run`` (run id, campaign, controller, run index, target speed [m/s], start [ns]) and
:data:`~fieldkit.export._common.META_JSON_KEY` (the whole run document as JSON under
``json``). Written by :func:`fieldkit.recording.mcap_writer.write_mcap_file` (every
channel's messages laid out at once, zstd chunks); the layout and the throughput:
``docs/export.md``.
"""

from __future__ import annotations

import re
from functools import cache
from pathlib import Path

import numpy as np

from fieldkit._version import __version__
from fieldkit.core.atomic import NEW_FILE_MODE, atomic_path
from fieldkit.core.run import Run
from fieldkit.export._common import (
    META_JSON_KEY,
    ExportError,
    channels,
    run_json,
    run_metadata,
    time_s,
    unit,
    values,
)
from fieldkit.recording.mcap_writer import write_mcap_file
from fieldkit.recording.model import RUN_METADATA_NAME

TOPIC_PREFIX = "/fieldkit/"
"""Topic of a channel: this prefix plus the channel name (non-ROS characters as ``_``)."""
SAMPLE_TYPE = "fieldkit_msgs/msg/Sample"
"""Message type of every channel topic."""
SAMPLE_MSG = "std_msgs/Header header\nfloat64 value\n"
"""``ros2msg`` definition of :data:`SAMPLE_TYPE`: one value [the topic's unit] and its stamp."""
VALUE_FIELD = "value"
"""Field of :data:`SAMPLE_TYPE` holding the value (PlotJuggler: ``/fieldkit/<name>/value``,
Foxglove: ``/fieldkit/<name>.value``)."""
CHUNK_BYTES = 1 << 20
"""Uncompressed size at which a chunk is closed [bytes]."""

_PAYLOAD = np.dtype(
    [
        ("encap", "<u4"),
        ("sec", "<i4"),
        ("nanosec", "<u4"),
        ("frame_len", "<u4"),
        ("frame", "u1"),
        ("pad", "u1", (3,)),
        ("value", "<f8"),
    ]
)
"""A CDR little-endian Sample with an empty frame id: 4-byte encapsulation header
``00 01 00 00``, stamp, string length 1 and its NUL, padding to 8, the float64."""
_CDR_LE = 0x00000100  # bytes 00 01 00 00 read as little-endian u4
_NOT_TOPIC = re.compile(r"[^A-Za-z0-9_]")


@cache
def sample_schema() -> bytes:
    """The ``ros2msg`` schema text of :data:`SAMPLE_TYPE` with its dependencies."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    store.register(get_types_from_msg(SAMPLE_MSG, SAMPLE_TYPE))
    text, _ = store.generate_msgdef(SAMPLE_TYPE, ros_version=2)
    return text.encode()


def topic_for(name: str) -> str:
    """The topic of channel ``name``: ``"/fieldkit/body_acc"``."""
    token = _NOT_TOPIC.sub("_", name)
    if not token or token[0].isdigit():
        token = f"c_{token}"
    return TOPIC_PREFIX + token


def payloads(stamp_ns: np.ndarray, x: np.ndarray) -> np.ndarray:
    """CDR payloads of one channel's samples, shape ``(n, 28)`` bytes."""
    rows = np.zeros(len(x), dtype=_PAYLOAD)
    rows["encap"] = _CDR_LE
    rows["sec"] = stamp_ns // 10**9
    rows["nanosec"] = stamp_ns % 10**9
    rows["frame_len"] = 1
    rows["value"] = x
    return rows.view(np.uint8).reshape(len(x), _PAYLOAD.itemsize)


def write_si_mcap(run: Run, path: Path) -> Path:
    """Write ``run`` to ``path`` as an SI MCAP (atomically) and return the path.

    Raises
    ------
    ExportError
        Two channel names map to one topic, or the run's times do not fit int64 ns.
    """
    names = channels(run)
    topics: dict[str, str] = {}
    for name in names:
        topic = topic_for(name)
        if topic in topics:
            raise ExportError(
                f"run {run.meta.run_id!r}: channels {topics[topic]!r} and {name!r} both map "
                f"to topic {topic}; rename one of them"
            )
        topics[topic] = name
    t = time_s(run)
    if t.size and not (np.isfinite(t).all() and np.abs(t).max() < 9e9):
        raise ExportError(f"run {run.meta.run_id!r}: its time column is not finite or too long")
    stamp = int(run.meta.start_time_ns) + np.rint(t * 1e9).astype(np.int64)
    if stamp.size and (stamp.min() < 0 or stamp.max() >= 2**31 * 10**9):
        raise ExportError(
            f"run {run.meta.run_id!r}: stamps outside 1970..2038 do not fit a ROS 2 "
            "builtin_interfaces/Time; fix the run's start_time_ns"
        )
    groups = [(cid, stamp, payloads(stamp, values(run, name))) for cid, name in enumerate(names)]
    with atomic_path(path, durable=False, mode=NEW_FILE_MODE) as tmp, tmp.open("wb") as fh:
        write_mcap_file(
            fh,
            library=f"fieldkit {__version__}",
            metadata=[
                (RUN_METADATA_NAME, run_metadata(run)),
                (META_JSON_KEY, {"json": run_json(run)}),
            ],
            attachments=[],
            schemas=[(SAMPLE_TYPE, sample_schema())],
            channels=[(topic, 0) for topic in topics],
            channel_metadata=[{"unit": unit(run, name), "channel": name} for name in names],
            groups=groups,
            compression="zstd",
            chunk_size=CHUNK_BYTES,
        )
    return path
