"""ROS 2 bags (a directory with ``metadata.yaml``; sqlite3 or mcap storage), via rosbags.

The run metadata and the calibration travel in the bag's ``custom_data`` (rosbag2
metadata version 6+): the key :data:`RUN_KEY` holds the ``run`` record as JSON, and
:data:`CALIBRATION_KEY` the calibration JSON. Messages are ROS 2 CDR; fieldkit's own types
(``fieldkit_msgs/msg/*``) are registered in the bag's type descriptions, so
``ros2 bag info`` and rosbags read the bag as it is.

rosbags decompresses mcap chunks and zstd-compressed storage files without a bound on the
output; before the bag is opened, every chunk of every ``.mcap`` storage file is claimed
from the bag's :class:`~fieldkit.recording.budget.Budget` and checked to expand no further
than it declares (:func:`fieldkit.recording.mcap.check_chunks`), and a ``.zstd`` storage
file is measured by a bounded streaming decompression.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from rosbags.rosbag2 import Reader, Writer
from rosbags.rosbag2.enums import StoragePlugin
from rosbags.typesys.store import Typestore

from fieldkit.core.errors import CalibrationError, RecordingError
from fieldkit.recording import budget, codec, schemas
from fieldkit.recording.mcap import check_chunks
from fieldkit.recording.model import (
    RUN_METADATA_NAME,
    ReadProblem,
    Recording,
    decode_metadata,
    encode_metadata,
)
from fieldkit.sensors.calibration import Calibration

RUN_KEY = f"fieldkit.{RUN_METADATA_NAME}"
"""custom_data key of the run metadata (JSON object of strings)."""
CALIBRATION_KEY = "fieldkit.calibration"
"""custom_data key of the calibration JSON."""
_STORAGE = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}


def write_rosbag2(rec: Recording, path: str | Path, *, storage: str = "sqlite3") -> None:
    """Write ``rec`` as a ROS 2 bag directory (built under a temporary name, then renamed).

    Parameters
    ----------
    rec
        The recording.
    path
        Bag directory to create; it must not exist.
    storage
        ``"sqlite3"`` (default) or ``"mcap"``.
    """
    target = Path(path)
    if storage not in _STORAGE:
        raise RecordingError(f"{target}: unknown rosbag2 storage {storage!r}; use sqlite3 or mcap")
    if target.exists():
        raise RecordingError(f"{target} exists already; fieldkit does not overwrite bags")
    # Built as <parent>/.<name>.tmp/<name> so the storage file inside gets the final name.
    scratch = target.with_name(f".{target.name}.tmp")
    shutil.rmtree(scratch, ignore_errors=True)
    scratch.mkdir(parents=True)
    tmp = scratch / target.name
    store = schemas.ros2_typestore()
    try:
        with Writer(tmp, version=9, storage_plugin=_STORAGE[storage]) as w:
            w.set_custom_data(RUN_KEY, json.dumps(encode_metadata(rec.metadata), sort_keys=True))
            if rec.calibration is not None:
                w.set_custom_data(CALIBRATION_KEY, rec.calibration.to_json())
            conns = {
                t: w.add_connection(t, s.msgtype, typestore=store) for t, s in rec.streams.items()
            }
            encoded = {t: codec.encode_stream(store, s) for t, s in rec.streams.items()}
            events = [
                (int(lt), t, j) for t, (log, _) in encoded.items() for j, lt in enumerate(log)
            ]
            events.sort(key=lambda e: e[0])
            for lt, t, j in events:
                w.write(conns[t], lt, encoded[t][1][j])
        tmp.rename(target)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def _store_for(reader: Reader, problems: list[ReadProblem], source: str) -> Typestore:
    return schemas.typestore_for(
        False,
        [(c.msgtype, c.msgdef.data or None, (c.topic,)) for c in reader.connections],
        lambda topic, what: problems.append(ReadProblem(source, topic, what)),
    )


def _check_storage(bag: Path, max_decompressed: int | None) -> None:
    """Bound what the bag's storage files decompress to, before rosbags opens them."""
    files = [p for p in sorted(bag.iterdir()) if p.is_file()] if bag.is_dir() else [bag]
    limit = budget.Budget.for_file(str(bag), sum(p.stat().st_size for p in files), max_decompressed)
    for f in files:
        if f.suffix == ".mcap":
            check_chunks(f, limit)
        elif f.suffix == ".zstd":
            _check_zstd_file(f, limit)


def _check_zstd_file(path: Path, limit: budget.Budget) -> None:
    import zstandard  # a dependency of mcap; imported where needed

    piece = 1 << 20
    total = 0
    try:
        with path.open("rb") as fh:
            reader = zstandard.ZstdDecompressor().stream_reader(fh, read_across_frames=True)
            while part := reader.read(piece):
                total += len(part)
                if total > limit.limit - limit.used:
                    break
    except zstandard.ZstdError:
        pass  # damaged: rosbags reports it
    limit.claim(total, f"the zstd-compressed storage file {path.name}")


def _custom_text(custom: dict[object, object], key: str, source: str) -> str | None:
    """A ``custom_data`` value, which must be a string (JSON inside)."""
    if key not in custom:
        return None
    value = custom[key]
    if not isinstance(value, str):
        raise RecordingError(
            f"{source}: metadata.yaml custom_data field {key!r} must be a string of JSON, "
            f"got {type(value).__name__}"
        )
    return value


def _run_record(text: str | None, source: str) -> object:
    """The run record of the :data:`RUN_KEY` JSON (validated by decode_metadata)."""
    if text is None:
        return {}
    try:
        return json.loads(text)
    except (ValueError, RecursionError) as err:
        raise RecordingError(
            f"{source}: metadata.yaml custom_data field {RUN_KEY!r} is not JSON: {err}"
        ) from err


def read_rosbag2(path: str | Path, *, max_decompressed: int | None = None) -> Recording:
    """Read a ROS 2 bag directory (read-only).

    Parameters
    ----------
    path
        The bag directory.
    max_decompressed
        Limit on the total decompressed size of the bag's storage [bytes]; None:
        :func:`fieldkit.recording.budget.default_limit` of the storage's size.

    Raises
    ------
    RecordingError
        If the bag cannot be opened or read (wrapping rosbags' error, naming the bag), its
        storage declares or expands to more than the limit, or a custom_data field has the
        wrong type.
    """
    source = str(path)
    problems: list[ReadProblem] = []
    payloads: dict[str, list[bytes]] = {}
    times: dict[str, list[int]] = {}
    try:
        _check_storage(Path(path), max_decompressed)
    except OSError as err:
        raise RecordingError(f"{source}: cannot be read: {err}") from err
    try:
        with Reader(path) as reader:
            # rosbags keeps custom_data on the directory reader's metadata (no public getter)
            meta = getattr(getattr(reader, "storage", None), "metadata", None)
            raw_custom = getattr(meta, "custom", None) or {}
            if not isinstance(raw_custom, dict):
                raise RecordingError(
                    f"{source}: metadata.yaml custom_data must be a map of names to strings, "
                    f"got {type(raw_custom).__name__}"
                )
            custom: dict[object, object] = dict(raw_custom)
            store = _store_for(reader, problems, source)
            types = {c.topic: c.msgtype for c in reader.connections}
            for conn, timestamp, raw in reader.messages():
                payloads.setdefault(conn.topic, []).append(bytes(raw))
                times.setdefault(conn.topic, []).append(timestamp)
    except RecordingError:
        raise
    except Exception as err:  # rosbags' ReaderError, sqlite3 errors, yaml errors
        raise RecordingError(f"{source}: cannot read the ROS 2 bag: {err}") from err
    streams = codec.decode_topics(
        store, types, times, payloads, source=source, problems=problems, ros1=False
    )
    run_text = _custom_text(custom, RUN_KEY, source)
    meta_raw = _run_record(run_text, source)
    if run_text is None:
        problems.append(ReadProblem(source, "", f"no {RUN_KEY!r} in the bag's custom_data"))
    calibration = None
    cal_text = _custom_text(custom, CALIBRATION_KEY, source)
    if cal_text is not None:
        try:
            calibration = Calibration.from_json(cal_text, source=source)
        except (CalibrationError, ValueError, TypeError, RecursionError) as err:
            problems.append(ReadProblem(source, "", f"the calibration is unusable: {err}"))
    return Recording(
        metadata=decode_metadata(meta_raw, source=source),
        calibration=calibration,
        streams=streams,
        source=source,
        format="rosbag2",
        problems=problems,
    )
