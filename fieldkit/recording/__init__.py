"""Field recordings: the raw data model, one reader and one writer per format.

* :func:`open_recording` reads MCAP, ROS 1 bags, ROS 2 bags, the DAQ's CSV export, MDF4 and
  MDF3, NI TDMS and CAN logs (BLF, ASC) (found by content), optionally through a
  :class:`ChannelMap` for foreign recordings (a DBC for CAN);
* :func:`write_recording` writes a :class:`Recording` as MCAP, a bag, CSV, TDMS or MDF4
  (:func:`fieldkit.recording.can.write_can_log` writes CAN streams as BLF or ASC);
* :class:`Recording` holds metadata, calibration and streams; nothing downstream knows the
  format it came from.

The recording format is documented in ``recordings/README.md``, the readers' design in
``docs/recording.md``.
"""

from fieldkit.recording.channelmap import ChannelMap, ImuMount
from fieldkit.recording.model import (
    METADATA_FIELDS,
    AnalogStream,
    MessageStream,
    ReadProblem,
    Recording,
    Stream,
    Truncation,
)
from fieldkit.recording.reader import FORMATS, open_recording, sniff
from fieldkit.recording.writer import write_recording

__all__ = [
    "FORMATS",
    "METADATA_FIELDS",
    "AnalogStream",
    "ChannelMap",
    "ImuMount",
    "MessageStream",
    "ReadProblem",
    "Recording",
    "Stream",
    "Truncation",
    "open_recording",
    "sniff",
    "write_recording",
]
