"""Recordings with known signals, built in memory for the ingest tests and benchmark.

The truth is analytic (band-limited sines, < 5 Hz), so that what ingest returns can be
compared with closed forms: the DAQ volts go through the Table 5 calibration and 16-bit
quantisation, the IMU carries exact float64 orientation, specific force and body rates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fieldkit.core.signals import CORNERS
from fieldkit.recording import schemas
from fieldkit.recording.model import AnalogStream, MessageStream, Recording
from fieldkit.sensors import ANALOG_CHANNELS, G_MPS2, sensor_set

START_NS = 1_767_225_600_000_000_000
SPEED_MPS = 15 / 3.6


@dataclass(frozen=True)
class Truth:
    """Analytic signals: value, first and second derivative at times ``t`` [s]."""

    amp: float
    f_hz: float
    phase: float = 0.0
    mean: float = 0.0

    def __call__(self, t: np.ndarray, d: int = 0) -> np.ndarray:
        w = 2 * np.pi * self.f_hz
        if d == 0:
            return self.mean + self.amp * np.sin(w * t + self.phase)
        if d == 1:
            return self.amp * w * np.cos(w * t + self.phase)
        return -self.amp * w**2 * np.sin(w * t + self.phase)


HEAVE = Truth(1.5, 2.1)  # body vertical acceleration [m/s^2]
PITCH = Truth(0.02, 1.3)  # [rad]
ROLL = Truth(0.01, 0.7, 1.0)  # [rad]
CORNER = {c: Truth(2.0 + 0.3 * i, 1.7 + 0.4 * i, 0.5 * i) for i, c in enumerate(CORNERS)}
DEFL = {c: Truth(0.02 + 0.002 * i, 1.1 + 0.3 * i, 0.3 * i) for i, c in enumerate(CORNERS)}
PRESS = {c: Truth(1e6, 0.9 + 0.2 * i, 0.1 * i, 8e6) for i, c in enumerate(CORNERS)}
STATIC_M = 0.5


def quat(pitch: np.ndarray, roll: np.ndarray) -> np.ndarray:
    cy, sy = np.cos(pitch / 2), np.sin(pitch / 2)
    cx, sx = np.cos(roll / 2), np.sin(roll / 2)
    return np.stack([cy * sx, sy * cx, -sy * sx, cy * cx], axis=1)


def rot(pitch: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """Body -> world rotation matrices R = Ry(pitch) Rx(roll), shape (n, 3, 3)."""
    cp, sp, cr, sr = np.cos(pitch), np.sin(pitch), np.cos(roll), np.sin(roll)
    z, o = np.zeros_like(pitch), np.ones_like(pitch)
    ry = np.stack([cp, z, sp, z, o, z, -sp, z, cp], axis=1).reshape(-1, 3, 3)
    rx = np.stack([o, z, z, z, cr, -sr, z, sr, cr], axis=1).reshape(-1, 3, 3)
    return ry @ rx


def make_recording(
    duration_s: float = 6.0,
    *,
    run_index: int = 0,
    controller: str = "passive",
    imu_clock_offset_ns: int = 0,
    speed_mps: float = SPEED_MPS,
    corner_scale: float = 1.0,
) -> Recording:
    """A recording of the contract's topics with the analytic truth above."""
    sset = sensor_set("table5")
    cal = sset.calibration()
    # --- DAQ, 1 kHz in 10-sample blocks --------------------------------------------
    n = round(duration_s * 1000)
    t = np.arange(n) / 1000.0
    stamp = START_NS + np.arange(n, dtype=np.int64) * 1_000_000
    tilt = np.cos(PITCH(t)) * np.cos(ROLL(t))
    values = {}
    for c in CORNERS:
        values[f"acc_{c}"] = corner_scale * CORNER[c](t) + G_MPS2 * tilt
        values[f"disp_{c}"] = STATIC_M + DEFL[c](t)
        values[f"press_{c}"] = PRESS[c](t)
    volts = np.column_stack(
        [
            sset.daq.quantise(
                np.clip(cal[ch].to_volts(values[ch]), cal[ch].volts_lo, cal[ch].volts_hi)
            )
            for ch in ANALOG_CHANNELS
        ]
    ).astype(np.float32)
    block = np.arange(0, n, 10, dtype=np.int64)
    log = stamp + 11_000_000  # a block is logged 1 ms after its last sample
    analog = AnalogStream(
        "/daq/analog", ANALOG_CHANNELS, 1_000_000, stamp, log, volts, block, frame_id="daq"
    )
    # --- IMU, 200 Hz ----------------------------------------------------------------
    m = round(duration_s * 200)
    ti = np.arange(m) / 200.0
    istamp = START_NS + np.arange(m, dtype=np.int64) * 5_000_000
    p, r = PITCH(ti), ROLL(ti)
    f_world = np.column_stack([np.zeros(m), np.zeros(m), HEAVE(ti) + G_MPS2])
    f_body = np.einsum("nji,nj->ni", rot(p, r), f_world)  # R^T f
    omega = np.column_stack([ROLL(ti, 1), PITCH(ti, 1) * np.cos(r), -PITCH(ti, 1) * np.sin(r)])
    imu = MessageStream(
        "/imu",
        schemas.IMU,
        istamp + 1_000_000,
        istamp - imu_clock_offset_ns,
        {"orientation": quat(p, r), "angular_velocity": omega, "linear_acceleration": f_body},
        frame_id="imu_link",
    )
    # --- slow streams ---------------------------------------------------------------
    k = round(duration_s * 20)
    ts = START_NS + np.arange(k, dtype=np.int64) * 50_000_000
    sp = np.full(k, speed_mps)
    speed = MessageStream(
        "/vehicle/speed",
        schemas.TWIST_STAMPED,
        ts + 2_000_000,
        ts,
        {"linear": np.column_stack([sp, np.zeros(k), np.zeros(k)]), "angular": np.zeros((k, 3))},
    )
    j = round(duration_s)
    to = START_NS + np.arange(j, dtype=np.int64) * 1_000_000_000
    oil = MessageStream(
        "/hydraulics/oil_temperature",
        schemas.TEMPERATURE,
        to + 1_000_000,
        to,
        {"temperature": 40.0 + 0.1 * np.arange(j), "variance": np.full(j, 0.01)},
    )
    metadata: dict[str, str | int | float | bool] = {
        "run_id": f"test/{controller}/{run_index:02d}",
        "campaign": "test",
        "controller": controller,
        "run_index": run_index,
        "target_speed_mps": SPEED_MPS,
        "start_time_ns": START_NS,
        "displacement_static_m": STATIC_M,
        "synthetic": True,
    }
    streams = {s.topic: s for s in (analog, imu, speed, oil)}
    return Recording(metadata, cal, streams)  # type: ignore[arg-type]
