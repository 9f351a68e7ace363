"""One recording in, one calibrated :class:`~fieldkit.core.run.Run` out, into the store.

:func:`recording_to_run` is the pure part (a :class:`~fieldkit.recording.model.Recording`
to a run with quality flags): streams on one clock (:mod:`.timebase`), the IMU's body
signals, the DAQ volts calibrated to SI, everything resampled to :data:`ANALYSIS_RATE_HZ`,
derived signals (:mod:`.derive`) and quality flags (:mod:`.quality`). :func:`ingest_path`
adds the file handling: hash the source, skip bytes already ingested by this version,
store atomically, and record a failure in the catalog instead of raising, so one bad
recording never stops a batch. Hostile input is bounded before anything is allocated.
The order of work and the bounds: ``docs/ingest.md``.
"""

from __future__ import annotations

import hashlib
import math
import os
import re
import stat
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from fieldkit.core.atomic import sha256_file
from fieldkit.core.errors import FieldkitError, IngestError
from fieldkit.core.files import file_kind
from fieldkit.core.run import (
    SEAT_POSITION_KEY,
    STANDARD_CHANNELS,
    QualityFlag,
    Run,
    RunMeta,
    seat_position,
)
from fieldkit.core.signals import CORNERS
from fieldkit.ingest import derive, orientation
from fieldkit.ingest.quality import (
    QualityThresholds,
    analog_flags,
    clock_flags,
    fill_nonfinite,
    nonfinite_flags,
    read_problem_flags,
    speed_flags,
    timing_flags,
    truncation_flags,
)
from fieldkit.ingest.timebase import (
    MAX_ROWS_PER_SAMPLE,
    CleanStamps,
    StreamTiming,
    analyse,
    clean_stamps,
    clock_corrections,
    common_clock_ns,
    log_offset_ns,
    resample_to_grid,
)
from fieldkit.recording.channelmap import ChannelMap
from fieldkit.recording.model import AnalogStream, MessageStream, Recording
from fieldkit.recording.reader import open_recording
from fieldkit.sensors.analog import G_MPS2
from fieldkit.store.runstore import RunStore, validate_run_name

ANALYSIS_RATE_HZ = 200.0
"""Default analysis rate [Hz]: the IMU's rate in the recording contract; the pass band of
the anti-aliasing filter then reaches 80 Hz, past ISO 2631-1's Wk band (0.4-80 Hz) and far
past the body modes (0.7-4.1 Hz)."""
DISPLACEMENT_STATIC_KEY = "displacement_static_m"
"""Run metadata key holding the displacement reading at static equilibrium [m]."""
MIN_DURATION_S = 1.0
"""Shortest run ingested [s]; anything shorter is an error, not a run."""

EXTRA_UNITS: Mapping[str, str] = {
    **{f"stroke_{c}": "m" for c in CORNERS},
    **{f"valve_lift_{c}": "V" for c in CORNERS},
    **{f"valve_drop_{c}": "V" for c in CORNERS},
    "alpha1": "1",
    "alpha2": "1",
    "beta": "1",
    "controller_mode": "1",
}
"""Units of the columns ingest writes besides :data:`fieldkit.core.run.STANDARD_CHANNELS`."""


@dataclass(frozen=True)
class Topics:
    """Topic names of the recording contract (a channel map renames foreign topics)."""

    imu: str = "/imu"
    analog: str = "/daq/analog"
    speed: str = "/vehicle/speed"
    command: str = "/control/command"
    state: str = "/control/state"
    oil_temperature: str = "/hydraulics/oil_temperature"
    mag: str = "/imu/mag"
    """The IMU's magnetometer (``sensor_msgs/msg/MagneticField``), used where the
    orientation is estimated."""


@dataclass(frozen=True)
class IngestOptions:
    """How ingest turns a recording into a run."""

    analysis_rate_hz: float = ANALYSIS_RATE_HZ
    """Rate of the run's table [Hz]."""
    time_base: str | None = None
    """``"header"`` or ``"log"``; None takes the recording's choice (a channel map's
    ``time_base``, kept in the metadata under ``time_base``) or ``"header"``."""
    derivative_window_s: float = derive.SG_WINDOW_S
    """Savitzky-Golay differentiating window [s] (see :mod:`fieldkit.ingest.derive`)."""
    thresholds: QualityThresholds = field(default_factory=QualityThresholds)
    topics: Topics = field(default_factory=Topics)
    force: bool = False
    """Re-ingest even when the store already holds these source bytes."""
    max_decompressed: int | None = None
    """Limit on one recording's total decompressed size [bytes]; None: the readers' default
    (:func:`fieldkit.recording.budget.default_limit`), which refuses decompression bombs."""


@dataclass(frozen=True)
class IngestReport:
    """What happened to one recording."""

    source: str
    status: str
    """``"ok"``, ``"skipped"`` (already in the store) or ``"failed"``."""
    run_id: str = ""
    n_samples: int = 0
    """Rows of the run's table."""
    n_values: int = 0
    """Raw values decoded (samples x channels over all streams)."""
    seconds: float = 0.0
    """Wall time [s]."""
    flags: tuple[QualityFlag, ...] = ()
    error: str = ""

    @property
    def usable(self) -> bool:
        """Stored and without an ``error`` quality flag."""
        return self.status in ("ok", "skipped") and not any(
            f.severity == "error" for f in self.flags
        )

    def __str__(self) -> str:
        if self.status == "failed":
            # A failure's message names the file already; repeat it only where it does not.
            what = self.error
            return (
                f"{self.status:7s} {what}"
                if self.source in what
                else f"{self.status:7s} {self.source}: {what}"
            )
        return f"{self.status:7s} {self.source}: {self.run_id} ({self.n_samples} rows)"


def _worst_norm(norms: NDArray[np.float64]) -> str:
    """The norm that disqualifies most plainly: NaN or inf if any, else the smallest."""
    bad = norms[~np.isfinite(norms)]
    return str(float(bad[0])) if bad.size else f"{float(np.min(norms)):.3g}"


def _require_regular(path: Path) -> None:
    """Refuse a path (symlinks resolved) that is neither a regular file nor a directory:
    a FIFO would block the first read, a device would be read for ever."""
    mode = os.stat(path).st_mode
    if not (stat.S_ISREG(mode) or stat.S_ISDIR(mode)):
        raise IngestError(
            f"{path}: not a regular file (a {file_kind(mode)}); skipped, never opened"
        )


def source_digest(path: Path) -> str:
    """SHA-256 of a recording: its bytes, or for a directory (a ROS 2 bag) the relative
    paths and bytes of its files in sorted order.

    Raises
    ------
    IngestError
        The recording, or an entry of the bag directory, is not a regular file.
    """
    _require_regular(path)
    if path.is_dir():
        digest = hashlib.sha256()
        for entry in sorted(path.rglob("*")):
            _require_regular(entry)
        for f in sorted(p for p in path.rglob("*") if p.is_file()):
            digest.update(f.relative_to(path).as_posix().encode() + b"\0")
            digest.update(bytes.fromhex(sha256_file(f)))
        return digest.hexdigest()
    return sha256_file(path)


def stream_values(stream: MessageStream | AnalogStream) -> int:
    """Raw values a stream holds (samples x channels, or the numeric leaves of its
    messages): the decoder's unit of throughput."""
    if isinstance(stream, AnalogStream):
        return stream.n_values
    return int(sum(np.asarray(v).size for v in stream.fields.values()))


@dataclass
class _Prepared:
    """One stream on the common clock, cleaned."""

    t_ns: NDArray[np.int64]
    keep: NDArray[np.intp]
    timing: StreamTiming


def _prepare(
    stream: MessageStream | AnalogStream, time_base: str, offset_ns: int, correction_ns: int
) -> CleanStamps:
    t = common_clock_ns(
        stream.stamp_ns,
        stream.log_time_ns,
        time_base,
        correction_ns=correction_ns,
        topic=stream.topic,
    )
    return clean_stamps(t, clock_offset_ns=offset_ns, correction_ns=correction_ns)


def recording_to_run(
    rec: Recording, options: IngestOptions | None = None, *, source_sha256: str = ""
) -> Run:
    """Convert a decoded recording into a calibrated run on one time base.

    The run's quality flags include the reader's notes (``read_problem``).

    Raises
    ------
    IngestError, RecordingError, CalibrationError
        Naming the file and topic: no IMU topic, too few samples, a stream that cannot be
        trusted.
    """
    opt = options or IngestOptions()
    src = rec.source or "<recording>"
    fs = opt.analysis_rate_hz
    md = rec.metadata
    time_base = opt.time_base or str(md.get("time_base", "header"))
    th = opt.thresholds
    tp = opt.topics

    imu = rec.messages(tp.imu)
    analog = rec.analog(tp.analog) if tp.analog in rec.streams else None
    required: list[MessageStream | AnalogStream] = [imu] + ([analog] if analog else [])
    optional = {
        name: rec.streams[topic]
        for name, topic in (
            ("speed", tp.speed),
            ("command", tp.command),
            ("state", tp.state),
            ("oil", tp.oil_temperature),
        )
        if topic in rec.streams and isinstance(rec.streams[topic], MessageStream)
    }
    for s in required:
        if len(s) < 2:
            raise IngestError(f"{src} [{s.topic}]: {len(s)} messages, a run needs more")
    early: list[QualityFlag] = []
    for name, s in list(optional.items()):
        if len(np.unique(s.stamp_ns)) < 2:  # no rate, nothing to put on a time base
            del optional[name]
            early.append(
                QualityFlag(
                    "missing_topic", s.topic, f"{src} [{s.topic}]: {len(s)} messages; not used"
                )
            )

    used = [*required, *optional.values()]
    offsets = {s.topic: log_offset_ns(s.stamp_ns, s.log_time_ns) for s in used}
    corrections = (
        clock_corrections(offsets, imu.topic)
        if time_base == "header"
        else dict.fromkeys(offsets, 0)
    )
    cleaned = {
        s.topic: _prepare(s, time_base, offsets[s.topic], corrections[s.topic]) for s in used
    }
    start_ns = max(int(cleaned[s.topic].t_ns[0]) for s in required)
    end_ns = min(int(cleaned[s.topic].t_ns[-1]) for s in required)
    imu_t = cleaned[imu.topic].t_ns
    first = int(np.searchsorted(imu_t, start_ns))
    if first >= imu_t.size:
        raise IngestError(f"{src}: the streams {[s.topic for s in required]} do not overlap")
    origin_ns = int(imu_t[first])
    n_out = math.floor((end_ns - origin_ns) * 1e-9 * fs + 1e-9) + 1
    if n_out > MAX_ROWS_PER_SAMPLE * (imu_t.size - first) + fs:
        raise IngestError(
            f"{src} [{imu.topic}]: {imu_t.size - first} messages cannot support a run of "
            f"{(end_ns - origin_ns) * 1e-9:.6g} s ({n_out} rows at {fs:g} Hz, more than "
            f"{MAX_ROWS_PER_SAMPLE} per message): its stamps are spread far beyond its rate; "
            "refused (check the stamps, or ingest with --time-base log)"
        )
    if n_out < MIN_DURATION_S * fs:
        raise IngestError(
            f"{src}: the streams {[s.topic for s in required]} overlap for "
            f"{max(end_ns - origin_ns, 0) * 1e-9:.3f} s, less than {MIN_DURATION_S} s"
        )

    prepared: dict[str, _Prepared] = {}
    for s in used:
        cs = cleaned[s.topic]
        if cs.t_ns.size < 2:
            raise IngestError(f"{src} [{s.topic}]: fewer than two distinct stamps")
        prepared[s.topic] = _Prepared(cs.t_ns, cs.keep, analyse(s.topic, cs, origin_ns))
    duration_s = (n_out - 1) / fs
    flags: list[QualityFlag] = early
    for p in prepared.values():
        flags += timing_flags(p.timing, duration_s, th, source=src)
    flags += clock_flags([p.timing for p in prepared.values()], source=src)

    def on_grid(s: MessageStream | AnalogStream, x: NDArray[Any]) -> NDArray[np.float64]:
        p = prepared[s.topic]
        t_s = (p.t_ns - origin_ns) * 1e-9
        return resample_to_grid(
            t_s, np.asarray(x)[p.keep], p.timing.rate_hz, fs, n_out, topic=s.topic
        )

    def finite(s: MessageStream, name: str, affects: tuple[str, ...]) -> NDArray[np.float64]:
        """Field ``name`` of ``s`` with NaN/inf bridged, flagged on ``affects[0]``."""
        values, bad = fill_nonfinite(np.asarray(s[name], dtype=np.float64))
        flags.extend(
            nonfinite_flags(
                bad,
                channel=affects[0],
                what=f"{src} [{s.topic}] {name}",
                rate_hz=prepared[s.topic].timing.rate_hz,
                th=th,
                affects=", ".join(affects),
                all_bad=bool(np.isnan(values).all(axis=0).any()),
            )
        )
        return values

    cols: dict[str, NDArray[np.float64]] = {"t": np.arange(n_out) / fs}

    # --- IMU: gravity and tilt removed at the IMU's own rate, then resampled ---------
    q_rec = (
        finite(imu, "orientation", ("pitch", "roll", "body_acc"))
        if "orientation" in imu.fields
        else None
    )
    f_body = finite(imu, "linear_acceleration", ("body_acc",))
    omega = finite(imu, "angular_velocity", ("pitch_rate", "roll_rate", "pitch_acc", "roll_acc"))
    # recorded quaternions, or the estimate where they are absent, zero, not unit or not
    # trusted (the channel map's [imu] orientation = "estimate"): fieldkit.ingest.orientation
    mag_stream = rec.streams.get(tp.mag)
    mag = None
    if isinstance(mag_stream, MessageStream) and "magnetic_field" in mag_stream.fields:
        use_log = time_base == "log"
        mag = orientation.magnetometer_on_stamps(
            imu.log_time_ns if use_log else imu.stamp_ns,
            mag_stream.log_time_ns if use_log else mag_stream.stamp_ns,
            mag_stream["magnetic_field"],
        )
    imu_q = orientation.ingest_orientation(
        q_rec,
        prepared[imu.topic].t_ns,
        prepared[imu.topic].keep,
        f_body,
        omega,
        mag,
        request=str(md.get(orientation.REQUEST_KEY, "recorded")),
        source=src,
        topic=imu.topic,
    )
    q = imu_q.q_xyzw
    flags += imu_q.flags
    pitch, roll = derive.pitch_roll(q)
    # ZYX Euler rates from body rates: pitch' = wy cos r - wz sin r,
    # roll' = wx + (wy sin r + wz cos r) tan p
    pitch_rate = omega[:, 1] * np.cos(roll) - omega[:, 2] * np.sin(roll)
    roll_rate = omega[:, 0] + (omega[:, 1] * np.sin(roll) + omega[:, 2] * np.cos(roll)) * np.tan(
        pitch
    )
    imu_cols = np.column_stack(
        [derive.vertical_acceleration(f_body, q), pitch, roll, pitch_rate, roll_rate]
    )
    grid = on_grid(imu, imu_cols)
    for j, name in enumerate(("body_acc", "pitch", "roll", "pitch_rate", "roll_rate")):
        cols[name] = grid[:, j]
    win = opt.derivative_window_s
    cols["pitch_acc"] = derive.derivative(cols["pitch_rate"], fs, window_s=win)
    cols["roll_acc"] = derive.derivative(cols["roll_rate"], fs, window_s=win)

    # --- DAQ: volts -> SI with the recording's calibration ---------------------------
    if analog is not None:
        cols.update(_analog_columns(rec, analog, on_grid, cols, flags, opt, n_out))

    # --- slow streams ----------------------------------------------------------------
    target = float(md.get("target_speed_mps", float("nan")))
    if "speed" in optional:
        sp = optional["speed"]
        assert isinstance(sp, MessageStream)
        lin = finite(sp, "linear", ("speed", "distance"))
        cols["speed"] = on_grid(sp, np.hypot(lin[:, 0], lin[:, 1]))
        cols["distance"] = derive.distance(cols["speed"], fs)
        flags += speed_flags(cols["speed"], target, th, topic=sp.topic)
    else:
        flags.append(QualityFlag("missing_topic", tp.speed, f"{src}: no {tp.speed}; speed unknown"))
    if "command" in optional:
        cm = optional["command"]
        assert isinstance(cm, MessageStream)
        lift = on_grid(cm, finite(cm, "lift_v", ("valve_cmd_fl", "valve_lift_fl")))
        drop = on_grid(cm, finite(cm, "drop_v", ("valve_cmd_fl", "valve_drop_fl")))
        for j, c in enumerate(CORNERS):
            cols[f"valve_lift_{c}"] = lift[:, j]
            cols[f"valve_drop_{c}"] = drop[:, j]
            cols[f"valve_cmd_{c}"] = lift[:, j] - drop[:, j]  # positive lifts the body
    if "state" in optional:
        st = optional["state"]
        assert isinstance(st, MessageStream)
        for name, key in (("alpha1", "alpha1"), ("alpha2", "alpha2"), ("beta", "beta")):
            if key in st.fields:
                cols[name] = on_grid(st, finite(st, key, (name,)))
        if "mode" in st.fields:  # a code: nearest sample, not interpolated
            p = prepared[st.topic]
            t_s = (p.t_ns - origin_ns) * 1e-9
            idx = np.clip(np.searchsorted(t_s, cols["t"], side="right") - 1, 0, t_s.size - 1)
            cols["controller_mode"] = np.asarray(st["mode"], dtype=np.float64)[p.keep][idx]
    oil_start = md.get("oil_temperature_start_degc")
    if "oil" in optional:
        ot = optional["oil"]
        assert isinstance(ot, MessageStream)
        cols["oil_temperature"] = on_grid(ot, finite(ot, "temperature", ("oil_temperature",)))
        if oil_start is None:
            oil_start = float(cols["oil_temperature"][0])

    flags += truncation_flags(rec.truncated_at, src, origin_ns)
    flags += read_problem_flags(rec.problems)

    campaign = str(md.get("campaign", "default"))
    controller = str(md.get("controller", "unknown"))
    run_index = int(md.get("run_index", 0))
    stem = _NOT_NAME_CHARS.sub("_", Path(src).stem).strip(" ") or "run"
    run_id = str(md.get("run_id", "") or f"{campaign}/{controller}/{stem}")
    for key, value in (("run_id", run_id), ("campaign", campaign), ("controller", controller)):
        try:
            validate_run_name(key.replace("_", " "), value)
        except FieldkitError as err:
            raise IngestError(
                f"{src}: metadata {key!r}: {err}; fix the recording's metadata"
            ) from None
    known = {
        "run_id",
        "campaign",
        "controller",
        "run_index",
        "target_speed_mps",
        "start_time_ns",
        "oil_temperature_start_degc",
    }
    extra: dict[str, Any] = {k: v for k, v in md.items() if k not in known}
    if SEAT_POSITION_KEY in extra:  # JSON text in the file, [x, y, z] [m] in the run
        where = f"{src}: metadata {SEAT_POSITION_KEY!r}"
        extra[SEAT_POSITION_KEY] = list(
            seat_position(md[SEAT_POSITION_KEY], where=where, error=IngestError)
        )
    extra.update(
        {
            "source_format": rec.format,
            "time_base": time_base,
            "analysis_rate_hz": fs,
            "orientation": imu_q.metadata,
            "recording_start_time_ns": md.get("start_time_ns"),
            "timing": {
                p.timing.topic: {
                    "rate_hz": p.timing.rate_hz,
                    "jitter_s": p.timing.jitter_s,
                    "clock_offset_s": p.timing.clock_offset_s,
                    "clock_correction_s": p.timing.correction_s,
                    "gap_total_s": p.timing.gap_total_s,
                }
                for p in prepared.values()
            },
        }
    )
    meta = RunMeta(
        run_id=run_id,
        campaign=campaign,
        controller=controller,
        run_index=run_index,
        target_speed_mps=target,
        start_time_ns=origin_ns,
        oil_temperature_start_degc=None if oil_start is None else float(oil_start),
        source_file=rec.source,
        source_sha256=source_sha256,
        extra=extra,
    )
    data = pd.DataFrame(cols)
    units = {k: STANDARD_CHANNELS.get(k) or EXTRA_UNITS.get(k, "") for k in data.columns}
    units.update(_analog_units(rec, analog, data.columns))
    return Run(meta=meta, data=data, units=units, quality=flags)


_NOT_NAME_CHARS = re.compile(r"[^A-Za-z0-9 _.+@~,=-]+")
# characters a file name may hold that a run id may not (see validate_run_name)


def _analog_units(rec: Recording, analog: AnalogStream | None, columns: Any) -> dict[str, str]:
    if analog is None or rec.calibration is None:
        return {}
    out = {}
    for ch in analog.channels:
        if ch in columns and ch in rec.calibration:
            out[ch] = rec.calibration[ch].unit
    return out


def _analog_columns(
    rec: Recording,
    analog: AnalogStream,
    on_grid: Any,
    cols: Mapping[str, NDArray[np.float64]],
    flags: list[QualityFlag],
    opt: IngestOptions,
    n_out: int,
) -> dict[str, NDArray[np.float64]]:
    src = rec.source or "<recording>"
    cal = rec.calibration
    if cal is None:
        raise IngestError(
            f"{src} [{analog.topic}]: the recording carries no calibration, so its volts "
            "cannot be converted to SI; add the calibration (or map the channels)"
        )
    names: list[str] = []
    values: list[NDArray[np.float64]] = []
    rate_hz = 1e9 / analog.sample_period_ns if analog.sample_period_ns > 0 else 0.0
    for j, ch in enumerate(analog.channels):
        volts: NDArray[Any] = analog.volts[:, j]
        if not np.isfinite(volts).all():
            volts, bad = fill_nonfinite(volts)
            flags.extend(
                nonfinite_flags(
                    bad,
                    channel=ch,
                    what=f"{src} [{analog.topic}] {ch}",
                    rate_hz=rate_hz,
                    th=opt.thresholds,
                    all_bad=bool(np.isnan(volts).all()),
                )
            )
        if ch not in cal:
            flags.append(
                QualityFlag(
                    "uncalibrated",
                    ch,
                    f"{src} [{analog.topic}] {ch}: no calibration entry; channel dropped",
                )
            )
            continue
        entry = cal[ch]
        flags.extend(analog_flags(ch, volts, entry, opt.thresholds, topic=analog.topic))
        names.append(ch)
        values.append(entry.from_volts(volts))
    if not names:
        return {}
    grid = on_grid(analog, np.column_stack(values))
    by_name = {n: grid[:, j] for j, n in enumerate(names)}
    out: dict[str, NDArray[np.float64]] = {}
    fs = opt.analysis_rate_hz
    tilt = np.cos(cols["pitch"]) * np.cos(cols["roll"])
    static = rec.metadata.get(DISPLACEMENT_STATIC_KEY)
    for c in CORNERS:
        if f"acc_{c}" in by_name:
            # the strut accelerometer senses along the strut: gravity reads g cos(p) cos(r)
            out[f"corner_acc_{c}"] = by_name.pop(f"acc_{c}") - G_MPS2 * tilt
        if f"disp_{c}" in by_name:
            stroke = by_name.pop(f"disp_{c}")
            ref = float(static) if static is not None else float(np.mean(stroke))
            out[f"stroke_{c}"] = stroke
            out[f"defl_{c}"] = stroke - ref
            out[f"defl_vel_{c}"] = derive.derivative(
                out[f"defl_{c}"], fs, window_s=opt.derivative_window_s
            )
        if f"press_{c}" in by_name:
            out[f"pressure_{c}"] = by_name.pop(f"press_{c}")
    if static is None and any(f"disp_{c}" in names for c in CORNERS):
        flags.append(
            QualityFlag(
                "static_reference",
                analog.topic,
                f"{src}: no {DISPLACEMENT_STATIC_KEY!r} in the metadata; deflection is "
                "measured from each strut's mean stroke over the run",
                "info",
            )
        )
    out.update(by_name)  # channels fieldkit has no name for keep their own
    return out


def ingest_path(
    path: Path | str,
    store: RunStore,
    channel_map: ChannelMap | str | Path | None = None,
    *,
    options: IngestOptions | None = None,
) -> IngestReport:
    """Ingest one recording into ``store``; never raises for a bad recording.

    Parameters
    ----------
    path
        A recording (MCAP, ROS 1 bag, CSV) or a ROS 2 bag directory. Opened read-only.
    store
        The run store.
    channel_map
        A channel map (or its TOML file) for a foreign recording, or None; its
        ``time_base`` is used unless ``options.time_base`` is set.
    options
        Ingest options (analysis rate, time base, thresholds, ``force``).

    Returns
    -------
    IngestReport
        ``skipped`` when the store already holds these source bytes from this fieldkit
        version; ``failed`` (and a ``failed`` catalog row naming file and topic) when the
        recording cannot be ingested; ``ok`` otherwise. A failed recording is retried on
        every call: its failure row is replaced, not trusted.
    """
    opt = options or IngestOptions()
    src = Path(path).absolute()

    def digest() -> str:
        if not src.exists():
            raise IngestError(f"{src}: no such file or directory")
        _require_regular(src)
        return source_digest(src)

    def convert(sha: str) -> tuple[Run, int]:
        cmap = ChannelMap.load(channel_map) if isinstance(channel_map, str | Path) else channel_map
        run_opt = opt
        if cmap is not None and opt.time_base is None:
            run_opt = replace(opt, time_base=cmap.time_base)  # the user's choice, on record
        rec = open_recording(src, channel_map=cmap, max_decompressed=opt.max_decompressed)
        n_values = sum(stream_values(s) for s in rec.streams.values())
        return recording_to_run(rec, run_opt, source_sha256=sha), n_values

    return guarded_ingest(src, store, opt, digest=digest, convert=convert)


def guarded_ingest(
    src: Path,
    store: RunStore,
    options: IngestOptions,
    *,
    digest: Callable[[], str],
    convert: Callable[[str], tuple[Run, int]],
) -> IngestReport:
    """Ingest one run of source ``src`` (a file, or a run manifest) into ``store``; never
    raises for bad input.

    ``digest()`` hashes the source; the store's row for that hash from this fieldkit
    version makes the report ``skipped`` (unless ``options.force``). Otherwise
    ``convert(digest)`` gives the run and the raw values it decoded, and the run is stored.
    Any error becomes a ``failed`` report and a catalog failure row naming ``src``: one bad
    recording never stops a batch.
    """
    t0 = time.perf_counter()
    sha = ""
    try:
        sha = digest()
        if not options.force:
            row = store.current(sha)
            if row is not None:
                return IngestReport(
                    str(src),
                    "skipped",
                    row.run_id,
                    n_samples=row.n_samples,
                    seconds=time.perf_counter() - t0,
                    flags=tuple(QualityFlag(**q) for q in row.quality),
                )
        run, n_values = convert(sha)
        store.put(run)
        return IngestReport(
            str(src),
            "ok",
            run.meta.run_id,
            n_samples=len(run.data),
            n_values=n_values,
            seconds=time.perf_counter() - t0,
            flags=tuple(run.quality),
        )
    except Exception as err:  # one bad recording must never stop a batch
        message = str(err)
        if not isinstance(err, FieldkitError):
            message = (
                f"{src}: unexpected {type(err).__name__} while ingesting: {err} "
                "(a fieldkit bug: please report it with the file)"
            )
        elif str(src) not in message:
            message = f"{src}: {message}"
        try:
            store.record_failure(src, message, source_sha256=sha)
        except FieldkitError as store_err:
            message += f" (and the failure could not be recorded: {store_err})"
        return IngestReport(str(src), "failed", error=message, seconds=time.perf_counter() - t0)
