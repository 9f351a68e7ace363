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

from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from fieldkit.control.observer import KalmanObserver, KalmanTuning, plant_model
from fieldkit.control.observer_result import OUTPUT_NAMES, ObserverResult
from fieldkit.core import signals as sig
from fieldkit.core.errors import AnalysisError, ParameterError
from fieldkit.core.run import Run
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
"""Filter kinds of :func:`observe_run`."""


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


def observe_run(
    run: Run,
    plant: PlantParams,
    tuning: KalmanTuning | None = None,
    *,
    truth: pd.DataFrame | str | Path | None = None,
    filter: str = "steady-state",
    force: np.ndarray | float | str | None = None,
    gaps: str = "error",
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
    }
    return replace(res, meta=meta)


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
