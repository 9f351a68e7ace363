"""ROS 1 bags (format 2.0), via rosbags.

ROS 1 bags have no place for file metadata, so fieldkit writes one ``std_msgs/msg/String``
message on :data:`METADATA_TOPIC` at the recording's first log time; its ``data`` is JSON
``{"run": {...}, "calibration": {...}}``. fieldkit's own types are written with their full
message definitions (and MD5 sums) in the connection records, so rosbag and rosbags tools
read them. Chunks are lz4-compressed.

rosbags decompresses a chunk without a bound on its output; before it reads a message,
each chunk's declared uncompressed size (the ``size`` field of its header) is claimed from
the bag's :class:`~fieldkit.recording.budget.Budget` and its decompressor is replaced by
one bounded to that size.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from rosbags.rosbag1 import Reader, Writer
from rosbags.rosbag1.reader import Header, RecordType
from rosbags.typesys.store import Typestore

from fieldkit.core.atomic import atomic_path
from fieldkit.core.errors import CalibrationError, RecordingError
from fieldkit.recording import budget, codec, schemas
from fieldkit.recording.model import (
    RUN_METADATA_NAME,
    ReadProblem,
    Recording,
    decode_metadata,
    encode_metadata,
)
from fieldkit.sensors.calibration import Calibration

METADATA_TOPIC = "/fieldkit/metadata"
"""Topic of the one message that carries the run metadata and calibration."""
_STRING = "std_msgs/msg/String"


def write_rosbag1(rec: Recording, path: str | Path) -> None:
    """Write ``rec`` as a ROS 1 bag (to a temporary name, then renamed; ``path`` must not exist)."""
    target = Path(path)
    if target.exists():
        raise RecordingError(f"{target} exists already; fieldkit does not overwrite bags")
    store = schemas.ros1_typestore()
    # the bag writer creates its file itself (exclusively): the temporary is only named
    with atomic_path(target, durable=False, create=False) as tmp:
        w = Writer(tmp)
        w.set_compression(Writer.CompressionFormat.LZ4)
        with w:
            encoded = {t: codec.encode_stream(store, s, ros1=True) for t, s in rec.streams.items()}
            first = min((int(log[0]) for log, _ in encoded.values() if len(log)), default=0)
            meta: dict[str, Any] = {RUN_METADATA_NAME: encode_metadata(rec.metadata)}
            if rec.calibration is not None:
                meta["calibration"] = rec.calibration.to_dict()
            mconn = w.add_connection(METADATA_TOPIC, _STRING, typestore=store)
            msg = store.types[_STRING](data=json.dumps(meta, sort_keys=True))
            w.write(mconn, first, store.serialize_ros1(msg, _STRING))
            conns = {
                t: w.add_connection(t, s.msgtype, typestore=store) for t, s in rec.streams.items()
            }
            events = [
                (int(lt), t, j) for t, (log, _) in encoded.items() for j, lt in enumerate(log)
            ]
            events.sort(key=lambda e: e[0])
            for lt, t, j in events:
                w.write(conns[t], lt, encoded[t][1][j])


def _store_for(reader: Reader, problems: list[ReadProblem], source: str) -> Typestore:
    return schemas.typestore_for(
        True,
        [(c.msgtype, c.msgdef.data, (c.topic,)) for c in reader.connections],
        lambda topic, what: problems.append(ReadProblem(source, topic, what)),
    )


_WORK = 4
"""A chunk decompressed again (rosbags re-reads a chunk whenever messages of several chunks
interleave in time) counts again; all decompression together may reach this multiple of
the limit."""


def _bound_chunks(reader: Reader, limit: budget.Budget) -> None:
    """Claim each chunk's declared size and give it a decompressor bounded to that size."""
    assert reader.bio is not None
    work = budget.Budget(limit.source, _WORK * limit.limit)
    for pos, chunk in list(reader.chunks.items()):
        where = f"the chunk at byte {pos}"
        reader.bio.seek(pos)
        header = Header.read(reader.bio, RecordType.CHUNK)
        compression = header.get_string("compression")
        declared = header.get_uint32("size")
        limit.claim(declared, where)

        def bounded(
            data: bytes,
            compression: str = compression,
            declared: int = declared,
            where: str = where,
        ) -> bytes:
            work.claim(declared, f"{where}, decompressed once more,")
            try:
                return budget.decompress(data, compression, declared, where)
            except budget.OversizeError as err:
                raise RecordingError(f"{limit.source}: {err}; the bag is refused") from err

        reader.chunks[pos] = chunk._replace(decompressor=bounded)


def _metadata(
    text: str, source: str, problems: list[ReadProblem]
) -> tuple[Any, Calibration | None]:
    """The run record and the calibration of the metadata message's JSON text.

    Raises
    ------
    RecordingError
        If the ``run`` record is not a map of strings (naming the bag and the field).
    """
    try:
        meta = json.loads(text)
    except (ValueError, RecursionError) as err:
        problems.append(ReadProblem(source, METADATA_TOPIC, f"metadata is not JSON: {err}"))
        return {}, None
    if not isinstance(meta, dict):
        problems.append(
            ReadProblem(
                source,
                METADATA_TOPIC,
                f"metadata must be a JSON object with 'run' and 'calibration', "
                f"got {type(meta).__name__}; ignored",
            )
        )
        return {}, None
    run = meta.get(RUN_METADATA_NAME, {})
    if not isinstance(run, dict):
        raise RecordingError(
            f"{source} [{METADATA_TOPIC}]: metadata field {RUN_METADATA_NAME!r} must be a "
            f"JSON object of strings, got {type(run).__name__}"
        )
    calibration = None
    if "calibration" in meta:
        cal = meta["calibration"]
        try:
            if not isinstance(cal, dict):
                raise CalibrationError(
                    f"{source}: metadata field 'calibration' must be a JSON object, "
                    f"got {type(cal).__name__}"
                )
            calibration = Calibration.from_json(json.dumps(cal), source=source)
        except (CalibrationError, ValueError, TypeError, RecursionError) as err:
            problems.append(ReadProblem(source, METADATA_TOPIC, f"calibration unusable: {err}"))
    return run, calibration


def read_rosbag1(path: str | Path, *, max_decompressed: int | None = None) -> Recording:
    """Read a ROS 1 bag (read-only).

    Parameters
    ----------
    path
        The bag.
    max_decompressed
        Limit on the total decompressed size of the bag's chunks [bytes]; None:
        :func:`fieldkit.recording.budget.default_limit` of the bag's size.

    Raises
    ------
    RecordingError
        If the bag cannot be opened or read (wrapping rosbags' error, naming the bag), or
        its chunks declare or expand to more than the limit.
    """
    source = str(path)
    problems: list[ReadProblem] = []
    payloads: dict[str, list[bytes]] = {}
    times: dict[str, list[int]] = {}
    meta_text: str | None = None
    try:
        size = Path(path).stat().st_size
    except OSError as err:
        raise RecordingError(f"{source}: cannot be read: {err}") from err
    limit = budget.Budget.for_file(source, size, max_decompressed)
    try:
        with Reader(path) as reader:
            _bound_chunks(reader, limit)
            store = _store_for(reader, problems, source)
            types = {c.topic: c.msgtype for c in reader.connections}
            for conn, timestamp, raw in reader.messages():
                if conn.topic == METADATA_TOPIC:
                    meta_text = str(getattr(store.deserialize_ros1(raw, _STRING), "data", ""))
                    continue
                payloads.setdefault(conn.topic, []).append(bytes(raw))
                times.setdefault(conn.topic, []).append(timestamp)
    except RecordingError:
        raise
    except Exception as err:  # rosbags' ReaderError and what a damaged bag raises
        raise RecordingError(f"{source}: cannot read the ROS 1 bag: {err}") from err
    streams = codec.decode_topics(
        store, types, times, payloads, source=source, problems=problems, ros1=True
    )
    run: Any = {}
    calibration = None
    if meta_text is None:
        problems.append(ReadProblem(source, METADATA_TOPIC, "no fieldkit metadata message"))
    else:
        run, calibration = _metadata(meta_text, source, problems)
    return Recording(
        metadata=decode_metadata(run, source=source),
        calibration=calibration,
        streams=streams,
        source=source,
        format="rosbag1",
        problems=problems,
    )
