"""Runs made of several files: the run manifest, grouping, and one Recording on one clock.

A run manifest (TOML, ``*.run.toml``; example: ``recordings/run-manifest.example.toml``)
names the files of one run, each with its role, an optional channel map and how its clock
is aligned, which file's clock is the run's (the reference: the DAQ's), and run metadata
the files do not carry. :func:`assemble` reads every file, estimates each secondary clock
against the reference (:mod:`fieldkit.ingest.align`), maps every stream's stamps and log
times onto the reference clock and merges the files into one
:class:`~fieldkit.recording.model.Recording` that
:func:`fieldkit.ingest.pipeline.recording_to_run` takes as it takes one file.

Precedence of metadata: the manifest's ``[run]`` table, then the reference file's metadata,
then the other files' in manifest order (the first file holding a key wins). Calibration:
the channels of every file's calibration, the reference's first; a channel two files
calibrate is taken from the earlier one. Topics are unioned; one topic in two files is an
error naming both. The alignment of every file (method, offset, drift, their standard
errors, quality, reason) is kept as JSON text in the metadata key ``alignment``;
:func:`assembly_to_run` puts it into the run's ``extra["alignment"]`` and turns a failed
alignment into an ``error`` quality flag (a poor one into a warning). The method and the
rules: ``docs/alignment.md``.
"""

from __future__ import annotations

import hashlib
import json
import os
import stat
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fieldkit.core.atomic import sha256_file
from fieldkit.core.errors import FieldkitError, IngestError
from fieldkit.core.files import file_kind
from fieldkit.core.run import QualityFlag, Run
from fieldkit.core.schema import (
    as_float,
    as_int,
    as_str,
    as_str_list,
    as_table,
    check_keys,
    load_toml,
)
from fieldkit.ingest.align import (
    WINDOW_S,
    ClockFit,
    SensorFilter,
    align_sync,
    align_xcorr,
    failed,
    gps_seconds_to_unix_ns,
    pulse_edges,
    trusted,
)
from fieldkit.ingest.pipeline import (
    IngestOptions,
    IngestReport,
    guarded_ingest,
    recording_to_run,
    source_digest,
    stream_values,
)
from fieldkit.recording.channelmap import ChannelMap
from fieldkit.recording.model import (
    METADATA_FIELDS,
    AnalogStream,
    MessageStream,
    MetaValue,
    ReadProblem,
    Recording,
    Stream,
    Truncation,
)
from fieldkit.recording.reader import open_recording
from fieldkit.sensors.calibration import Calibration, ChannelCalibration
from fieldkit.store.runstore import RunStore

MANIFEST_SUFFIX = ".run.toml"
"""File name ending of a run manifest."""
MANIFEST_MAX_BYTES = 256 * 1024
"""Largest run manifest read [bytes]."""
MAX_FILES = 16
"""Most files one run may be made of."""
ALIGNMENT_KEY = "alignment"
"""Metadata key (JSON text) and ``extra`` key (a table) of the alignment records."""
ROLES = ("daq", "imu", "can", "other")
"""What a file of a run is; it sets the default alignment method."""
METHODS = ("reference", "xcorr", "sync", "trusted")
"""How a file's clock is aligned (``reference``: it is the run's clock)."""
DEFAULT_METHOD = {"daq": "xcorr", "imu": "xcorr", "can": "sync", "other": "trusted"}
"""The method of a non-reference file that names none."""
ACC_CHANNELS = ("acc_fl", "acc_fr", "acc_rl", "acc_rr")
"""Default reference signal of ``xcorr``: the mean of the strut accelerometers."""

_RUN_KEYS = ("reference", *METADATA_FIELDS)
_FILE_KEYS = ("path", "role", "channel_map", "align", "filter", "xcorr", "sync")
_FILTER_KEYS = ("order", "cutoff_hz", "rate_hz")
_XCORR_KEYS = ("reference_topic", "reference_channels", "topic", "window_s", "max_offset_s")
_SYNC_KEYS = ("reference_topic", "reference_channel", "topic", "week", "tow", "latency_s")


def _err(message: str) -> IngestError:
    return IngestError(message)


@dataclass(frozen=True)
class XcorrSpec:
    """What ``xcorr`` correlates: the reference's strut accelerometers and the file's IMU."""

    reference_topic: str = "/daq/analog"
    reference_channels: tuple[str, ...] = ACC_CHANNELS
    topic: str = "/imu"
    """The file's ``sensor_msgs/Imu`` topic (z of its linear acceleration is used)."""
    window_s: float = WINDOW_S
    """Window length [s]."""
    max_offset_s: float = 10.0
    """Largest offset searched [s]."""


@dataclass(frozen=True)
class SyncSpec:
    """What ``sync`` pairs: pulse edges on the reference and messages in the file."""

    reference_topic: str = "/daq/sync"
    reference_channel: str = "sync"
    topic: str = "/can/GnssTime"
    week: str = "week"
    """Field of the GPS week in the messages (``""``: pair with the nearest pulse)."""
    tow: str = "tow_s"
    """Field of the GPS time of week of the pulse [s]."""
    latency_s: float = 0.0
    """Known delay from pulse to message [s]."""


@dataclass(frozen=True)
class RunFile:
    """One file of a run, as its manifest names it."""

    name: str
    """Its table name in the manifest (``[files.<name>]``)."""
    path: Path
    role: str
    method: str
    channel_map: Path | ChannelMap | None = None
    """The file's channel map (its TOML file, or one parsed)."""
    filter: SensorFilter | None = None
    """The low-pass of the signal ``xcorr`` uses from this file (the IMU's, or the strut
    accelerometers' for the reference)."""
    xcorr: XcorrSpec = field(default_factory=XcorrSpec)
    sync: SyncSpec = field(default_factory=SyncSpec)


@dataclass(frozen=True)
class RunManifest:
    """The files of one run and the metadata the files do not carry."""

    path: Path
    """The manifest file (``""`` parent for one built by :func:`group_by_stem`)."""
    files: tuple[RunFile, ...]
    reference: str
    """Name of the reference file."""
    metadata: dict[str, MetaValue] = field(default_factory=dict)

    @property
    def reference_file(self) -> RunFile:
        """The file whose clock is the run's."""
        return next(f for f in self.files if f.name == self.reference)

    @property
    def paths(self) -> tuple[Path, ...]:
        """Every file's path."""
        return tuple(f.path for f in self.files)


def _filter(value: Any, where: str) -> SensorFilter:
    t = as_table(value, where=where, error=_err)
    check_keys(t, _FILTER_KEYS, where=where, error=_err)
    for key in _FILTER_KEYS:
        if key not in t:
            raise _err(f"{where} misses {key!r}; give order, cutoff_hz and rate_hz")
    rate = as_float(t["rate_hz"], where=f"{where} rate_hz", error=_err, lo=1.0, hi=1e6)
    return SensorFilter(
        as_int(t["order"], where=f"{where} order", error=_err, lo=1, hi=8),
        as_float(t["cutoff_hz"], where=f"{where} cutoff_hz", error=_err, lo=1e-3, hi=rate / 2),
        rate,
    )


def _xcorr(value: Any, where: str) -> XcorrSpec:
    t = as_table(value, where=where, error=_err)
    check_keys(t, _XCORR_KEYS, where=where, error=_err)
    d = XcorrSpec()
    return XcorrSpec(
        as_str(t.get("reference_topic", d.reference_topic), where=f"{where} reference_topic",
               error=_err),
        as_str_list(t.get("reference_channels", list(d.reference_channels)),
                    where=f"{where} reference_channels", error=_err),
        as_str(t.get("topic", d.topic), where=f"{where} topic", error=_err),
        as_float(t.get("window_s", d.window_s), where=f"{where} window_s", error=_err, lo=1.0,
                 hi=3600.0),
        as_float(t.get("max_offset_s", d.max_offset_s), where=f"{where} max_offset_s",
                 error=_err, lo=0.01, hi=3600.0),
    )  # fmt: skip


def _sync(value: Any, where: str) -> SyncSpec:
    t = as_table(value, where=where, error=_err)
    check_keys(t, _SYNC_KEYS, where=where, error=_err)
    d = SyncSpec()
    text = {
        k: as_str(t.get(k, getattr(d, k)), where=f"{where} {k}", error=_err)
        for k in ("reference_topic", "reference_channel", "topic", "week", "tow")
    }
    latency = as_float(
        t.get("latency_s", d.latency_s), where=f"{where} latency_s", error=_err, lo=0.0, hi=1.0
    )
    return SyncSpec(**text, latency_s=latency)


def _metadata(table: Mapping[str, Any], where: str) -> dict[str, MetaValue]:
    out: dict[str, MetaValue] = {}
    for key, value in table.items():
        if key == "reference":
            continue
        kind = METADATA_FIELDS[key]
        w = f"{where} {key}"
        if kind is bool:
            if not isinstance(value, bool):
                raise _err(f"{w} must be true or false, got {value!r}")
            out[key] = value
        elif kind is int:
            out[key] = as_int(value, where=w, error=_err, lo=0, hi=2**63 - 1)
        elif kind is float:
            out[key] = as_float(value, where=w, error=_err)
        else:
            out[key] = as_str(value, where=w, error=_err)
    return out


def load_manifest(path: str | Path) -> RunManifest:
    """Parse a run manifest; file paths are relative to the manifest.

    Raises
    ------
    IngestError
        One line naming the manifest and the key: unknown keys, wrong types, a missing
        file, no or two reference files.
    """
    p = Path(path).absolute()
    raw = load_toml(p, what="run manifest", error=_err, max_bytes=MANIFEST_MAX_BYTES)
    where0 = f"run manifest {p}"
    check_keys(raw, ("run", "files"), where=where0, error=_err, noun="table")
    run = as_table(raw.get("run", {}), where=f"{where0} [run]", error=_err)
    check_keys(run, _RUN_KEYS, where=f"{where0} [run]", error=_err)
    files_t = as_table(raw.get("files", {}), where=f"{where0} [files]", error=_err)
    if not files_t:
        raise _err(f"{where0}: [files] names no file; give [files.<name>] path = ...")
    if len(files_t) > MAX_FILES:
        raise _err(f"{where0} [files]: {len(files_t)} files; at most {MAX_FILES} per run")
    reference = run.get("reference")
    if reference is not None:
        reference = as_str(reference, where=f"{where0} [run] reference", error=_err)
        if reference not in files_t:
            raise _err(
                f"{where0} [run] reference = {reference!r} names no file; files: "
                f"{', '.join(files_t)}"
            )
    files: list[RunFile] = []
    for name, value in files_t.items():
        where = f"{where0} [files.{name}]"
        t = as_table(value, where=where, error=_err)
        check_keys(t, _FILE_KEYS, where=where, error=_err)
        if "path" not in t:
            raise _err(f"{where} misses 'path'; give the file of the run")
        fpath = p.parent / as_str(t["path"], where=f"{where} path", error=_err)
        if not fpath.exists():
            raise _err(f"{where} path: {fpath} does not exist; fix the path")
        mode = os.stat(fpath).st_mode
        if not (stat.S_ISREG(mode) or stat.S_ISDIR(mode)):  # a FIFO would block the read
            raise _err(
                f"{where} path: {fpath} is not a regular file (a {file_kind(mode)}); "
                "give the recording"
            )
        role = as_str(t.get("role", "other"), where=f"{where} role", error=_err)
        if role not in ROLES:
            raise _err(f"{where} role = {role!r} is not one of {', '.join(ROLES)}")
        is_ref = name == reference or (reference is None and role == "daq")
        method = "reference" if is_ref else DEFAULT_METHOD[role]
        if "align" in t:
            method = as_str(t["align"], where=f"{where} align", error=_err)
            if method not in METHODS:
                raise _err(f"{where} align = {method!r} is not one of {', '.join(METHODS)}")
        if method == "reference" and not is_ref:
            if reference is not None:
                raise _err(f"{where} align = 'reference', but [run] reference = {reference!r}")
            is_ref = True
        if is_ref:
            method = "reference"
        cmap = None
        if "channel_map" in t:
            cmap = p.parent / as_str(t["channel_map"], where=f"{where} channel_map", error=_err)
            if not cmap.exists():
                raise _err(f"{where} channel_map: {cmap} does not exist; fix the path")
        files.append(
            RunFile(
                name,
                fpath,
                role,
                method,
                cmap,
                _filter(t["filter"], f"{where} filter") if "filter" in t else None,
                _xcorr(t["xcorr"], f"{where} xcorr") if "xcorr" in t else XcorrSpec(),
                _sync(t["sync"], f"{where} sync") if "sync" in t else SyncSpec(),
            )
        )
    refs = [f.name for f in files if f.method == "reference"]
    if len(refs) != 1:
        raise _err(
            f"{where0}: {len(refs)} reference files ({', '.join(refs) or 'none'}); name one "
            'with [run] reference = "<file>" (or give one file role = "daq")'
        )
    return RunManifest(p, tuple(files), refs[0], _metadata(run, f"{where0} [run]"))


# --- grouping ---------------------------------------------------------------------------
DAQ_SUFFIXES = (".tdms", ".mf4", ".mdf")
IMU_SUFFIXES = (".mcap", ".bag")
CAN_SUFFIXES = (".blf", ".asc")


def run_stem(path: Path) -> str:
    """A file's run stem: its name up to the first dot (``run-03.imu.mcap`` -> ``run-03``)."""
    return path.name.split(".", 1)[0]


def group_by_stem(paths: Sequence[Path]) -> tuple[list[RunManifest], list[Path]]:
    """Runs of files without a manifest: files named ``<run>.<logger>.<ext>`` of one run
    stem (:func:`run_stem`) in one folder, one of them a DAQ file (TDMS, MDF) and the
    others at most one IMU log (MCAP, bag) and one CAN log (BLF, ASC), make one run (the
    DAQ the reference, the IMU aligned by ``xcorr``, the CAN log by ``sync``). Files named
    ``<run>.<ext>`` are never grouped (the same run in two formats stays two files).
    Returns the runs and the paths left to ingest alone."""
    groups: dict[tuple[Path, str], list[Path]] = {}
    alone: list[Path] = []
    for p in paths:
        if p.name.count(".") < 2:
            alone.append(p)
            continue
        groups.setdefault((p.parent, run_stem(p)), []).append(p)
    runs: list[RunManifest] = []
    for (folder, stem), members in sorted(groups.items()):

        def kind(p: Path) -> str:
            s = p.name.lower()
            if s.endswith(DAQ_SUFFIXES):
                return "daq"
            if s.endswith(IMU_SUFFIXES):
                return "imu"
            return "can" if s.endswith(CAN_SUFFIXES) else "other"

        kinds = [kind(p) for p in members]
        ok = kinds.count("daq") == 1 and len(members) > 1 and kinds.count("imu") <= 1
        ok = ok and kinds.count("can") <= 1 and "other" not in kinds
        if not ok:
            alone.extend(members)
            continue
        files = tuple(
            RunFile(k, p.absolute(), k, "reference" if k == "daq" else DEFAULT_METHOD[k])
            for k, p in sorted(zip(kinds, members, strict=True))
        )
        runs.append(RunManifest(folder.absolute() / f"{stem}{MANIFEST_SUFFIX}", files, "daq"))
    return runs, sorted(alone)


# --- merging ----------------------------------------------------------------------------
@dataclass
class Assembly:
    """The merged recording of a run and the alignment of each of its files."""

    recording: Recording
    fits: tuple[ClockFit, ...]
    manifest: RunManifest

    @property
    def flags(self) -> list[QualityFlag]:
        """Quality flags of the alignments (``error`` for a failed one)."""
        return [f for f in (fit.flag() for fit in self.fits) if f is not None]


def _read(rf: RunFile, max_decompressed: int | None) -> Recording:
    cmap = ChannelMap.load(rf.channel_map) if isinstance(rf.channel_map, Path) else rf.channel_map
    try:
        return open_recording(rf.path, channel_map=cmap, max_decompressed=max_decompressed)
    except FieldkitError as err:
        raise type(err)(f"run file {rf.name!r}: {err}") from err


def _si_channel(rec: Recording, stream: AnalogStream, ch: str) -> NDArray[np.float64]:
    v = np.asarray(stream.channel(ch), dtype=np.float64)
    if rec.calibration is not None and ch in rec.calibration:
        return np.asarray(rec.calibration[ch].from_volts(v), dtype=np.float64)
    return v


def _fit_file(
    ref: Recording, ref_file: RunFile, rec: Recording, rf: RunFile, anchor: int
) -> ClockFit:
    """The clock of ``rf`` (read as ``rec``) against the reference ``ref``; ``anchor`` [ns]
    is the reference time the offset refers to (the reference's first stamp)."""
    name = str(rf.path)
    if rf.method == "trusted":
        return trusted(name, anchor)
    if rf.method == "xcorr":
        x = rf.xcorr
        if x.reference_topic not in ref.streams:
            return failed(name, "xcorr", f"the reference has no topic {x.reference_topic!r}",
                          anchor)  # fmt: skip
        analog = ref.streams[x.reference_topic]
        if not isinstance(analog, AnalogStream):
            return failed(name, "xcorr", f"{x.reference_topic!r} is not analog", anchor)
        missing = [c for c in x.reference_channels if c not in analog.channels]
        if missing:
            return failed(name, "xcorr", f"the reference lacks channels {missing}", anchor)
        acc = np.mean([_si_channel(ref, analog, c) for c in x.reference_channels], axis=0)
        if x.topic not in rec.streams or not isinstance(rec.streams[x.topic], MessageStream):
            return failed(name, "xcorr", f"the file has no message topic {x.topic!r}", anchor)
        imu = rec.messages(x.topic)
        lin = np.asarray(imu.fields.get("linear_acceleration", np.zeros(0)))
        if lin.ndim != 2 or lin.shape[1] != 3 or lin.shape[0] != len(imu):
            return failed(name, "xcorr", f"{x.topic!r} has no (n, 3) linear_acceleration", anchor)
        fz = np.asarray(lin[:, 2], dtype=np.float64)
        return align_xcorr(
            analog.stamp_ns,
            acc,
            imu.stamp_ns,
            fz,
            file=name,
            ref_filter=ref_file.filter,
            file_filter=rf.filter,
            window_s=x.window_s,
            max_offset_s=x.max_offset_s,
            anchor_ns=anchor,
        )
    s = rf.sync
    if s.reference_topic not in ref.streams:
        return failed(name, "sync", f"the reference has no topic {s.reference_topic!r}", anchor)
    pulses = ref.streams[s.reference_topic]
    if not isinstance(pulses, AnalogStream) or s.reference_channel not in pulses.channels:
        return failed(
            name,
            "sync",
            f"the reference topic {s.reference_topic!r} has no channel {s.reference_channel!r}",
            anchor,
        )
    edges = pulse_edges(pulses.stamp_ns, pulses.channel(s.reference_channel))
    if s.topic not in rec.streams or not isinstance(rec.streams[s.topic], MessageStream):
        return failed(name, "sync", f"the file has no message topic {s.topic!r}", anchor)
    msgs = rec.messages(s.topic)
    names = None
    times = msgs.stamp_ns
    if s.week and s.tow:
        if s.week not in msgs.fields or s.tow not in msgs.fields:
            return failed(name, "sync", f"{s.topic!r} lacks fields {s.week!r}/{s.tow!r}", anchor)
        week = np.asarray(msgs[s.week], dtype=np.float64).reshape(-1)
        tow = np.asarray(msgs[s.tow], dtype=np.float64).reshape(-1)
        if week.size != len(msgs) or tow.size != len(msgs):
            return failed(
                name, "sync", f"{s.topic!r}: {s.week!r}/{s.tow!r} are not scalars", anchor
            )
        ok = np.isfinite(week) & np.isfinite(tow) & (week >= 0) & (week <= 65535)
        ok &= (tow >= 0) & (tow < 604_800)  # a GPS week and a second of it, nothing else
        names = gps_seconds_to_unix_ns(week[ok], tow[ok])
        times = times[ok]
    return align_sync(
        edges,
        times,
        file=name,
        anchor_ns=anchor,
        message_second_ns=names,
        latency_s=s.latency_s,
        edge_resolution_s=pulses.sample_period_ns * 1e-9,
    )


def _mapped(stream: Stream, fit: ClockFit, ref_start_ns: int | None) -> Stream:
    """``stream`` on the reference clock. A first stamp that lands before the reference's
    first sample by no more than the alignment's uncertainty (3 sigma, at most a quarter of
    the stream's period) is put on it: within what the alignment knows, the two loggers
    started together, and the run keeps that first sample."""
    stamp = fit.to_reference_ns(stream.stamp_ns)
    log = fit.to_reference_ns(stream.log_time_ns)
    if ref_start_ns is not None and stamp.size > 1 and fit.usable and fit.method != "trusted":
        period = float(np.median(np.diff(stamp)))
        tol = min(3.0 * fit.offset_sigma_s * 1e9, 0.25 * period)
        if 0 < ref_start_ns - int(stamp[0]) <= tol:
            stamp[0] = ref_start_ns
    return replace(stream, stamp_ns=stamp, log_time_ns=log)


def _merge_calibration(recs: Sequence[Recording]) -> Calibration | None:
    cals = [r.calibration for r in recs if r.calibration is not None]
    if not cals:
        return None
    if len(cals) == 1:
        return cals[0]
    chans: dict[str, ChannelCalibration] = {}
    notes: dict[str, str] = {}
    for c in cals:
        for ch in c.channels:
            chans.setdefault(ch.channel, ch)
        for k, v in c.notes.items():
            notes.setdefault(k, v)
    return Calibration(tuple(chans.values()), sensor_set=cals[0].sensor_set, notes=notes)


def assemble(
    manifest: RunManifest | str | Path, *, max_decompressed: int | None = None
) -> Assembly:
    """Read the files of a run, align their clocks and merge them onto the reference clock.

    Raises
    ------
    IngestError, RecordingError
        A bad manifest, an unreadable file, or one topic in two files (naming both).
    """
    m = manifest if isinstance(manifest, RunManifest) else load_manifest(manifest)
    ref_file = m.reference_file
    order = [ref_file, *(f for f in m.files if f is not ref_file)]
    recs = {f.name: _read(f, max_decompressed) for f in order}
    ref = recs[ref_file.name]
    fits: list[ClockFit] = []
    streams: dict[str, Stream] = {}
    owner: dict[str, str] = {}
    problems: list[ReadProblem] = []
    truncated: Truncation | None = None
    firsts = [int(s.stamp_ns[0]) for s in ref.streams.values() if len(s)]
    ref_start = min(firsts) if firsts else None
    for f in order:
        rec = recs[f.name]
        if f is ref_file:
            fit = trusted(str(f.path), ref_start or 0)
        else:
            fit = _fit_file(ref, ref_file, rec, f, ref_start or 0)
            fits.append(fit)
        for topic, s in rec.streams.items():
            if topic in streams:
                raise IngestError(
                    f"run manifest {m.path}: topic {topic!r} is in both {owner[topic]} and "
                    f"{f.path}; a topic may come from one file only (rename it with a channel map)"
                )
            owner[topic] = str(f.path)
            streams[topic] = s if f is ref_file else _mapped(s, fit, ref_start)
        problems.extend(rec.problems)
        if rec.truncated_at is not None:
            cut = rec.truncated_at
            if truncated is None:
                log = cut.log_time_ns
                if log is not None and f is not ref_file:
                    log = int(fit.to_reference_ns(np.array([log]))[0])
                truncated = Truncation(cut.byte_offset, log, f"{f.path}: {cut.what}")
            else:
                problems.append(ReadProblem(str(f.path), "", f"truncated: {cut.what}"))
    meta: dict[str, MetaValue] = {}
    for f in reversed(order):  # earlier files win
        meta.update(recs[f.name].metadata)
    meta.update(m.metadata)
    meta[ALIGNMENT_KEY] = json.dumps(
        {str(fit.file): fit.as_dict() for fit in fits}, sort_keys=True, allow_nan=False
    )
    rec = Recording(
        meta,
        _merge_calibration([recs[f.name] for f in order]),
        streams,
        source=str(m.path),
        format="+".join(recs[f.name].format or "?" for f in order),
        problems=problems,
        truncated_at=truncated,
    )
    return Assembly(rec, tuple(fits), m)


def assembly_to_run(
    assembly: Assembly, options: IngestOptions | None = None, *, source_sha256: str = ""
) -> Run:
    """The run of an assembled recording: :func:`fieldkit.ingest.pipeline.recording_to_run`,
    with the alignment records as a table in ``extra["alignment"]``, the run's files in
    ``extra["source_files"]`` and the alignment flags (``error`` for a failed file) among
    the quality flags."""
    run = recording_to_run(assembly.recording, options, source_sha256=source_sha256)
    extra = dict(run.meta.extra)
    extra[ALIGNMENT_KEY] = {fit.file: fit.as_dict() for fit in assembly.fits}
    extra["source_files"] = [str(p) for p in assembly.manifest.paths]
    run.meta = replace(run.meta, extra=extra)
    run.quality = [*run.quality, *assembly.flags]
    return run


def manifest_digest(manifest: RunManifest) -> str:
    """SHA-256 of a run: the manifest's bytes (none for a run grouped by stem) and every
    file's path (relative to the manifest) and digest, in manifest order."""
    digest = hashlib.sha256()
    if manifest.path.is_file():
        digest.update(bytes.fromhex(sha256_file(manifest.path)))
    for f in manifest.files:
        digest.update(f.name.encode() + b"\0" + f.path.name.encode() + b"\0")
        digest.update(bytes.fromhex(source_digest(f.path)))
        if isinstance(f.channel_map, Path):
            digest.update(bytes.fromhex(sha256_file(f.channel_map)))
        elif f.channel_map is not None:
            digest.update(repr(f.channel_map).encode())
    return digest.hexdigest()


def ingest_manifest(
    manifest: RunManifest | str | Path,
    store: RunStore,
    *,
    options: IngestOptions | None = None,
) -> IngestReport:
    """Ingest the run of a manifest (or a run grouped by stem) into ``store``; never raises
    for bad input (a ``failed`` report and catalog row name the manifest instead).

    Skipped when the store holds this manifest and these files (:func:`manifest_digest`)
    from this fieldkit version. A failed alignment gives a stored run with an ``error``
    flag, not a failure.
    """
    opt = options or IngestOptions()
    src = Path(manifest.path if isinstance(manifest, RunManifest) else manifest).absolute()
    loaded: list[RunManifest] = []

    def digest() -> str:
        m = manifest if isinstance(manifest, RunManifest) else load_manifest(src)
        loaded.append(m)
        return manifest_digest(m)

    def convert(sha: str) -> tuple[Run, int]:
        asm = assemble(loaded[0], max_decompressed=opt.max_decompressed)
        n_values = sum(stream_values(s) for s in asm.recording.streams.values())
        return assembly_to_run(asm, opt, source_sha256=sha), n_values

    return guarded_ingest(src, store, opt, digest=digest, convert=convert)
