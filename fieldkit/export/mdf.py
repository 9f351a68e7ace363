"""A run as MDF4 (ASAM MDF 4.10) through asammdf, for asammdf's GUI, CANape and INCA.

One channel group ``run`` on the run's time base: every channel a float64 signal with its SI unit,
the master channel (asammdf names it ``time``) [s] from the run's start. The header's start
time is the run's start; the header comment (XML ``<HDcomment>``) holds the run id in
``<TX>``, and in ``<common_properties>`` the run's identity (``fieldkit.run.<key>``: run id,
campaign, controller, run index, target speed [m/s], start [ns]) and its metadata, units and
quality flags as JSON under :data:`~fieldkit.export._common.META_JSON_KEY`.
"""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path
from xml.sax.saxutils import escape

from fieldkit.core.atomic import NEW_FILE_MODE, atomic_path
from fieldkit.core.run import Run
from fieldkit.export._common import (
    META_JSON_KEY,
    channels,
    run_json,
    run_metadata,
    time_s,
    unit,
    values,
)

MDF_VERSION = "4.10"
"""The MDF version written."""
GROUP = "run"
"""Acquisition name of the channel group (fieldkit's MDF reader reads it as topic ``/run``)."""


def header_comment(run: Run) -> str:
    """The MDF header comment: run id as text, the run document as a JSON property."""
    return (
        "<HDcomment>"
        f"<TX>fieldkit run {escape(run.meta.run_id)}</TX>"
        "<common_properties>"
        + "".join(
            f'<e name="{META_JSON_KEY}.{escape(k)}">{escape(v)}</e>'
            for k, v in run_metadata(run).items()
        )
        + f'<e name="{META_JSON_KEY}">{escape(run_json(run))}</e>'
        "</common_properties>"
        "</HDcomment>"
    )


def write_mdf4(run: Run, path: Path) -> Path:
    """Write ``run`` to ``path`` as MDF4 (atomically) and return the path."""
    from asammdf import MDF, Signal

    t = time_s(run)
    signals = [
        Signal(samples=values(run, name), timestamps=t, name=name, unit=unit(run, name))
        for name in channels(run)
    ]
    mdf = MDF(version=MDF_VERSION)
    try:
        mdf.header.start_time = datetime.fromtimestamp(run.meta.start_time_ns // 10**9, UTC)
        mdf.header.comment = header_comment(run)
        if signals:
            mdf.append(
                signals,
                acq_name=GROUP,
                comment=f"fieldkit run {run.meta.run_id}",
                common_timebase=True,
            )
        with atomic_path(path, durable=False, mode=NEW_FILE_MODE, create=False) as tmp:
            mdf.save(tmp, overwrite=True)
    finally:
        mdf.close()
    return path
