"""A small synthetic recording with every topic of the recording contract.

Used by the tests, the decode benchmark and the documentation. The signals are smooth
multi-sine body motions pushed through the real sensor models (:mod:`fieldkit.sensors`);
they are not a vehicle simulation (the campaign simulator makes those).
"""

from __future__ import annotations

import numpy as np

from fieldkit.campaign.daq import sensor_streams
from fieldkit.core.signals import CORNERS
from fieldkit.recording import schemas
from fieldkit.recording.model import MessageStream, Recording, Stream
from fieldkit.sensors import SensorSet, SensorTruth, sensor_set

START_NS = 1_767_225_600_000_000_000
"""2026-01-01T00:00:00Z [ns since the Unix epoch]: the example's start time."""


def example_truth(duration_s: float, seed: int, fs_hz: float = 1000.0) -> SensorTruth:
    """Smooth random multi-sine body motion (0.5-4 Hz) of ``duration_s`` seconds."""
    rng = np.random.default_rng(seed)
    n = round(duration_s * fs_hz)
    t = np.arange(n) / fs_hz

    def sines(amp: float, k: int = 5) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        f = rng.uniform(0.5, 4.0, k)
        ph = rng.uniform(0, 2 * np.pi, k)
        a = amp * rng.uniform(0.5, 1.0, k) / k
        w = 2 * np.pi * f
        x = (a * np.sin(w * t[:, None] + ph)).sum(axis=1)
        v = (a * w * np.cos(w * t[:, None] + ph)).sum(axis=1)
        acc = (-a * w**2 * np.sin(w * t[:, None] + ph)).sum(axis=1)
        return x, v, acc

    _, _, body_acc = sines(0.05)
    pitch, pitch_rate, _ = sines(0.01)
    roll, roll_rate, _ = sines(0.005)
    corner_acc = body_acc[:, None] + rng.normal(0, 0.3, (n, 4))
    defl = np.stack([sines(0.02)[0] for _ in CORNERS], axis=1)
    pressure = 8e6 + 2e8 * defl
    return SensorTruth(
        fs_hz, body_acc, pitch, roll, pitch_rate, roll_rate, corner_acc, defl, pressure
    )


def example_recording(
    duration_s: float = 5.0,
    seed: int = 0,
    sensors: SensorSet | None = None,
    start_ns: int = START_NS,
) -> Recording:
    """A recording with ``/daq/analog``, ``/imu``, ``/imu/mag``, ``/control/command``,
    ``/control/state``, ``/vehicle/speed``, ``/gnss/fix`` and
    ``/hydraulics/oil_temperature``, ``duration_s`` long, deterministic by ``seed``."""
    sset = sensors or sensor_set("table5")
    truth = example_truth(duration_s, seed)
    readings = sset.simulate(truth, seed=seed + 1, t0_ns=start_ns)
    streams: dict[str, Stream] = sensor_streams(readings)
    rng = np.random.default_rng(seed + 2)

    def times(rate_hz: float, latency_ns: int = 500_000) -> tuple[np.ndarray, np.ndarray]:
        step = round(1e9 / rate_hz)
        stamp = start_ns + np.arange(round(duration_s * rate_hz), dtype=np.int64) * step
        return stamp + latency_ns, stamp

    log, stamp = times(100.0)
    cmd = np.clip(12 + 4 * rng.standard_normal((len(log), 8)), 0, 24)
    streams["/control/command"] = MessageStream(
        "/control/command",
        schemas.VALVE_COMMAND,
        log,
        stamp,
        {"lift_v": sset.command_volts(cmd[:, :4]), "drop_v": sset.command_volts(cmd[:, 4:])},
        frame_id="base_link",
        units={"lift_v": "V", "drop_v": "V"},
    )
    streams["/control/state"] = MessageStream(
        "/control/state",
        schemas.CONTROLLER_STATE,
        log.copy(),
        stamp.copy(),
        {
            "alpha1": rng.uniform(0.5, 1.5, len(log)).astype(np.float32),
            "alpha2": rng.uniform(0.5, 1.5, len(log)).astype(np.float32),
            "beta": np.ones(len(log), np.float32),
            "mode": np.ones(len(log), np.uint8),
            "diagnostics": np.zeros((len(log), 4), np.float32),
        },
        frame_id="base_link",
    )
    log, stamp = times(20.0)
    speed = 15 / 3.6 + 0.05 * rng.standard_normal(len(log))
    streams["/vehicle/speed"] = MessageStream(
        "/vehicle/speed",
        schemas.TWIST_STAMPED,
        log,
        stamp,
        {
            "linear": np.stack([speed, np.zeros_like(speed), np.zeros_like(speed)], axis=1),
            "angular": np.zeros((len(log), 3)),
        },
        frame_id="base_link",
    )
    dist = np.cumsum(speed) / 20.0
    streams["/gnss/fix"] = MessageStream(
        "/gnss/fix",
        schemas.NAV_SAT_FIX,
        log.copy(),
        stamp.copy(),
        {
            "latitude": np.full(len(log), 45.75),
            "longitude": 126.63 + dist / 77_700.0,
            "altitude": np.full(len(log), 150.0),
            "status": np.zeros(len(log), np.int8),
        },
        frame_id="gnss",
    )
    log, stamp = times(1.0)
    streams["/hydraulics/oil_temperature"] = MessageStream(
        "/hydraulics/oil_temperature",
        schemas.TEMPERATURE,
        log,
        stamp,
        {"temperature": 40.0 + 0.02 * np.arange(len(log)), "variance": np.full(len(log), 0.01)},
        frame_id="tank",
    )
    metadata: dict[str, str | int | float | bool] = {
        "run_id": f"example/passive/{seed:02d}",
        "campaign": "example",
        "controller": "passive",
        "run_index": seed,
        "target_speed_mps": 15 / 3.6,
        "start_time_ns": start_ns,
        "oil_temperature_start_degc": 40.0,
        "operator_notes": "synthetic example recording",
        "firmware_version": "daq-2.1.0",
        "synthetic": True,
        "seed": seed,
    }
    return Recording(metadata, sset.calibration(), streams)
