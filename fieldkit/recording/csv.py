"""The DAQ's CSV export: one ``.csv`` per run and a ``.csv.json`` sidecar.

The CSV (UTF-8, comma-separated, ``.`` decimal point) has one header line. The first
column is ``t_ns``, the header stamp in integer nanoseconds since the Unix epoch; every
other column is named ``<name> [<unit>]``: analog DAQ channels by channel name in volts
(``acc_fl [V]``), message fields as ``<topic>:<field>[.<axis>]`` (``/imu:linear_acceleration.z
[m/s^2]``). A row holds every stream sampled at that stamp; cells of streams not sampled
then are empty. (When a stream repeats a stamp, the repeats go on further rows.)

The sidecar ``<file>.csv.json`` holds what a CSV cannot: the format tag and version, the
``run`` metadata, the calibration, and per stream its topic, message type, frame id, the
columns of each field and their dtype, and for the analog stream the sample period and
block size. A CSV export has one clock: reading it sets each message's log time to its
stamp. A CSV without a sidecar (another logger's export) is read through a channel map
(:mod:`fieldkit.recording.channelmap`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from fieldkit.core import schema as _schema
from fieldkit.core.atomic import NEW_FILE_MODE, atomic_path
from fieldkit.core.errors import CalibrationError, RecordingError
from fieldkit.core.files import read_bounded_text
from fieldkit.core.schema import Error
from fieldkit.recording import codec
from fieldkit.recording.messages import FIELD_MAP
from fieldkit.recording.model import (
    AnalogStream,
    MessageStream,
    ReadProblem,
    Recording,
    Stream,
    decode_metadata,
    encode_metadata,
)
from fieldkit.sensors.calibration import Calibration

FORMAT = "fieldkit.csv"
VERSION = 1
TIME_COLUMN = "t_ns"
"""Name of the time column: header stamps [ns since the Unix epoch]."""


def _sidecar_path(path: str | Path) -> Path:
    """The sidecar JSON of a CSV recording: ``<file>.json`` beside it."""
    p = Path(path)
    return p.with_name(p.name + ".json")


def _columns(
    topic: str, msgtype: str, field: str, value: np.ndarray[Any, Any], unit: str
) -> list[str]:
    suffix = f" [{unit}]" if unit else ""
    if value.ndim == 1:
        return [f"{topic}:{field}{suffix}"]
    leaves = FIELD_MAP.get(msgtype, {}).get(field, ())
    if len(leaves) == value.shape[1]:  # a stacked vector: name the axes (x, y, z, w)
        names = [leaf.rsplit(".", 1)[-1] for leaf in leaves]
    else:  # an array field: number the elements
        names = [str(i) for i in range(value.shape[1])]
    return [f"{topic}:{field}.{a}{suffix}" for a in names]


def _frame(stream: Stream) -> tuple[pd.DataFrame, dict[str, Any]]:
    if isinstance(stream, AnalogStream):
        cols = [f"{c} [V]" for c in stream.channels]
        df = pd.DataFrame(stream.volts, columns=cols)
        sizes = np.diff(np.append(stream.block_starts, len(stream)))
        info: dict[str, Any] = {
            "kind": "analog",
            "msgtype": stream.msgtype,
            "frame_id": stream.frame_id,
            "channels": dict(zip(stream.channels, cols, strict=True)),
            "sample_period_ns": stream.sample_period_ns,
            "block_size": int(sizes.max()) if len(sizes) else 0,
        }
    else:
        parts: dict[str, np.ndarray[Any, Any]] = {}
        fields: dict[str, Any] = {}
        for name, value in stream.fields.items():
            v = np.asarray(value)
            names = _columns(stream.topic, stream.msgtype, name, v, stream.units.get(name, ""))
            v2 = v.reshape(len(v), -1)
            for j, col in enumerate(names):
                parts[col] = v2[:, j]
            fields[name] = {"columns": names, "dtype": v.dtype.str, "ndim": v.ndim}
        df = pd.DataFrame(parts)
        info = {
            "kind": "messages",
            "msgtype": stream.msgtype,
            "frame_id": stream.frame_id,
            "fields": fields,
            "units": dict(stream.units),
        }
    stamps = np.asarray(stream.stamp_ns, dtype=np.int64)
    df.insert(0, TIME_COLUMN, stamps)
    df["_occ"] = df.groupby(TIME_COLUMN).cumcount()
    return df.set_index([TIME_COLUMN, "_occ"]), info


def write_csv(rec: Recording, path: str | Path) -> None:
    """Write ``rec`` as a CSV export and its sidecar JSON (each via a temporary file)."""
    target = Path(path)
    frames = []
    streams: dict[str, Any] = {}
    for topic, stream in rec.streams.items():
        df, info = _frame(stream)
        frames.append(df)
        streams[topic] = info
    table = pd.concat(frames, axis=1, join="outer").sort_index() if frames else pd.DataFrame()
    table = table.reset_index(level="_occ", drop=True)
    side = {
        "format": FORMAT,
        "version": VERSION,
        "run": encode_metadata(rec.metadata),
        "calibration": rec.calibration.to_dict() if rec.calibration is not None else None,
        "streams": streams,
    }
    # the table is renamed into place first, then its sidecar (the inner block ends first)
    with (
        atomic_path(_sidecar_path(target), durable=False, mode=NEW_FILE_MODE) as stmp,
        atomic_path(target, durable=False, mode=NEW_FILE_MODE) as tmp,
    ):
        table.to_csv(tmp, index=True, index_label=TIME_COLUMN, float_format="%.17g")
        stmp.write_text(json.dumps(side, indent=1, sort_keys=True), encoding="utf-8")


def read_table(path: str | Path) -> pd.DataFrame:
    """Read the CSV table (any CSV with a header line), wrapping pandas' errors."""
    try:
        return pd.read_csv(path, low_memory=False)
    except (OSError, ValueError, pd.errors.ParserError) as err:
        raise RecordingError(f"{path}: cannot be read as CSV: {err}") from err


def _time(table: pd.DataFrame, source: str, path: str | Path) -> NDArray[np.int64]:
    """The ``t_ns`` column as int64 [ns]; a cell that is not an int64 integer is an error
    naming the file, the line and the cell."""
    col = TIME_COLUMN
    if col not in table.columns:
        raise RecordingError(
            f"{source}: no time column {col!r}; columns: {list(table.columns)[:8]}"
        )
    values = table[col]
    if values.dtype == np.int64:
        return np.asarray(values.to_numpy(), dtype=np.int64)
    # not all int64: find the first cell at fault in the file's own text
    try:
        cells = pd.read_csv(path, usecols=[col], dtype=str, keep_default_na=False)[col]
    except (OSError, ValueError) as err:
        raise RecordingError(f"{source}: cannot be read as CSV: {err}") from err
    for i, text in enumerate(cells):
        try:
            ok = -(2**63) <= int(text) < 2**63
        except ValueError:
            ok = False
        if not ok:
            raise RecordingError(
                f"{source}: line {i + 2}, column {col!r}: {_cell(text)} is not a time in "
                "integer nanoseconds (int64); repair or remove the line"
            )
    raise RecordingError(f"{source}: column {col!r} is not integer nanoseconds")


def numbers(
    table: pd.DataFrame, rows: NDArray[np.bool_], cols: list[str], source: str, dtype: Any
) -> NDArray[Any]:
    """The cells of ``cols`` in ``rows`` as a ``dtype`` array; a cell that is not a number
    is an error naming the file, the line and the column."""
    part = table.loc[rows, cols]
    for col in cols:
        if not pd.api.types.is_numeric_dtype(part[col].dtype):
            parsed = pd.to_numeric(part[col], errors="coerce")
            bad = parsed.isna() & part[col].notna()
            if bool(bad.any()):
                at = bad.to_numpy().nonzero()[0][0]
                line = int(part.index[at]) + 2
                raise RecordingError(
                    f"{source}: line {line}, column {col!r}: {_cell(part[col].iloc[at])} is "
                    "not a number; repair or remove the line"
                )
            part = part.assign(**{col: parsed})
    return part.to_numpy(dtype=dtype)


def _cell(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def read_csv(path: str | Path) -> Recording:
    """Read a CSV export with its sidecar (read-only).

    Raises
    ------
    RecordingError
        If the sidecar is missing (a foreign CSV needs a channel map) or does not match.
    """
    source = str(path)
    side_file = _sidecar_path(path)
    if not side_file.exists():
        raise RecordingError(
            f"{source}: no sidecar {side_file.name}; a CSV from another logger needs a "
            "channel map: fieldkit ingest DIR --store STORE --channel-map MAP.toml"
        )
    side = _read_sidecar(side_file)
    table = read_table(path)
    sidecar_streams = _check_streams(side.get("streams", {}), table, side_file)
    t_all = _time(table, source, path)
    problems: list[ReadProblem] = []
    streams: dict[str, Stream] = {}
    for topic, info in sidecar_streams.items():
        s = _stream(topic, info, table, t_all, source)
        streams[topic] = s
        problems.extend(codec.check_stamps(s, source))
    calibration = None
    if side.get("calibration"):
        try:
            calibration = Calibration.from_json(json.dumps(side["calibration"]), source=source)
        except (CalibrationError, ValueError, TypeError, RecursionError) as err:
            problems.append(ReadProblem(source, "", f"the calibration is unusable: {err}"))
    return Recording(
        metadata=decode_metadata(side.get("run", {}), source=source),
        calibration=calibration,
        streams=streams,
        source=source,
        format="csv",
        problems=problems,
    )


def _stream(
    topic: str, info: dict[str, Any], table: pd.DataFrame, t_all: NDArray[np.int64], source: str
) -> Stream:
    """One stream from its (checked) sidecar entry."""
    where = f"{source} [{topic}]"
    if info["kind"] == "analog":
        cols = list(info["channels"].values())
        rows = table[cols].notna().all(axis=1).to_numpy()
        t = t_all[rows]
        block = info["block_size"] or 1
        return AnalogStream(
            topic=topic,
            channels=tuple(info["channels"]),
            sample_period_ns=info["sample_period_ns"],
            stamp_ns=t,
            log_time_ns=t.copy(),
            volts=numbers(table, rows, cols, where, np.float32),
            block_starts=np.arange(0, len(t), block, dtype=np.int64),
            frame_id=info["frame_id"],
            msgtype=info["msgtype"],
        )
    all_cols = [c for f in info["fields"].values() for c in f["columns"]]
    rows = table[all_cols].notna().all(axis=1).to_numpy()
    t = t_all[rows]
    fields: dict[str, NDArray[Any]] = {}
    for name, f in info["fields"].items():
        values = numbers(table, rows, f["columns"], where, np.float64)
        with np.errstate(invalid="ignore", over="ignore"):
            values = values.astype(f["dtype"])
        fields[name] = values[:, 0] if f["ndim"] == 1 else values
    return MessageStream(
        topic=topic,
        msgtype=info["msgtype"],
        log_time_ns=t.copy(),
        stamp_ns=t,
        fields=fields,
        frame_id=info["frame_id"],
        units=info["units"],
    )


# --- the sidecar's schema ----------------------------------------------------------------
SIDECAR_MAX_BYTES = 64 * 1024**2
"""Largest sidecar read [bytes]; a sidecar holds names and a calibration, a few kilobytes."""
MAX_SAMPLE_PERIOD_NS = 10**10
"""Longest analog sample period a sidecar may give [ns] (10 s)."""
MAX_BLOCK_SIZE = 10**7
"""Largest analog block a sidecar may give [samples]."""


def _read_sidecar(side_file: Path) -> dict[str, Any]:
    """The sidecar's JSON object, with its format tag and version checked."""
    text = read_bounded_text(
        side_file, max_bytes=SIDECAR_MAX_BYTES, what="sidecar", error=RecordingError
    )
    try:
        side = json.loads(text)
    except ValueError as err:
        raise RecordingError(f"{side_file}: the sidecar is not readable JSON: {err}") from err
    except RecursionError as err:
        raise RecordingError(f"{side_file}: the sidecar's JSON is nested too deeply") from err
    if (
        not isinstance(side, dict)
        or side.get("format") != FORMAT
        or side.get("version") != VERSION
        or isinstance(side.get("version"), bool)
    ):
        raise RecordingError(
            f"{side_file}: not a {FORMAT} version {VERSION} sidecar (a JSON object with "
            f'"format": "{FORMAT}", "version": {VERSION})'
        )
    return side


def _sidecar_error(side_file: Path) -> Error:
    def error(message: str) -> RecordingError:
        return RecordingError(f"{side_file}: sidecar {message}")

    return error


def _check_streams(raw: Any, table: pd.DataFrame, side_file: Path) -> dict[str, dict[str, Any]]:
    """Every stream entry of the sidecar checked against its schema and the CSV's columns.

    Raises
    ------
    RecordingError
        Naming the sidecar, the stream and the field that is wrong.
    """
    error = _sidecar_error(side_file)
    streams = _schema.as_table(raw, where="streams", error=error)
    columns = set(table.columns)

    def column_list(value: Any, where: str) -> list[str]:
        cols = list(_schema.as_str_list(value, where=where, error=error))
        if not cols:
            raise error(f"{where} must name at least one column")
        missing = [c for c in cols if c not in columns]
        if missing:
            raise error(f"{where}: columns {missing[:4]} are not in the CSV")
        return cols

    out: dict[str, dict[str, Any]] = {}
    for topic, info in streams.items():
        here = f"streams[{topic!r}]"
        _schema.as_str(topic, where=f"{here} (topic name)", error=error)
        entry = _schema.as_table(info, where=here, error=error)
        kind = entry.get("kind")
        frame_id = _schema.as_str(entry.get("frame_id", ""), where=f"{here} frame_id", error=error)
        if kind == "analog":
            _schema.check_keys(entry, _ANALOG_KEYS, where=here, error=error)
            channels = _schema.as_str_map(
                entry.get("channels"), where=f"{here} channels", error=error
            )
            column_list(list(channels.values()), f"{here} channels")
            out[topic] = {
                "kind": "analog",
                "channels": channels,
                "sample_period_ns": _schema.as_int(
                    entry.get("sample_period_ns"),
                    where=f"{here} sample_period_ns",
                    error=error,
                    lo=1,
                    hi=MAX_SAMPLE_PERIOD_NS,
                ),
                "block_size": _schema.as_int(
                    entry.get("block_size", 0),
                    where=f"{here} block_size",
                    error=error,
                    lo=0,
                    hi=MAX_BLOCK_SIZE,
                ),
                "frame_id": frame_id,
                "msgtype": _schema.as_str(
                    entry.get("msgtype", "fieldkit_msgs/msg/AnalogBlock"),
                    where=f"{here} msgtype",
                    error=error,
                ),
            }
        elif kind == "messages":
            _schema.check_keys(entry, _MESSAGE_KEYS, where=here, error=error)
            fields: dict[str, Any] = {}
            raw_fields = _schema.as_table(entry.get("fields"), where=f"{here} fields", error=error)
            for name, f in raw_fields.items():
                fw = f"{here} fields[{name!r}]"
                spec = _schema.as_table(f, where=fw, error=error)
                _schema.check_keys(spec, ("columns", "dtype", "ndim"), where=fw, error=error)
                cols = column_list(spec.get("columns"), f"{fw} columns")
                ndim = _schema.as_int(spec.get("ndim"), where=f"{fw} ndim", error=error, lo=1, hi=2)
                if ndim == 1 and len(cols) != 1:
                    raise error(f"{fw}: ndim 1 needs one column, got {len(cols)}")
                fields[name] = {
                    "columns": cols,
                    "dtype": _field_dtype(spec.get("dtype"), f"{fw} dtype", error),
                    "ndim": ndim,
                }
            out[topic] = {
                "kind": "messages",
                "msgtype": _schema.as_str(
                    entry.get("msgtype"), where=f"{here} msgtype", error=error
                ),
                "frame_id": frame_id,
                "fields": fields,
                "units": _schema.as_str_map(
                    entry.get("units", {}), where=f"{here} units", error=error
                ),
            }
        else:
            raise error(f"{here} kind must be 'analog' or 'messages', got {kind!r}")
    return out


_ANALOG_KEYS = ("kind", "msgtype", "frame_id", "channels", "sample_period_ns", "block_size")
_MESSAGE_KEYS = ("kind", "msgtype", "frame_id", "fields", "units")
_FIELD_KINDS = "biuf"
"""Dtype kinds a message field may have: bool, signed and unsigned integer, float."""


def _field_dtype(value: Any, where: str, error: Error) -> np.dtype[Any]:
    """A numeric dtype of at most 8 bytes, the kinds a message field can hold."""
    text = _schema.as_str(value, where=where, error=error, max_len=64)
    dtype = None
    if len(text) <= 8:
        try:
            dtype = np.dtype(text)
        except (TypeError, ValueError):
            dtype = None
    if dtype is None or dtype.kind not in _FIELD_KINDS or dtype.itemsize > 8 or dtype.shape:
        raise error(
            f"{where} {text!r} is not a numeric dtype of at most 8 bytes (e.g. '<f8', '<i4')"
        )
    return dtype
