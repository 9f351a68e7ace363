"""A campaign written as a real trial's separate loggers: DAQ, IMU computer, CAN bus.

``fieldkit campaign simulate --split-loggers`` simulates the same runs as the single-file
campaign (same plan and seed, same signals) and writes each run as three files, each on its
own clock, and a run manifest (:mod:`fieldkit.ingest.assemble` reads it):

* ``<stem>.daq.tdms`` (:func:`fieldkit.recording.tdms.write_tdms`): ``/daq/analog`` as in
  the single file and ``/daq/sync``, channel ``sync``: the GNSS PPS as the DAQ samples it
  (5 V for 100 ms from each whole GNSS second). The DAQ's clock is the run's reference; it
  runs at GNSS rate but is set by NTP, within :data:`GNSS_AHEAD_MAX_S` of GNSS time.
* ``<stem>.imu.mcap``: the controller computer's log: ``/imu``, ``/imu/mag``,
  ``/control/command``, ``/control/state``, ``/hydraulics/oil_temperature``.
* ``<stem>.can.blf`` (:func:`fieldkit.recording.can.write_can_log`, the DBC
  ``fieldkit/data/sprayer.dbc``): ``GroundSpeed`` from the logged ground speed and
  ``GnssTime`` after each PPS with a bus latency of :data:`GNSS_LATENCY_S` plus a uniform
  jitter of +-:data:`GNSS_JITTER_S`.

The IMU computer's and the CAN logger's clocks read
``t_file = t_ref + offset + drift (t_ref - t_ref0)`` (``t_ref0``: the DAQ's first sample),
with offset and drift drawn from the run's seed (:data:`OFFSET_RANGE_S`,
:data:`DRIFT_RANGE_PPM`, random sign); the true values are in each run's manifest entry
(``clocks``). The campaign directory also holds ``can.toml`` (the channel map of the CAN
logs) and ``sprayer.dbc``. The plan's faults apply as in the single file: a dropout to
``/daq/analog``, a wrong speed to the CAN speed, a truncation cuts the IMU log (at the
chunk holding the planned reference time read as an IMU log time, so within the IMU
clock's offset of it). Same plan and seed, same bytes.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from fieldkit.campaign.plan import CampaignPlan
from fieldkit.campaign.runs import RunSpec
from fieldkit.core.atomic import NEW_FILE_MODE, atomic_write_bytes
from fieldkit.core.units import KMH
from fieldkit.recording.model import AnalogStream, MessageStream, Recording, Stream
from fieldkit.sensors import sensor_set

OFFSET_RANGE_S = (0.05, 2.0)
"""Range of the drawn clock offsets' magnitude [s]."""
DRIFT_RANGE_PPM = (20.0, 100.0)
"""Range of the drawn clock drifts' magnitude [ppm]."""
PPS_HIGH_S = 0.1
"""Width of a PPS pulse [s]."""
PPS_VOLTS = 5.0
"""High level of the PPS on the DAQ's sync channel [V]."""
GNSS_LATENCY_S = 3e-4
"""Mean delay from a PPS edge to its ``GnssTime`` frame on the CAN logger [s] (assumed;
written into the run manifest as the known latency)."""
GNSS_JITTER_S = 2e-4
"""Half-width of the uniform jitter of that delay [s] (assumed)."""
GNSS_AHEAD_MAX_S = 0.2
"""Largest difference of GNSS time and the DAQ's clock (set by NTP, rate-locked to GNSS) [s];
drawn per run, uniform in +-this."""
GPS_EPOCH_UNIX_S = 315_964_800
"""The GPS epoch (1980-01-06 UTC) in Unix seconds."""
GPS_LEAP_SECONDS = 18
"""GPS minus UTC [s]."""
IMU_TOPICS = (
    "/imu",
    "/imu/mag",
    "/control/command",
    "/control/state",
    "/hydraulics/oil_temperature",
)
"""Topics of the controller computer's log."""
CAN_MAP = "can.toml"
DBC_FILE = "sprayer.dbc"


@dataclass(frozen=True)
class Clock:
    """A logger's clock against the reference: ``t = t_ref + offset + drift (t_ref - t0)``."""

    offset_s: float
    drift_ppm: float
    t0_ns: int
    """The reference time the offset refers to [ns]."""

    def __call__(self, t_ref_ns: np.ndarray) -> np.ndarray:
        """Reference times read on this clock [ns]."""
        t = np.asarray(t_ref_ns, dtype=np.int64)
        d = (t - np.int64(self.t0_ns)).astype(np.float64)
        return t + np.rint(self.offset_s * 1e9 + self.drift_ppm * 1e-6 * d).astype(np.int64)

    def truth(self) -> dict[str, Any]:
        """The manifest's record of this clock."""
        return {"offset_s": self.offset_s, "drift_ppm": self.drift_ppm, "anchor_ns": self.t0_ns}


def _draw(rng: np.random.Generator, t0_ns: int) -> Clock:
    off = float(rng.uniform(*OFFSET_RANGE_S)) * (1 if rng.random() < 0.5 else -1)
    drift = float(rng.uniform(*DRIFT_RANGE_PPM)) * (1 if rng.random() < 0.5 else -1)
    return Clock(round(off, 9), round(drift, 6), t0_ns)


def _on_clock(s: Stream, clock: Clock) -> Stream:
    return dataclasses.replace(s, stamp_ns=clock(s.stamp_ns), log_time_ns=clock(s.log_time_ns))


def _sync_stream(analog: AnalogStream, gnss_ahead_ns: int) -> AnalogStream:
    t = analog.stamp_ns
    phase = np.mod(t + np.int64(gnss_ahead_ns), np.int64(1_000_000_000))
    level = np.where(phase < round(PPS_HIGH_S * 1e9), PPS_VOLTS, 0.0).astype(np.float32)
    return AnalogStream(
        "/daq/sync",
        ("sync",),
        analog.sample_period_ns,
        t.copy(),
        analog.log_time_ns.copy(),
        level[:, None],
        analog.block_starts.copy(),
        frame_id="daq",
    )


def _can_streams(
    rec: Recording, clock: Clock, gnss_ahead_ns: int, rng: np.random.Generator
) -> dict[str, MessageStream]:
    sp = rec.messages("/vehicle/speed")
    v = np.clip(np.hypot(sp["linear"][:, 0], sp["linear"][:, 1]) / KMH, 0.0, 250.0)
    n = len(sp)
    t_sp = clock(sp.log_time_ns)
    speed = MessageStream(
        "/can/GroundSpeed",
        "dbc/GroundSpeed",
        t_sp,
        t_sp.copy(),
        {"speed": v, "counter": (np.arange(n) % 16).astype(np.float64)},
        units={"speed": "km/h", "counter": ""},
    )
    analog = rec.analog()
    first = -(-(int(analog.stamp_ns[0]) + gnss_ahead_ns) // 1_000_000_000)
    last = (int(analog.stamp_ns[-1]) + gnss_ahead_ns) // 1_000_000_000
    secs = np.arange(first, last + 1, dtype=np.int64)  # whole GNSS (Unix) seconds
    pps_ns = secs * np.int64(1_000_000_000) - np.int64(gnss_ahead_ns)  # on the DAQ clock
    latency = GNSS_LATENCY_S + rng.uniform(-GNSS_JITTER_S, GNSS_JITTER_S, secs.size)
    t_g = clock(pps_ns + np.rint(latency * 1e9).astype(np.int64))
    gps = secs - GPS_EPOCH_UNIX_S + GPS_LEAP_SECONDS
    gnss = MessageStream(
        "/can/GnssTime",
        "dbc/GnssTime",
        t_g,
        t_g.copy(),
        {
            "tow_s": (gps % 604_800).astype(np.float64),
            "week": (gps // 604_800).astype(np.float64),
            "counter": (np.arange(secs.size) % 256).astype(np.float64),
        },
        units={"tow_s": "s", "week": "", "counter": ""},
    )
    return {speed.topic: speed, gnss.topic: gnss}


def _manifest_text(stem: str, plan: CampaignPlan) -> str:
    sset = sensor_set(plan.sprayer.sensors)
    fs = plan.runs.fs_hz
    acc = sset.accelerometer
    return f"""# Run manifest: the three loggers of run {stem}
# (written by fieldkit campaign simulate --split-loggers)
[run]
reference = "daq"

[files.daq]
path = "{stem}.daq.tdms"
role = "daq"
# the strut accelerometers' low-pass ({acc.filter_order}. order Butterworth)
filter = {{ order = {acc.filter_order}, cutoff_hz = {acc.bandwidth_hz!r}, rate_hz = {fs!r} }}

[files.imu]
path = "{stem}.imu.mcap"
role = "imu"
align = "xcorr"
# the IMU's internal low-pass ({sset.imu.model})
filter = {{ order = 2, cutoff_hz = {sset.imu.bandwidth_hz!r}, rate_hz = {fs!r} }}

[files.can]
path = "{stem}.can.blf"
role = "can"
align = "sync"
channel_map = "{CAN_MAP}"
sync = {{ reference_topic = "/daq/sync", reference_channel = "sync", topic = "/can/GnssTime", \
week = "week", tow = "tow_s", latency_s = {GNSS_LATENCY_S!r} }}
"""


CAN_MAP_TEXT = f"""# Channel map of the split campaign's CAN logs: the DBC and the ground speed
[can]
dbc = "{DBC_FILE}"
speed = {{ message = "GroundSpeed", signal = "speed", unit = "km/h" }}
"""


def dbc_bytes() -> bytes:
    """The synthetic sprayer's DBC (``fieldkit/data/sprayer.dbc``)."""
    return resources.files("fieldkit.data").joinpath(DBC_FILE).read_bytes()


def write_split(
    rec: Recording, plan: CampaignPlan, spec: RunSpec, out: Path
) -> tuple[Path, Path, dict[str, Any]]:
    """Write one run's recording as the DAQ, IMU and CAN files and its manifest.

    Returns
    -------
    (Path, Path, dict)
        The run manifest, the file a planned truncation cuts (the IMU log) and the
        manifest entry's additions (``files``, true ``clocks``).
    """
    from fieldkit.campaign.synth import _write
    from fieldkit.recording.can import write_can_log
    from fieldkit.recording.tdms import write_tdms

    stem = spec.stem
    analog = rec.analog()
    t0 = int(analog.stamp_ns[0])
    rng = np.random.default_rng(np.random.SeedSequence([spec.seed, 0x5B11]))
    imu_clock, can_clock = _draw(rng, t0), _draw(rng, t0)
    ahead_ns = round(float(rng.uniform(-GNSS_AHEAD_MAX_S, GNSS_AHEAD_MAX_S)) * 1e9)
    daq = Recording(
        dict(rec.metadata),
        rec.calibration,
        {"/daq/analog": analog, "/daq/sync": _sync_stream(analog, ahead_ns)},
    )
    imu = Recording(
        dict(rec.metadata),
        None,
        {t: _on_clock(rec.streams[t], imu_clock) for t in IMU_TOPICS if t in rec.streams},
    )
    names = {"daq": f"{stem}.daq.tdms", "imu": f"{stem}.imu.mcap", "can": f"{stem}.can.blf"}
    write_tdms(daq, out / names["daq"])
    _write(imu, out / names["imu"], dataclasses.replace(
        plan, recording=dataclasses.replace(plan.recording, format="mcap")
    ))  # fmt: skip
    dbc = out / DBC_FILE
    atomic_write_bytes(dbc, dbc_bytes(), durable=False, mode=NEW_FILE_MODE)
    atomic_write_bytes(
        out / CAN_MAP, CAN_MAP_TEXT.encode("utf-8"), durable=False, mode=NEW_FILE_MODE
    )
    write_can_log(out / names["can"], _can_streams(rec, can_clock, ahead_ns, rng), dbc)
    manifest = out / f"{stem}.run.toml"
    atomic_write_bytes(
        manifest, _manifest_text(stem, plan).encode("utf-8"), durable=False, mode=NEW_FILE_MODE
    )
    extra = {
        "files": names,
        "clocks": {"imu": imu_clock.truth(), "can": can_clock.truth()},
        "gnss_minus_daq_s": ahead_ns * 1e-9,
    }
    return manifest, out / names["imu"], extra
