"""Bad runs on purpose: an analog-stream dropout and a file cut in the middle of a chunk.

(The third planned fault, a run at the wrong speed, is a different speed drawn in
:func:`fieldkit.campaign.runs.plan_runs`; nothing is done to its file.)
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from mcap.reader import make_reader

from fieldkit.core.atomic import NEW_FILE_MODE, atomic_write_bytes
from fieldkit.core.errors import RecordingError
from fieldkit.recording.model import AnalogStream


def drop_blocks(
    stream: AnalogStream, start_ns: int, end_ns: int
) -> tuple[AnalogStream, dict[str, Any]]:
    """``stream`` without the DAQ blocks that have a sample stamped in ``[start_ns, end_ns)``.

    A DAQ dropout loses whole blocks (messages), so the gap is widened to block edges.

    Returns
    -------
    (AnalogStream, dict)
        The stream with the gap, and what was removed (first and last stamp removed [ns],
        blocks and samples removed).
    """
    n = len(stream)
    starts = stream.block_starts
    ends = np.append(starts[1:], n)
    first_stamp = stream.stamp_ns[starts]
    last_stamp = stream.stamp_ns[ends - 1]
    hit = (last_stamp >= start_ns) & (first_stamp < end_ns)
    if not hit.any():
        raise RecordingError(
            f"dropout [{start_ns}, {end_ns}) ns lies outside the stream {stream.topic!r}"
        )
    keep_rows = np.ones(n, dtype=bool)
    for b in np.flatnonzero(hit):
        keep_rows[starts[b] : ends[b]] = False
    sizes = (ends - starts)[~hit]
    new_starts = np.concatenate(([0], np.cumsum(sizes)[:-1])).astype(np.int64)
    out = AnalogStream(
        topic=stream.topic,
        channels=stream.channels,
        sample_period_ns=stream.sample_period_ns,
        stamp_ns=stream.stamp_ns[keep_rows],
        log_time_ns=stream.log_time_ns[keep_rows],
        volts=stream.volts[keep_rows],
        block_starts=new_starts,
        frame_id=stream.frame_id,
        msgtype=stream.msgtype,
    )
    removed = np.flatnonzero(hit)
    info = {
        "topic": stream.topic,
        "removed_first_stamp_ns": int(first_stamp[removed[0]]),
        "removed_last_stamp_ns": int(last_stamp[removed[-1]]),
        "blocks_removed": int(removed.size),
        "samples_removed": int(n - int(keep_rows.sum())),
    }
    return out, info


def truncate_mid_chunk(path: str | Path, at_log_time_ns: int) -> dict[str, Any]:
    """Cut an MCAP file in the middle of the chunk holding ``at_log_time_ns``.

    The file is rewritten through a temporary file and a rename. The cut falls halfway
    through the chunk record, i.e. inside its compressed data.

    Returns
    -------
    dict
        Size before and after [bytes], the chunk's offset, length and message time range.

    Raises
    ------
    RecordingError
        The file has no chunk index, or no chunk at that time.
    """
    p = Path(path)
    with p.open("rb") as fh:
        summary = make_reader(fh).get_summary()
    if summary is None or not summary.chunk_indexes:
        raise RecordingError(f"{p}: no chunk index, cannot choose where to truncate")
    chunks = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    target = next((c for c in chunks if c.message_end_time >= at_log_time_ns), chunks[-1])
    cut = target.chunk_start_offset + target.chunk_length // 2
    data = p.read_bytes()
    atomic_write_bytes(p, data[:cut], durable=False, mode=NEW_FILE_MODE)
    return {
        "size_before_bytes": len(data),
        "size_after_bytes": cut,
        "chunk_start_offset": int(target.chunk_start_offset),
        "chunk_length": int(target.chunk_length),
        "chunk_message_start_time_ns": int(target.message_start_time),
        "chunk_message_end_time_ns": int(target.message_end_time),
        "chunks_in_file": len(chunks),
    }
