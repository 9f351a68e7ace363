"""A run as NI TDMS through npTDMS, for LabVIEW, DIAdem and the TDMS Excel add-in.

One group ``run``: a channel ``t`` [s] from the run's start and every channel as float64,
each with its SI unit in the ``unit_string`` property (the property NI tools show) and the
waveform properties ``wf_start_time`` (the run's start), ``wf_increment`` [s] and
``wf_start_offset`` [s]. The root holds the run id, campaign and controller as properties,
the ``run`` metadata under :data:`RUN_PROPERTY_PREFIX`, and the run's metadata, units and
quality flags as JSON under :data:`~fieldkit.export._common.META_JSON_KEY`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from fieldkit.core.atomic import NEW_FILE_MODE, atomic_path
from fieldkit.core.run import Run
from fieldkit.export._common import (
    META_JSON_KEY,
    TIME_CHANNEL,
    channels,
    run_json,
    run_metadata,
    time_s,
    unit,
    values,
)
from fieldkit.recording.tdms import RUN_PREFIX

RUN_PROPERTY_PREFIX = RUN_PREFIX
"""Prefix of the root properties holding the run's identity (run id, campaign, controller,
run index, target speed [m/s], start [ns]) as strings, as fieldkit's TDMS reader reads them."""
GROUP = "run"
"""Name of the TDMS group holding the run's channels."""


def write_tdms(run: Run, path: Path) -> Path:
    """Write ``run`` to ``path`` as TDMS (atomically) and return the path."""
    from nptdms import (  # type: ignore[import-untyped]
        ChannelObject,
        GroupObject,
        RootObject,
        TdmsWriter,
    )

    t = time_s(run)
    step_s = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    start = np.datetime64(int(run.meta.start_time_ns), "ns")
    root = RootObject(
        properties={
            "name": run.meta.run_id,
            "run_id": run.meta.run_id,
            "campaign": run.meta.campaign,
            "controller": run.meta.controller,
            META_JSON_KEY: run_json(run),
            **{f"{RUN_PROPERTY_PREFIX}{k}": v for k, v in run_metadata(run).items()},
        }
    )
    group = GroupObject(GROUP, properties={})

    def props(unit_text: str) -> dict[str, Any]:
        return {
            "unit_string": unit_text,
            "wf_start_time": start,
            "wf_start_offset": float(t[0]) if t.size else 0.0,
            "wf_increment": step_s,
        }

    objects = [ChannelObject(GROUP, TIME_CHANNEL, t, properties={"unit_string": "s"})]
    objects += [
        ChannelObject(GROUP, name, values(run, name), properties=props(unit(run, name)))
        for name in channels(run)
    ]
    with (
        atomic_path(path, durable=False, mode=NEW_FILE_MODE) as tmp,
        TdmsWriter(str(tmp)) as writer,
    ):
        writer.write_segment([root, group, *objects])
    return path
