"""Write a recording in any format: :func:`write_recording`."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from fieldkit.core.errors import unknown_name
from fieldkit.recording.csv import write_csv
from fieldkit.recording.mcap import write_mcap
from fieldkit.recording.mdf import write_mdf4
from fieldkit.recording.model import Recording
from fieldkit.recording.rosbag1 import write_rosbag1
from fieldkit.recording.rosbag2 import write_rosbag2
from fieldkit.recording.tdms import write_tdms

_BY_SUFFIX = {".mcap": "mcap", ".bag": "rosbag1", ".csv": "csv", ".tdms": "tdms", ".mf4": "mdf4"}
WRITERS = {
    "mcap": write_mcap,
    "rosbag1": write_rosbag1,
    "rosbag2": write_rosbag2,
    "csv": write_csv,
    "tdms": write_tdms,
    "mdf4": write_mdf4,
}
"""Format name -> writer function."""


def write_recording(
    rec: Recording, path: str | Path, format: str | None = None, **options: Any
) -> Path:
    """Write ``rec`` to ``path`` and return the path.

    Parameters
    ----------
    rec
        The recording.
    path
        Target file (a directory for ``rosbag2``).
    format
        A key of :data:`WRITERS`; None picks it from the suffix (``.mcap``, ``.bag``,
        ``.csv``, ``.tdms``, ``.mf4``).
    **options
        Passed to the format's writer (``compression`` and ``chunk_size`` for MCAP,
        ``storage`` for ROS 2 bags).
    """
    p = Path(path)
    fmt = format or _BY_SUFFIX.get(p.suffix.lower())
    if fmt is None:
        raise unknown_name(
            f"recording format for {p.name!r} (give format=)", p.suffix, list(WRITERS)
        )
    if fmt not in WRITERS:
        raise unknown_name("recording format", fmt, list(WRITERS))
    WRITERS[fmt](rec, p, **options)
    return p
