"""What every export format shares: the run's channels with their units, its metadata as
JSON, and the file name a run gets in a folder."""

from __future__ import annotations

import json
import re
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fieldkit.core.errors import FieldkitError
from fieldkit.core.run import Run
from fieldkit.recording.model import RUN_PROPERTY

META_JSON_KEY = RUN_PROPERTY
"""Key (MDF header comment, TDMS root property, MCAP metadata record) under which a
format holds the run's metadata, units and quality flags as JSON."""
TIME_CHANNEL = "t"
"""The run's time column: seconds from the run's start [s]."""


class ExportError(FieldkitError):
    """A run cannot be exported: the message names the run, the file and what to do."""


def channels(run: Run) -> list[str]:
    """The run's channels in table order, the time column ``t`` [s] left out."""
    return [str(c) for c in run.data.columns if c != TIME_CHANNEL]


def unit(run: Run, name: str) -> str:
    """The SI unit of a channel (``""`` for a dimensionless or unnamed one)."""
    return str(run.units.get(name, ""))


def values(run: Run, name: str) -> NDArray[np.float64]:
    """A channel as float64 (booleans and integers widened) [its unit]."""
    return np.asarray(run.data[name].to_numpy(dtype=np.float64, na_value=np.nan))


def time_s(run: Run) -> NDArray[np.float64]:
    """Time from the run's start [s]."""
    return values(run, TIME_CHANNEL)


def run_metadata(run: Run) -> dict[str, str]:
    """The run's identity as the ``run`` metadata of a recording holds it (strings, as
    :func:`fieldkit.recording.model.encode_metadata` writes them): run id, campaign,
    controller, run index, target speed [m/s] and start [ns]."""
    from fieldkit.recording.model import encode_metadata  # the recording package is heavy

    m = run.meta
    return encode_metadata(
        {
            "run_id": m.run_id,
            "campaign": m.campaign,
            "controller": m.controller,
            "run_index": int(m.run_index),
            "target_speed_mps": float(m.target_speed_mps),
            "start_time_ns": int(m.start_time_ns),
        }
    )


def run_document(run: Run) -> dict[str, Any]:
    """The run's metadata, units and quality flags as one JSON-able mapping."""
    return {
        "meta": run.meta.to_dict(),
        "units": dict(run.units),
        "quality": [
            {"code": q.code, "channel": q.channel, "message": q.message, "severity": q.severity}
            for q in run.quality
        ],
    }


def run_json(run: Run) -> str:
    """:func:`run_document` as compact JSON text (non-finite numbers as ``null``)."""
    return json.dumps(_finite(run_document(run)), separators=(",", ":"), sort_keys=True)


def _finite(value: Any) -> Any:
    if isinstance(value, float) and not np.isfinite(value):
        return None
    if isinstance(value, dict):
        return {str(k): _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value


_NOT_FILE_CHARS = re.compile(r"[^A-Za-z0-9_.+@~,=-]+")


def file_stem(run_id: str) -> str:
    """The file name (without suffix) of a run in an export folder: the run id with ``/``
    and spaces as ``_`` (``"demo/passive/07"`` -> ``"demo_passive_07"``)."""
    return _NOT_FILE_CHARS.sub("_", run_id).strip("._") or "run"
