"""One reader in front of every format: :func:`open_recording`.

The format is found from the content (magic bytes), not only the name: MCAP files start
with ``\\x89MCAP0\\r\\n``, ROS 1 bags with ``#ROSBAG V2.0``, ROS 2 bags are directories
with a ``metadata.yaml`` (a ``.db3`` or ``.mcap`` storage file inside one is read as its
bag), MDF files with ``MDF     `` (version 4 or 3 after it), TDMS files with ``TDSm``,
Vector BLF CAN logs with ``LOGG``, Vector ASC CAN logs with a ``date``/``base`` header
line, and a text file with a comma-separated header line is a CSV export.
"""

from __future__ import annotations

from pathlib import Path

from fieldkit.core.errors import RecordingError
from fieldkit.recording.can import BLF_MAGIC, is_asc, read_can_log
from fieldkit.recording.channelmap import ChannelMap
from fieldkit.recording.csv import read_csv
from fieldkit.recording.mcap import read_mcap
from fieldkit.recording.mcap_writer import MAGIC as MCAP_MAGIC
from fieldkit.recording.mdf import MAGIC as MDF_MAGIC
from fieldkit.recording.mdf import mdf_version, read_mdf
from fieldkit.recording.model import Recording
from fieldkit.recording.rosbag1 import read_rosbag1
from fieldkit.recording.rosbag2 import read_rosbag2
from fieldkit.recording.tdms import MAGIC as TDMS_MAGIC
from fieldkit.recording.tdms import read_tdms

ROSBAG1_MAGIC = b"#ROSBAG V2.0"
SQLITE_MAGIC = b"SQLite format 3\x00"
FORMATS = ("mcap", "rosbag1", "rosbag2", "csv", "mdf4", "mdf3", "tdms", "blf", "asc")
"""Formats :func:`open_recording` reads."""


def sniff(path: str | Path) -> str:
    """The format of ``path`` from its content: one of :data:`FORMATS`.

    Raises
    ------
    RecordingError
        If the path does not exist, is empty, or is no format fieldkit reads.
    """
    p = Path(path)
    if not p.exists():
        raise RecordingError(f"{p}: no such file or directory")
    if p.is_dir():
        if (p / "metadata.yaml").exists():
            return "rosbag2"
        raise RecordingError(f"{p}: a directory without metadata.yaml is not a ROS 2 bag")
    try:
        with p.open("rb") as fh:
            head = fh.read(4096)
    except OSError as err:
        raise RecordingError(f"{p}: cannot be read: {err}") from err
    if not head:
        raise RecordingError(f"{p}: the file is empty")
    if head.startswith(MCAP_MAGIC):
        # the storage file of a ROS 2 bag with mcap storage: read it as its bag (metadata)
        return "rosbag2" if (p.parent / "metadata.yaml").exists() else "mcap"
    if head.startswith(ROSBAG1_MAGIC):
        return "rosbag1"
    if head.startswith(TDMS_MAGIC):
        return "tdms"
    if head.startswith(MDF_MAGIC):
        return mdf_version(head[:16])
    if head.startswith(BLF_MAGIC):
        return "blf"
    if is_asc(head):
        return "asc"
    if head.startswith(SQLITE_MAGIC):
        if (p.parent / "metadata.yaml").exists():
            return "rosbag2"
        raise RecordingError(f"{p}: an SQLite file outside a ROS 2 bag directory")
    first = head.split(b"\n", 1)[0]
    try:
        text = first.decode("utf-8")
    except UnicodeDecodeError:
        text = ""
    if text and "," in text and text.isprintable():
        return "csv"
    raise RecordingError(
        f"{p}: not a recording fieldkit reads (MCAP, ROS 1 bag, ROS 2 bag, MDF, TDMS, BLF, "
        f"ASC or CSV): it starts with {head[:8]!r}"
    )


def open_recording(
    path: str | Path,
    channel_map: ChannelMap | str | Path | None = None,
    *,
    strict: bool = False,
    max_decompressed: int | None = None,
) -> Recording:
    """Read a recording in any format fieldkit knows; source files are opened read-only.

    Parameters
    ----------
    path
        An MCAP file, a ROS 1 bag, a ROS 2 bag directory (or its ``.db3``), or a CSV export.
    channel_map
        For a foreign recording: a :class:`ChannelMap` or the path of its TOML file.
    strict
        Raise on any read problem or truncation instead of returning the readable part.
    max_decompressed
        Limit on the total decompressed size of the recording's chunks [bytes]; None:
        :func:`fieldkit.recording.budget.default_limit` of the file's size.

    Raises
    ------
    RecordingError
        Naming the file (and topic) when it cannot be read, or under ``strict``.
    """
    fmt = sniff(path)
    p = Path(path)
    cmap = ChannelMap.load(channel_map) if isinstance(channel_map, str | Path) else channel_map
    if fmt == "mcap":
        rec = read_mcap(p, max_decompressed=max_decompressed)
    elif fmt == "rosbag1":
        rec = read_rosbag1(p, max_decompressed=max_decompressed)
    elif fmt == "rosbag2":
        rec = read_rosbag2(p if p.is_dir() else p.parent, max_decompressed=max_decompressed)
    elif fmt == "tdms":
        rec = read_tdms(p, max_decompressed=max_decompressed)
    elif fmt in ("mdf4", "mdf3"):
        dbc = cmap.dbc_path if cmap is not None else None
        rec = read_mdf(p, dbc=dbc, max_decompressed=max_decompressed)
    elif fmt in ("blf", "asc"):
        dbc = cmap.dbc_path if cmap is not None else None
        rec = read_can_log(p, dbc=dbc, max_decompressed=max_decompressed)
    elif cmap is not None and cmap.csv and not p.with_name(p.name + ".json").exists():
        rec = cmap.read_csv(p)
        cmap = None if not (cmap.topics or cmap.analog_topic) else cmap
    else:
        rec = read_csv(p)
    if cmap is not None:
        try:
            rec = cmap.apply(rec)
        except RecordingError as err:
            notes = _notes(p, rec)
            if not notes:
                raise
            # what the map misses is often what the damage took: say both
            raise RecordingError(f"{err} (read problems: {'; '.join(notes)})") from err
    if strict and (rec.problems or rec.truncated_at is not None):
        raise RecordingError("; ".join(_notes(p, rec)))
    return rec


def _notes(p: Path, rec: Recording) -> list[str]:
    """The recording's read problems and truncation, one line each."""
    notes = [str(q) for q in rec.problems]
    if rec.truncated_at is not None:
        notes.insert(
            0,
            f"{p}: truncated at byte {rec.truncated_at.byte_offset} ({rec.truncated_at.what})",
        )
    return notes
