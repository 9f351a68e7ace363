"""Which message field becomes which stream field: the mapping, declared as data.

:data:`FIELD_MAP` names, per ROS message type, the stream fields a reader produces and the
message leaves (dotted paths, see :mod:`fieldkit.recording.cdr`) stacked into each. Types
not listed (a foreign recording's own types) get every numeric leaf under its dotted path,
so a channel map can still point at e.g. ``twist.linear.x``.

The encoder is the decoder's inverse: a template message is serialised once by rosbags, its
layout planned, and the numeric leaves of all messages written into an ``(n, size)`` byte
matrix with numpy.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray
from rosbags.interfaces import Nodetype
from rosbags.typesys.store import Typestore

from fieldkit.core.errors import RecordingError
from fieldkit.recording import schemas
from fieldkit.recording.cdr import Batch, Strings, plan

_XYZ = ("x", "y", "z")

FIELD_MAP: Mapping[str, Mapping[str, tuple[str, ...]]] = {
    schemas.IMU: {
        "orientation": tuple(f"orientation.{a}" for a in ("x", "y", "z", "w")),
        "angular_velocity": tuple(f"angular_velocity.{a}" for a in _XYZ),
        "linear_acceleration": tuple(f"linear_acceleration.{a}" for a in _XYZ),
    },
    schemas.MAGNETIC_FIELD: {"magnetic_field": tuple(f"magnetic_field.{a}" for a in _XYZ)},
    schemas.TWIST_STAMPED: {
        "linear": tuple(f"twist.linear.{a}" for a in _XYZ),
        "angular": tuple(f"twist.angular.{a}" for a in _XYZ),
    },
    schemas.NAV_SAT_FIX: {
        "latitude": ("latitude",),
        "longitude": ("longitude",),
        "altitude": ("altitude",),
        "status": ("status.status",),
    },
    schemas.TEMPERATURE: {"temperature": ("temperature",), "variance": ("variance",)},
    schemas.VALVE_COMMAND: {"lift_v": ("lift_v",), "drop_v": ("drop_v",)},
    schemas.CONTROLLER_STATE: {
        "alpha1": ("alpha1",),
        "alpha2": ("alpha2",),
        "beta": ("beta",),
        "mode": ("mode",),
        "diagnostics": ("diagnostics",),
    },
}
"""msgtype -> stream field -> message leaves (one leaf: as is; several: stacked as columns)."""

UNITS: Mapping[str, Mapping[str, str]] = {
    schemas.IMU: {"orientation": "1", "angular_velocity": "rad/s", "linear_acceleration": "m/s^2"},
    schemas.MAGNETIC_FIELD: {"magnetic_field": "T"},
    schemas.TWIST_STAMPED: {"linear": "m/s", "angular": "rad/s"},
    schemas.NAV_SAT_FIX: {"latitude": "deg", "longitude": "deg", "altitude": "m", "status": "1"},
    schemas.TEMPERATURE: {"temperature": "degC", "variance": "degC^2"},
    schemas.VALVE_COMMAND: {"lift_v": "V", "drop_v": "V"},
    schemas.CONTROLLER_STATE: {
        "alpha1": "1",
        "alpha2": "1",
        "beta": "1",
        "mode": "1",
        "diagnostics": "1",
    },
}
"""Units of the stream fields (ROS conventions: sensor_msgs/Temperature is in degC)."""


def stamps_from(batch: Batch) -> NDArray[np.int64] | None:
    """Header stamps [ns] of a decoded batch, None when the type has no header."""
    sec = batch.numeric.get("header.stamp.sec")
    nsec = batch.numeric.get("header.stamp.nanosec")
    if sec is None or nsec is None:
        return None
    return sec.astype(np.int64) * 1_000_000_000 + nsec.astype(np.int64)


def fields_from(msgtype: str, batch: Batch) -> tuple[dict[str, NDArray[Any]], dict[str, str]]:
    """Stream fields and their units from a decoded batch (see :data:`FIELD_MAP`)."""
    mapping = FIELD_MAP.get(msgtype)
    if mapping is None:
        fields = {k: v for k, v in batch.numeric.items() if not k.startswith("header.")}
        return fields, {}
    fields = {}
    for name, leaves in mapping.items():
        if any(leaf not in batch.numeric for leaf in leaves):
            continue  # e.g. a variable-length sequence: left in batch.ragged
        arrays = [batch.numeric[leaf] for leaf in leaves]
        fields[name] = arrays[0] if len(arrays) == 1 else np.stack(arrays, axis=1)
    return fields, dict(UNITS.get(msgtype, {}))


def leaves_from(msgtype: str, fields: Mapping[str, NDArray[Any]]) -> dict[str, NDArray[Any]]:
    """Inverse of :func:`fields_from`: message leaves from stream fields."""
    mapping = FIELD_MAP.get(msgtype)
    if mapping is None:
        return {k: np.asarray(v) for k, v in fields.items()}
    out: dict[str, NDArray[Any]] = {}
    for name, leaves in mapping.items():
        if name not in fields:
            continue
        value = np.asarray(fields[name])
        if len(leaves) == 1:
            out[leaves[0]] = value
        else:
            if value.ndim != 2 or value.shape[1] != len(leaves):
                raise RecordingError(
                    f"{msgtype} field {name!r} must have shape (n, {len(leaves)}), "
                    f"got {value.shape}"
                )
            out.update({leaf: value[:, i] for i, leaf in enumerate(leaves)})
    return out


def _default(
    store: Typestore,
    msgtype: str,
    strings: Mapping[str, Strings],
    lengths: Mapping[str, int],
    prefix: str = "",
) -> Any:
    cls = store.types[msgtype]
    _, fields = store.fielddefs[msgtype]
    kwargs: dict[str, Any] = {}
    for fname, desc in fields:
        kind, spec = cast("tuple[Any, Any]", desc)
        name = prefix + fname
        if kind == Nodetype.BASE:
            if spec[0] in ("string", "wstring"):
                kwargs[fname] = str(strings.get(name, ""))
            elif spec[0] == "bool":
                kwargs[fname] = False
            elif spec[0].startswith("float"):
                kwargs[fname] = 0.0
            else:
                kwargs[fname] = 0
        elif kind == Nodetype.NAME:
            kwargs[fname] = _default(store, spec, strings, lengths, name + ".")
        else:
            sub, bound = spec
            count = bound if kind == Nodetype.ARRAY else lengths.get(name, 0)
            skind, sspec = sub
            if skind == Nodetype.BASE and sspec[0] in ("string", "wstring"):
                value = strings.get(name, ("",) * count)
                kwargs[fname] = list(value) if isinstance(value, tuple) else [value] * count
            elif skind == Nodetype.BASE:
                dtype = np.dtype(sspec[0] if sspec[0] != "bool" else "bool")
                kwargs[fname] = np.zeros(count, dtype=dtype)
            else:
                kwargs[fname] = [
                    _default(store, sspec, strings, lengths, f"{name}[{i}].") for i in range(count)
                ]
    return cls(**kwargs)


def encode_many(
    store: Typestore,
    msgtype: str,
    n: int,
    leaves: Mapping[str, NDArray[Any]],
    *,
    strings: Mapping[str, Strings] | None = None,
    ros1: bool = False,
) -> NDArray[np.uint8]:
    """Serialise ``n`` messages of one layout into an ``(n, size)`` byte matrix.

    Parameters
    ----------
    store
        Typestore that knows ``msgtype``.
    msgtype
        Message type.
    n
        Number of messages.
    leaves
        Numeric leaves by dotted path, each of shape ``(n,)`` or ``(n, count)``; sequences
        take their length from the array. Leaves not given are zero.
    strings
        String fields by dotted path (the same in every message).
    ros1
        Serialise as ROS 1 instead of ROS 2 CDR.
    """
    strings = dict(strings or {})
    lengths = {k: int(np.asarray(v).shape[1]) for k, v in leaves.items() if np.ndim(v) == 2}
    template = _default(store, msgtype, strings, lengths)
    raw = (
        store.serialize_ros1(template, msgtype) if ros1 else store.serialize_cdr(template, msgtype)
    )
    layout = plan(store, msgtype, raw, ros1=ros1)
    matrix = np.tile(np.frombuffer(bytes(raw), dtype=np.uint8), (n, 1))
    known = {f.name: f for f in layout.numeric}
    for name, value in leaves.items():
        f = known.get(name)
        if f is None:
            raise RecordingError(f"{msgtype} has no numeric field {name!r}")
        arr = np.asarray(value, dtype=np.dtype(f.dtype)).reshape(n, f.count)
        nbytes = arr.dtype.itemsize * f.count
        matrix[:, f.offset : f.offset + nbytes] = (
            np.ascontiguousarray(arr).view(np.uint8).reshape(n, nbytes)
        )
    return matrix


def stamp_leaves(stamp_ns: NDArray[np.int64]) -> dict[str, NDArray[Any]]:
    """``header.stamp.sec`` / ``.nanosec`` leaves of integer-nanosecond stamps."""
    stamp = np.asarray(stamp_ns, dtype=np.int64)
    return {
        "header.stamp.sec": stamp // 1_000_000_000,
        "header.stamp.nanosec": stamp % 1_000_000_000,
    }


def has_header(store: Typestore, msgtype: str) -> bool:
    """True when the type's first field is a ``std_msgs/msg/Header`` named ``header``."""
    _, fields = store.fielddefs[msgtype]
    return bool(fields) and fields[0][0] == "header"
