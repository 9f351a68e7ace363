"""The Kalman observer (paper §2.2.1) run offline on a recorded run.

:func:`observe_run` builds the observer's measurement matrix from a
:class:`~fieldkit.core.run.Run`'s channels (:data:`SENSOR_CHANNELS`, per sensor group of
:class:`~fieldkit.control.observer.KalmanTuning`), takes a known active force [N] where one
is given (zero by default, left to the force noise; ``force="estimate"`` from the chamber
pressures, :func:`active_force_estimate`), filters the whole run and returns an
:class:`~fieldkit.control.observer_result.ObserverResult`. With a synthetic run's truth
table, Er of Eq. (9) follows (:func:`er_summary`). The default filter is the steady-state
one the controllers run in the loop; ``filter="filterpy"`` is the time-varying one. Why
these defaults: ``docs/checks.md``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from fieldkit.control.observer import KalmanObserver, KalmanTuning, plant_model
from fieldkit.control.observer_nonlinear import (
    NonlinearObserver,
    NonlinearTuning,
    SensorBias,
    SensorFilter,
    spool_from_command,
)
from fieldkit.control.observer_result import OUTPUT_NAMES, ObserverResult
from fieldkit.core import signals as sig
from fieldkit.core.errors import AnalysisError, ParameterError
from fieldkit.core.run import VALVE_LOG_KEY, QualityFlag, Run
from fieldkit.core.signals import CORNERS
from fieldkit.plant.params import PlantParams
from fieldkit.plant.strut import strut_force

SENSOR_CHANNELS: Mapping[str, tuple[tuple[int, str], ...]] = {
    "corner_acc": tuple((sig.Y_CORNER_ACC + i, f"corner_acc_{c}") for i, c in enumerate(CORNERS)),
    "gyro": ((sig.Y_PITCH_RATE, "pitch_rate"), (sig.Y_ROLL_RATE, "roll_rate")),
    "body_acc": ((sig.Y_BODY_ACC, "body_acc"),),
    "angular_acc": ((sig.Y_PITCH_ACC, "pitch_acc"), (sig.Y_ROLL_ACC, "roll_acc")),
    "defl": tuple((sig.Y_DEFL + i, f"defl_{c}") for i, c in enumerate(CORNERS)),
    "unsprung_acc": tuple(
        (sig.Y_UNSPRUNG_ACC + i, f"unsprung_acc_{c}") for i, c in enumerate(CORNERS)
    ),
}
"""Run channels feeding each observer sensor group, with their slot in the ``y`` vector."""

Y_CHANNELS: Mapping[int, str] = {
    **{idx: name for group in SENSOR_CHANNELS.values() for idx, name in group},
    **{sig.Y_PRESSURE + i: f"pressure_{c}" for i, c in enumerate(CORNERS)},
    sig.Y_SPEED: "speed",
}
"""Run channel for every slot of the measurement vector ``y`` (:mod:`fieldkit.core.signals`)."""

FILTERS = ("steady-state", "filterpy")
"""Filter kinds of the linear observer in :func:`observe_run`."""
OBSERVERS = ("linear", "nonlinear", "auto")
"""Observers of :func:`observe_run`: the linear Kalman filter, the extended one of
:mod:`fieldkit.control.observer_nonlinear`, or the best the run's sensors support
(:func:`choose_observer`)."""
_RAW_GROUP = {"acc": "corner_acc", "disp": "defl", "press": "pressure"}
"""Raw DAQ channel prefix -> observer sensor group (for quality flags on raw channels)."""
_NONLINEAR_GROUPS = ("corner_acc", "gyro", "defl", "pressure")
"""Sensor groups the nonlinear observer reads from a recorded run."""
RECORDED_P0_SCALE = 100.0
"""Initial covariance of the nonlinear observer on a recorded run, as a multiple of its
steady-state a-posteriori covariance: a diffuse start. A recorded run begins under way with
oil the controller charged in its lead-in, a state the stationary covariance of the linear
part does not cover (its first seconds then carry a heave-velocity transient of up to
0.3 m/s RMS). Basis and figures: ``docs/control.md`` ("The nonlinear observer")."""
HEAVE_CROSSOVER_HZ = 4.0
"""Frequency [Hz] below which :func:`heave_channel` takes the sprung corner velocities from
the integrated corner accelerometers instead of the filter (zero-phase 2nd-order edge)."""
HEAVE_SETTLE_S = 3.0
"""Start interval [s] kept out of :func:`heave_channel`'s integration constant (the
filter's own start transient)."""
DAQ_GROUPS = ("corner_acc", "defl", "pressure")
"""Observer sensor groups the DAQ samples (Table 5's analog strut sensors): a dropout of
its stream takes them all at once."""
LINE_TOLERANCE = 1e-9
"""Second difference of a channel, relative to its largest magnitude, below which three
samples lie on one straight line: the line ingest bridges a dropout with (its rounding is
near 1e-15; a sensor's noise and quantisation are far above 1e-9)."""
DROPOUT_GUARD_S = 0.1
"""Time [s] added on each side of a located bridge when the run does not state how long
its DAQ stream was missing (the reach of the resampler's filter, which mixes the bridge
into the samples beside it)."""


def channel_array(run: Run, name: str, *, gaps: str = "error") -> np.ndarray:
    """One channel of ``run`` as float64, NaN gaps refused or linearly bridged.

    Parameters
    ----------
    run
        The run.
    name
        Channel name.
    gaps
        ``"error"``: a NaN/inf sample raises; ``"interpolate"``: gaps are bridged linearly
        in time (dropouts ingest flagged), the ends held.

    Raises
    ------
    AnalysisError
        Missing channel (listing what the run holds), unbridgeable or refused gaps.
    """
    x = run.channel(name).to_numpy(dtype=np.float64)
    bad = ~np.isfinite(x)
    if not bad.any():
        return x
    if gaps != "interpolate":
        first = float(run.data["t"].to_numpy()[np.flatnonzero(bad)[0]])
        raise AnalysisError(
            f"run {run.meta.run_id!r} channel {name!r}: {int(bad.sum())} NaN/inf samples, the "
            f"first at t = {first:.3f} s; pass gaps='interpolate' to bridge dropouts or drop "
            "the run"
        )
    if bad.all():
        raise AnalysisError(f"run {run.meta.run_id!r} channel {name!r}: no finite sample")
    t = run.data["t"].to_numpy(dtype=np.float64)
    out = x.copy()
    out[bad] = np.interp(t[bad], t[~bad], x[~bad])
    return out


def measurement_matrix(run: Run, sensors: tuple[str, ...], *, gaps: str = "error") -> np.ndarray:
    """The (N, N_Y) measurement vectors of ``run`` for the observer's sensor groups.

    Slots of groups not in ``sensors`` are zero (the observer reads only its own).

    Raises
    ------
    AnalysisError
        A channel a group needs is missing; the message names it, the group and the fix.
    """
    n = len(run.data)
    y = np.zeros((n, sig.N_Y))
    for group in sensors:
        if group not in SENSOR_CHANNELS:
            raise ParameterError(
                f"unknown observer sensor group {group!r}; valid: {', '.join(SENSOR_CHANNELS)}"
            )
        for idx, name in SENSOR_CHANNELS[group]:
            if name not in run.data.columns:
                raise AnalysisError(
                    f"run {run.meta.run_id!r} has no channel {name!r}, which the observer's "
                    f"sensor group {group!r} needs; drop {group!r} from KalmanTuning.sensors "
                    f"(now {sensors}) or ingest the sensor"
                )
            y[:, idx] = channel_array(run, name, gaps=gaps)
    return y


def active_force_estimate(
    run: Run, plant: PlantParams, *, gaps: str = "error"
) -> np.ndarray | None:
    """Active force on each strut [N] (N, 4) estimated from the run's sensors, or None.

    The chamber pressure gives the total strut force on the body, ``p*A1 - F0`` (static
    load removed); the passive strut of Eq. (1) at the measured deflection and strut
    velocity gives the passive part; the difference is what the active system adds,
    whatever the actuator model (``docs/checks.md``). None when the run has no valve
    commands (passive) or no pressure and strut-velocity channels to estimate it from.
    """
    if not any(f"valve_cmd_{c}" in run.data.columns for c in CORNERS):
        return None
    need = [f"{p}_{c}" for p in ("pressure", "defl", "defl_vel") for c in CORNERS]
    if any(n not in run.data.columns for n in need):
        return None
    area = plant.hps.area_rodless_m2
    out = np.zeros((len(run.data), 4))
    for i, c in enumerate(CORNERS):
        total = channel_array(run, f"pressure_{c}", gaps=gaps) * area
        total -= plant.sprayer.static_strut_load_n[i]
        x_l = -channel_array(run, f"defl_{c}", gaps=gaps)  # Eq. (1): xL = -defl
        v_l = -channel_array(run, f"defl_vel_{c}", gaps=gaps)
        out[:, i] = total - strut_force(plant.hps, x_l, v_l, end_stops=True)
    return out


def default_tuning(run: Run, plant: PlantParams) -> KalmanTuning:
    """:class:`KalmanTuning` for the run: the design speed is the run's mean ground speed
    (its ``speed`` channel, else its target speed), everything else the defaults."""
    del plant  # the defaults do not depend on the plant
    speed = float("nan")
    if "speed" in run.data.columns:
        v = run.data["speed"].to_numpy(dtype=np.float64)
        speed = float(np.nanmean(v)) if np.isfinite(v).any() else float("nan")
    if not (np.isfinite(speed) and speed > 0.0):
        speed = float(run.meta.target_speed_mps)
    if not (np.isfinite(speed) and speed > 0.0):
        return KalmanTuning()
    return KalmanTuning(speed_mps=speed)


def truth_outputs(
    truth: pd.DataFrame | str | Path, t_s: np.ndarray, plant: PlantParams
) -> np.ndarray:
    """True observer outputs (N, 19) on the run's time base from a truth table.

    Parameters
    ----------
    truth
        A synthetic run's true signals (``fieldkit.campaign.synth.truth_frame``: ``t`` [s],
        ``z_b_rate`` [m/s], ``pitch_rate``, ``roll_rate`` [rad/s], ``zu_rate_*`` [m/s],
        ``defl_*`` [m], ``defl_rate_*`` [m/s]) or a path to its Parquet file.
    t_s
        The run's sample times [s]; the truth is linearly interpolated onto them.
    plant
        Plant whose corner levers (Eq. 5) give the strut-top velocities.

    Raises
    ------
    AnalysisError
        A column is missing or the truth does not cover the run.
    """
    frame = pd.read_parquet(truth) if isinstance(truth, str | Path) else truth
    label = str(truth) if isinstance(truth, str | Path) else "truth table"
    need = [
        "t",
        "z_b_rate",
        "pitch_rate",
        "roll_rate",
        *(f"{p}_{c}" for p in ("zu_rate", "defl", "defl_rate") for c in CORNERS),
    ]
    missing = [c for c in need if c not in frame.columns]
    if missing:
        raise AnalysisError(
            f"{label}: missing true columns {missing}; expected the campaign's truth table"
        )
    tt = frame["t"].to_numpy(dtype=np.float64)
    if t_s[0] < tt[0] - 1e-9 or t_s[-1] > tt[-1] + 1e-9:
        raise AnalysisError(
            f"{label}: covers {tt[0]:.3f}..{tt[-1]:.3f} s but the run spans "
            f"{t_s[0]:.3f}..{t_s[-1]:.3f} s; is it the truth of this run?"
        )

    def col(name: str) -> np.ndarray:
        return np.asarray(np.interp(t_s, tt, frame[name].to_numpy(dtype=np.float64)))

    heave, pitch, roll = col("z_b_rate"), col("pitch_rate"), col("roll_rate")
    out = np.zeros((t_s.size, len(OUTPUT_NAMES)))
    for i, (p, r) in enumerate(plant.sprayer.corner_lever_m):
        c = CORNERS[i]
        out[:, OUTPUT_NAMES.index(f"vs_{c}")] = heave + p * pitch + r * roll  # Eq. (5)
        out[:, OUTPUT_NAMES.index(f"vu_{c}")] = col(f"zu_rate_{c}")
        out[:, OUTPUT_NAMES.index(f"defl_{c}")] = col(f"defl_{c}")
        out[:, OUTPUT_NAMES.index(f"defl_rate_{c}")] = col(f"defl_rate_{c}")
    out[:, OUTPUT_NAMES.index("heave_rate")] = heave
    out[:, OUTPUT_NAMES.index("pitch_rate")] = pitch
    out[:, OUTPUT_NAMES.index("roll_rate")] = roll
    return out


def flagged_groups(run: Run, *, bridged: bool = False) -> set[str]:
    """Observer sensor groups with an error quality flag on one of their channels (raw DAQ
    names ``acc_*``, ``disp_*``, ``press_*``, derived ``corner_acc_*``, ``defl_*``,
    ``pressure_*``, the IMU's ``pitch_rate`` / ``roll_rate`` / ``/imu``, the DAQ's topic
    ``/daq/...`` for all its strut sensors). Warnings, such as
    a few saturated samples, leave the group in: the nonlinear observer skips the clipped
    readings. With ``bridged`` the dropouts of the DAQ stream are not counted (the caller
    marks their samples missing, :func:`dropout_bridge`)."""
    out: set[str] = set()
    for flag in run.quality:
        if flag.severity != "error":
            continue
        if bridged and _is_daq_dropout(flag):
            continue
        ch = flag.channel
        stem = ch.rsplit("_", 1)[0] if "_" in ch else ch
        if stem in _RAW_GROUP:
            out.add(_RAW_GROUP[stem])
        for group, chans in SENSOR_CHANNELS.items():
            if any(ch == name for _, name in chans):
                out.add(group)
        if ch.startswith("pressure_"):
            out.add("pressure")
        if ch.startswith("/imu"):
            out.add("gyro")
        if ch.startswith("/daq"):  # a DAQ-wide error (dropout): every analog strut sensor
            out.update(("corner_acc", "defl", "pressure"))
    return out


def _has(run: Run, group: str) -> bool:
    if group == "pressure":
        return all(f"pressure_{c}" in run.data.columns for c in CORNERS)
    return all(name in run.data.columns for _, name in SENSOR_CHANNELS[group])


def _is_daq_dropout(flag: QualityFlag) -> bool:
    """An error flag saying the DAQ stream itself was missing for a while (ingest bridged
    the gap with a straight line)."""
    return flag.severity == "error" and flag.code == "dropout" and flag.channel.startswith("/daq")


@dataclass(frozen=True)
class DropoutBridge:
    """The samples of a run its DAQ did not record, located in the run's data.

    Attributes
    ----------
    missing
        (N,) True where the DAQ's strut sensors (:data:`DAQ_GROUPS`) are missing: the
        bridged stretch and the samples its resampling reached.
    stated_s
        Time the DAQ stream was missing [s], as ingest stated it (the run's timing
        metadata), else the located stretches' length.
    masked_s
        Time marked missing [s].
    """

    missing: np.ndarray
    stated_s: float
    masked_s: float


def _line_cores(x: np.ndarray, min_len: int) -> list[tuple[int, int]]:
    """Stretches ``[a, b)`` of samples that lie, in every column of ``x`` (N, k) at once,
    on the straight line through their neighbours (:data:`LINE_TOLERANCE`), at least
    ``min_len`` long."""
    scale = np.max(np.abs(x), axis=0)
    d2 = np.abs(x[2:] - 2.0 * x[1:-1] + x[:-2])
    line = np.zeros(x.shape[0], dtype=bool)
    line[1:-1] = np.all(d2 <= LINE_TOLERANCE * np.maximum(scale, 1e-300), axis=1)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], line.astype(np.int8), [0]])))
    return [
        (int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True) if b - a >= min_len
    ]


def dropout_bridge(run: Run) -> DropoutBridge | None:
    """Where ``run``'s DAQ stream dropped out, when its error flags say it did and its data
    shows where; None otherwise.

    Ingest bridges a dropout of the DAQ stream by a straight line and flags it
    (``dropout`` on ``/daq/...``); the bridge is a gap, not a reading. It is located where
    every deflection and pressure channel lies on one line at once (noise and quantisation
    never do for more than a sample or two), and widened on each side by what the
    resampler's filter mixed into the neighbouring samples: the stated missing time less
    the located one per stretch (:data:`DROPOUT_GUARD_S` when the run does not state
    it). None when no stretch is found or the located ones outlast the stated time (then
    the flag is not a bridged gap this function can place).
    """
    flags = [f for f in run.quality if _is_daq_dropout(f)]
    cols = [f"{p}_{c}" for p in ("defl", "pressure") for c in CORNERS]
    cols = [c for c in cols if c in run.data.columns]
    if not flags or not cols:
        return None
    x = run.data[cols].to_numpy(dtype=np.float64)
    if not np.all(np.isfinite(x)) or x.shape[0] < 3:
        return None
    fs = float(run.fs_hz)
    cores = _line_cores(x, max(3, int(np.ceil(0.02 * fs))))
    if not cores:
        return None
    located_s = sum(b - a for a, b in cores) / fs
    timing = run.meta.extra.get("timing", {})
    stated = [
        timing.get(f.channel, {}).get("gap_total_s") if isinstance(timing, Mapping) else None
        for f in flags
    ]
    if all(isinstance(v, int | float) for v in stated) and stated:
        stated_s = float(sum(float(v) for v in stated if v is not None))
        if located_s > stated_s + 2.0 / fs:
            return None
        widen_s = (stated_s - located_s) / len(cores)
    else:
        stated_s, widen_s = located_s, DROPOUT_GUARD_S
    pad = int(np.ceil(widen_s * fs - 1e-9))
    missing = np.zeros(x.shape[0], dtype=bool)
    for a, b in cores:
        missing[max(a - pad, 0) : b + pad] = True
    return DropoutBridge(missing, stated_s, float(missing.sum()) / fs)


def choose_observer(run: Run) -> tuple[str, tuple[str, ...], str]:
    """The best observer ``run``'s sensors support: ``(observer, sensor groups, reason)``.

    The nonlinear observer needs the chamber pressures (the strut force it checks its
    Eq. (1) model against) and at least one motion sensor group; without them the linear
    filter on the corner accelerometers and gyros is the better one (its docstring: the
    deflections alone make the linear estimate worse). Missing channels and groups with an
    error flag (:func:`flagged_groups`) are left out, except for a dropout of the DAQ
    stream that :func:`dropout_bridge` locates: the nonlinear observer predicts across its
    samples, marked missing, and the reason says so (``"..., bridging 1.5 s of
    dropout"``). The linear filter cannot skip samples and keeps leaving such groups out.
    """
    bridge = dropout_bridge(run)
    if bridge is not None:
        bad = flagged_groups(run, bridged=True)
        usable = [g for g in _NONLINEAR_GROUPS if _has(run, g) and g not in bad]
        if "pressure" in usable and len(usable) > 1:
            left = sorted(set(_NONLINEAR_GROUPS) - set(usable))
            why = f"without {', '.join(left)} (missing or flagged)" if left else "all strut sensors"
            return "nonlinear", tuple(usable), f"{why}, bridging {bridge.stated_s:.1f} s of dropout"
    bad = flagged_groups(run)
    usable = [g for g in _NONLINEAR_GROUPS if _has(run, g) and g not in bad]
    left = sorted(set(_NONLINEAR_GROUPS) - set(usable))
    why = f"without {', '.join(left)} (missing or flagged)" if left else "all strut sensors"
    if "pressure" in usable and len(usable) > 1:
        return "nonlinear", tuple(usable), why
    linear: tuple[str, ...] = tuple(g for g in ("corner_acc", "gyro") if g in usable)
    if not linear:
        linear = tuple(g for g in ("defl",) if g in usable)
    if not linear:
        raise AnalysisError(
            f"run {run.meta.run_id!r}: no usable observer sensor (corner accelerometers, "
            "gyros, deflections, pressures all missing or flagged); re-ingest or drop the run"
        )
    return "linear", linear, why


def _noise_std(sensor: Any, fs_hz: float) -> float:
    """Per-sample noise [SI] of an analog sensor after its own low-pass: density times the
    square root of the filter's noise bandwidth (pi/2 fc first order, 1.11 fc second)."""
    enbw = (np.pi / 2.0 if sensor.filter_order == 1 else 1.11) * sensor.bandwidth_hz
    return float(sensor.noise_density * np.sqrt(min(enbw, 0.5 * fs_hz)))


def _lag(group: str, bandwidth_hz: float, order: int) -> SensorFilter:
    """A strut sensor's low-pass as the observer carries it: first order as it is; second-order
    Butterworth as the first-order lag of the same low-frequency group delay
    ``sqrt(2) / w_c`` (one state per channel instead of two; phase equal to first order in
    ``f / f_c``: 0.3 deg apart at 15 Hz for the 100 Hz accelerometers, but 2 deg for the
    50 Hz gyros, which keep their second-order filter)."""
    if order == 1:
        return SensorFilter(group, bandwidth_hz, 1)
    return SensorFilter(group, bandwidth_hz / np.sqrt(2.0), 1)


def sensor_models(
    sensors: tuple[str, ...] = _NONLINEAR_GROUPS,
) -> tuple[tuple[SensorFilter, ...], tuple[SensorBias, ...]]:
    """The Table 5 sensors' low-pass filters and per-run offsets as the nonlinear observer
    carries them on a recorded run, for the groups in ``sensors``."""
    from fieldkit.sensors.imu import N100_MINI
    from fieldkit.sensors.sensorset import (
        DISPLACEMENT_SENSOR,
        PRESSURE_SENSOR,
        STRUT_ACCELEROMETER,
    )

    acc, disp = STRUT_ACCELEROMETER, DISPLACEMENT_SENSOR
    filters = {
        "corner_acc": _lag("corner_acc", acc.bandwidth_hz or 1e4, acc.filter_order),
        "defl": _lag("defl", disp.bandwidth_hz or 1e4, disp.filter_order),
        "gyro": SensorFilter("gyro", N100_MINI.bandwidth_hz, 2),  # 50 Hz: kept exact
    }
    biases = {
        "defl": SensorBias("defl", disp.bias_sigma),
        "pressure": SensorBias("pressure", PRESSURE_SENSOR.bias_sigma),
    }
    return (
        tuple(f for g, f in filters.items() if g in sensors),
        tuple(b for g, b in biases.items() if g in sensors),
    )


def recorded_tuning(
    run: Run, plant: PlantParams, sensors: tuple[str, ...] = _NONLINEAR_GROUPS
) -> NonlinearTuning:
    """:class:`NonlinearTuning` of a recorded run: the Table 5 sensors' noise (density over
    their bandwidth), their low-pass filters as model states, their per-run offsets of the
    deflection and pressure sensors as states, the run's mean speed, the valve when the run
    holds valve commands. Derivation: ``docs/control.md`` ("The nonlinear observer")."""
    from fieldkit.sensors.imu import N100_MINI
    from fieldkit.sensors.sensorset import (
        DISPLACEMENT_SENSOR,
        PRESSURE_SENSOR,
        STRUT_ACCELEROMETER,
    )

    fs = float(run.fs_hz)
    base = default_tuning(run, plant)
    gyro_std = float(N100_MINI.gyro.noise_density * np.sqrt(1.11 * N100_MINI.bandwidth_hz))
    kal = replace(
        base,
        acc_noise_mps2=_noise_std(STRUT_ACCELEROMETER, fs),
        defl_noise_m=_noise_std(DISPLACEMENT_SENSOR, fs),
        gyro_noise_radps=max(gyro_std, float(N100_MINI.gyro.full_scale) / 2**N100_MINI.gyro.bits),
    )
    filters, biases = sensor_models(sensors)
    valve = any(
        f"valve_cmd_{c}" in run.data.columns
        and bool(np.nanmax(np.abs(run.data[f"valve_cmd_{c}"].to_numpy(float))) > 0.0)
        for c in CORNERS
    )
    return NonlinearTuning(
        kalman=kal,
        sensors=sensors,
        pressure_noise_pa=max(_noise_std(PRESSURE_SENSOR, fs), 1e3),
        valve=valve,
        filters=filters,
        biases=biases,
        start="rest",
        p0_scale=RECORDED_P0_SCALE,
    )


def heave_channel(
    result: ObserverResult,
    acc_mps2: np.ndarray,
    fs_hz: float,
    levers_m: Sequence[tuple[float, float]] | None = None,
) -> tuple[ObserverResult, list[str]]:
    """Offline fusion of the integrated corner accelerometers into the sprung velocities.

    ``v = v_f + L(v_i - v_f) - (c_0 + c_1 t)``: below :data:`HEAVE_CROSSOVER_HZ` (``L``, a
    zero-phase 2nd-order low-pass) the integrated accelerometer ``v_i`` replaces the
    filter's ``v_f``; above it the filter keeps the sensor's lag and the wheel hop. The
    integration constant ``c_0`` and the residual accelerometer offset ``c_1`` [m/s^2] are
    the least-squares line through ``v_i - v_f`` after :data:`HEAVE_SETTLE_S` (the filter's
    start transient). Why: the filter's low-frequency heave (0.03-0.5 Hz) rests on the
    road model, which the accelerometers resolve to mm/s. The unsprung velocity of the
    corner takes the same correction: it is the sprung velocity less the deflection rate,
    which the displacement sensor measures at these frequencies (the estimate of the
    deflection rate is kept). With the corners' lever arms ``levers_m`` (pitch, roll
    [m], FL..RR) and all four corners fused, the body's heave rate takes the heave part of
    the four corrections (least squares on ``heave + p pitch + r roll``; the gyros keep
    the pitch and roll rates). Non-causal, hence offline only.
    ``acc_mps2`` (N, 4) are the corner accelerometers with their run mean removed
    [m/s^2]. Where a reading is not finite (a dropout) the filter's estimate stays; the
    fusion runs over each finite stretch on its own (its own integration constant and
    line), where that stretch is long enough to fit the line (four settle intervals), so
    a gap never carries an integration error into the samples after it. Returns the result
    and the corners corrected (in at least one stretch).
    """
    from scipy.signal import butter, sosfiltfilt

    n = result.estimate.shape[0]
    settle = int(HEAVE_SETTLE_S * fs_hz)
    if n < 4 * settle or fs_hz <= 2.0 * HEAVE_CROSSOVER_HZ:
        return result, []  # too short to fit the line, or sampled too slowly
    sos = butter(2, HEAVE_CROSSOVER_HZ, fs=fs_hz, output="sos")
    t_s = np.arange(n) / fs_hz
    est = result.estimate.copy()
    done: list[str] = []
    deltas = np.zeros((n, 4))
    for i, c in enumerate(CORNERS):
        col = OUTPUT_NAMES.index(f"vs_{c}")
        col_u = OUTPUT_NAMES.index(f"vu_{c}")
        finite = np.isfinite(acc_mps2[:, i]).astype(np.int8)
        edges = np.flatnonzero(np.diff(np.concatenate([[0], finite, [0]])))
        fused = False
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            if b - a < 4 * settle:
                continue  # too short a stretch to fit its line: the filter's estimate stays
            acc = acc_mps2[a:b, i]
            v_f = est[a:b, col]
            tt = t_s[a:b]
            diff = np.cumsum(acc) / fs_hz - v_f
            c1, c0 = np.polyfit(tt[settle:], diff[settle:], 1)
            delta = sosfiltfilt(sos, diff) - (c0 + c1 * tt)
            est[a:b, col] = v_f + delta
            est[a:b, col_u] += delta  # vu = vs - deflection rate, the rate kept
            deltas[a:b, i] = delta
            fused = True
        if fused:
            done.append(c)
    if levers_m is not None and len(done) == len(CORNERS):
        geo = np.column_stack([np.ones(4), np.asarray(levers_m, dtype=np.float64)])
        heave = np.linalg.lstsq(geo, deltas.T, rcond=None)[0][0]
        est[:, OUTPUT_NAMES.index("heave_rate")] += heave
    return replace(result, estimate=est), done


def observe_run_nonlinear(
    run: Run,
    plant: PlantParams,
    tuning: NonlinearTuning | None = None,
    *,
    truth: pd.DataFrame | str | Path | None = None,
    gaps: str = "error",
    heave: bool = True,
    missing: np.ndarray | None = None,
) -> ObserverResult:
    """The nonlinear observer over a recorded run (:func:`recorded_tuning` by default).

    The accelerometer and gyro channels enter with their run mean removed (their per-run
    offsets: a body that stays on the road has zero mean vertical acceleration and rates
    over a run); the valve spool is the logged valve voltage over its full scale (the
    campaign logs the valve's opening). With ``heave`` and the corner accelerometers, the
    sprung velocities go through :func:`heave_channel`. ``missing`` (N,) marks the samples
    at which the DAQ's strut sensors (:data:`DAQ_GROUPS`) did not measure (a dropout,
    :func:`dropout_bridge`): they reach the filter as missing readings, which it predicts
    across, and stay out of the run means. ``meta`` states the sensors and the choice.
    """
    from fieldkit.plant.actuator import AP_UMAX, pack_actuator

    tun = tuning if tuning is not None else recorded_tuning(run, plant)
    t = run.data["t"].to_numpy(dtype=np.float64)
    groups = tuple(g for g in tun.sensors if g != "pressure")
    y = measurement_matrix(run, groups, gaps=gaps)
    gap = None if missing is None else np.asarray(missing, dtype=bool)
    if gap is not None:
        if gap.shape != t.shape:
            raise AnalysisError(
                f"run {run.meta.run_id!r}: missing-sample mask has shape {gap.shape}, "
                f"expected ({t.size},), one flag per sample"
            )
        for group in DAQ_GROUPS:
            if group in groups:
                for idx, _ in SENSOR_CHANNELS[group]:
                    y[gap, idx] = np.nan
    for group in ("corner_acc", "gyro", "body_acc", "angular_acc"):
        if group in groups:
            for idx, _ in SENSOR_CHANNELS[group]:
                col = y[:, idx]
                y[:, idx] -= float(np.mean(col) if gap is None else np.nanmean(col))
    if "pressure" in tun.sensors:
        from fieldkit.sensors.sensorset import PRESSURE_SENSOR

        lo, hi = PRESSURE_SENSOR.range_lo, PRESSURE_SENSOR.range_hi
        edge = 1e-4 * (hi - lo)
        for i, c in enumerate(CORNERS):
            p = channel_array(run, f"pressure_{c}", gaps=gaps).copy()
            # a reading at the end of the range is clipped: missing there, not wrong
            p[(p >= hi - edge) | (p <= lo + edge)] = np.nan
            if gap is not None:
                p[gap] = np.nan
            y[:, sig.Y_PRESSURE + i] = p
    spool = np.zeros((t.size, 4))
    logged = str(run.meta.extra.get(VALVE_LOG_KEY, "spool"))
    if tun.valve:
        umax = float(pack_actuator(plant.actuator, plant.hps)[AP_UMAX])
        for i, c in enumerate(CORNERS):
            if f"valve_cmd_{c}" in run.data.columns:
                spool[:, i] = np.clip(channel_array(run, f"valve_cmd_{c}", gaps=gaps) / umax, -1, 1)
        if logged == "command":
            # the vehicle computer's command: through the spool's lag (held across gaps)
            held = pd.DataFrame(spool).ffill().fillna(0.0).to_numpy()
            spool = spool_from_command(held * umax, plant, 1.0 / float(run.fs_hz))
    true = truth_outputs(truth, t, plant) if truth is not None else None
    res = NonlinearObserver(plant, tun, 1.0 / run.fs_hz).run(
        y, None, spool, truth=true, t0_s=float(t[0])
    )
    fused: list[str] = []
    if heave and "corner_acc" in groups:
        acc = y[:, sig.Y_CORNER_ACC : sig.Y_CORNER_ACC + 4]
        res, fused = heave_channel(res, acc, float(run.fs_hz), plant.sprayer.corner_lever_m)
    meta: dict[str, Any] = {
        **res.meta,
        "run_id": run.meta.run_id,
        "controller": run.meta.controller,
        "plant": plant.name,
        "heave_channel": fused,
        "missing_s": 0.0 if gap is None else float(gap.sum()) / float(run.fs_hz),
        "force_input": "valve oil states (spool from the logged valve "
        + ("command through the spool's lag)" if logged == "command" else "opening)")
        if tun.valve
        else "none (passive)",
        "channels": [name for g in groups for _, name in SENSOR_CHANNELS[g]]
        + ([f"pressure_{c}" for c in CORNERS] if "pressure" in tun.sensors else []),
    }
    return replace(res, meta=meta)


def observe_run(
    run: Run,
    plant: PlantParams,
    tuning: KalmanTuning | None = None,
    *,
    truth: pd.DataFrame | str | Path | None = None,
    filter: str = "steady-state",
    force: np.ndarray | float | str | None = None,
    gaps: str = "error",
    observer: str = "linear",
) -> ObserverResult:
    """Run the Kalman observer over a recorded run.

    Parameters
    ----------
    run
        The run (any rate; the observer is designed at ``run.fs_hz``).
    plant
        Plant parameters the observer's linear model comes from.
    tuning
        Noise model and sensor groups; default :func:`default_tuning` (design speed = the
        run's mean speed, corner accelerometers + gyro).
    truth
        Optional truth table (or its Parquet path) of a synthetic run: the result then
        holds the true outputs and Er (Eq. 9) can be computed.
    filter
        ``"steady-state"`` (default, compiled, the in-loop filter) or ``"filterpy"``
        (time-varying); see ``docs/checks.md``.
    force
        Known active force [N]: an (N, 4) array, a scalar for all samples, ``"estimate"``
        (:func:`active_force_estimate`, zero when the run cannot give it), or None (zero:
        left to the force noise; see ``docs/checks.md``).
    gaps
        ``"error"`` or ``"interpolate"`` (bridge NaN dropouts; their count goes into
        ``meta["bridged_samples"]``).
    observer
        ``"linear"`` (this function's filter), ``"nonlinear"``
        (:func:`observe_run_nonlinear` with :func:`recorded_tuning`; ``tuning``, ``filter``
        and ``force`` do not apply) or ``"auto"`` (:func:`choose_observer`); the choice and
        its reason go into ``meta["observer"]``. The nonlinear observer predicts across a
        DAQ dropout that :func:`dropout_bridge` locates (its samples marked missing).

    Returns
    -------
    ObserverResult
        Estimates in the order of ``OUTPUT_NAMES``; ``meta`` adds the run id, the force
        source and the channels used.

    Raises
    ------
    AnalysisError
        A channel the sensor groups need is missing (named), NaN gaps with
        ``gaps="error"``, a force array of the wrong shape, or a truth table that does not
        fit the run.
    ParameterError
        Unknown filter or gap policy.
    """
    if observer not in OBSERVERS:
        raise ParameterError(
            f"observe_run: unknown observer {observer!r}; valid: {', '.join(OBSERVERS)}"
        )
    if observer != "linear":
        kind, groups, why = choose_observer(run)
        if observer == "nonlinear" or kind == "nonlinear":
            bridge = dropout_bridge(run)
            if kind != "nonlinear":  # asked for: every usable group, pressures or not
                bad = flagged_groups(run, bridged=bridge is not None)
                groups = tuple(g for g in _NONLINEAR_GROUPS if _has(run, g) and g not in bad)
                if bridge is not None:
                    why = f"{why}; bridging {bridge.stated_s:.1f} s of dropout"
            res = observe_run_nonlinear(
                run,
                plant,
                recorded_tuning(run, plant, groups),
                truth=truth,
                gaps=gaps,
                missing=None if bridge is None else bridge.missing,
            )
            return replace(res, meta={**res.meta, "observer": f"nonlinear ({why})"})
        tuning = replace(tuning or default_tuning(run, plant), sensors=groups)
        res = observe_run(run, plant, tuning, truth=truth, filter=filter, force=force, gaps=gaps)
        return replace(res, meta={**res.meta, "observer": f"linear ({why})"})
    if filter not in FILTERS:
        raise ParameterError(f"observe_run: unknown filter {filter!r}; valid: {', '.join(FILTERS)}")
    if gaps not in ("error", "interpolate"):
        raise ParameterError(f"observe_run: gaps = {gaps!r}; use 'error' or 'interpolate'")
    tun = tuning if tuning is not None else default_tuning(run, plant)
    t = run.data["t"].to_numpy(dtype=np.float64)
    y = measurement_matrix(run, tun.sensors, gaps=gaps)
    n = t.size
    if force is None:
        u, source = np.zeros((n, 4)), "zero (in the force noise)"
    elif isinstance(force, str):
        if force != "estimate":
            raise ParameterError(
                f"observe_run: force = {force!r}; use 'estimate', None, a number or an array"
            )
        est = active_force_estimate(run, plant, gaps=gaps)
        source = "pressure minus Eq. (1) strut" if est is not None else "zero (no estimate)"
        u = np.zeros((n, 4)) if est is None else est
    else:
        u = np.broadcast_to(np.asarray(force, dtype=np.float64), (n, 4)).copy()
        source = "given"
    if u.shape != (n, 4):
        raise AnalysisError(
            f"run {run.meta.run_id!r}: force has shape {u.shape}, expected ({n}, 4) [N]"
        )
    true = truth_outputs(truth, t, plant) if truth is not None else None
    bridged = 0
    if gaps == "interpolate":
        used = [name for g in tun.sensors for _, name in SENSOR_CHANNELS[g]]
        bridged = int(sum((~np.isfinite(run.data[c].to_numpy(float))).sum() for c in used))
    obs = KalmanObserver(plant_model(plant, tun), tun, 1.0 / run.fs_hz)
    res = obs.run(y, u, truth=true, steady_state=filter == "steady-state", t0_s=float(t[0]))
    meta: dict[str, Any] = {
        **res.meta,
        "run_id": run.meta.run_id,
        "controller": run.meta.controller,
        "plant": plant.name,
        "force_input": source,
        "channels": [name for g in tun.sensors for _, name in SENSOR_CHANNELS[g]],
        "bridged_samples": bridged,
        "observer": meta_observer(tun),
    }
    return replace(res, meta=meta)


def meta_observer(tuning: KalmanTuning) -> str:
    """How the linear observer of ``tuning`` is stated in a table."""
    return f"linear ({'+'.join(tuning.sensors)})"


def er_summary(result: ObserverResult, skip_s: float = 1.0) -> pd.DataFrame:
    """Er (Eq. 9) [%] of sprung and unsprung velocity per corner and their mean.

    Parameters
    ----------
    result
        An observer result with true values (:func:`observe_run` with ``truth``).
    skip_s
        Start-up time left out [s] (from the result's first sample).

    Returns
    -------
    pandas.DataFrame
        Index ``fl, fr, rl, rr, mean``; columns ``sprung_er_pct``, ``unsprung_er_pct``.

    Raises
    ------
    AnalysisError
        The result has no true values (field data).
    """
    t0 = float(result.t_s[0]) + skip_s
    rows = {
        c: {
            "sprung_er_pct": result.er(f"vs_{c}", t0),
            "unsprung_er_pct": result.er(f"vu_{c}", t0),
        }
        for c in CORNERS
    }
    frame = pd.DataFrame.from_dict(rows, orient="index")
    frame.loc["mean"] = frame.mean()
    frame.attrs["skip_s"] = skip_s
    return frame
