"""The synthetic field campaign: every run simulated, recorded and written as a field file.

:func:`~fieldkit.campaign.simulate.simulate_campaign` follows a
:class:`~fieldkit.campaign.plan.CampaignPlan`: each run (:mod:`fieldkit.campaign.runs`) is
simulated over the field section, its true signals go through the sensor models
(:mod:`fieldkit.sensors`, :mod:`fieldkit.campaign.daq`), the other logged streams and the
planned faults are added, and it is written as ``<controller>-<index:02d>.mcap``, beside
``campaign.toml``, ``manifest.json`` (the truth for tests) and ``truth/*.parquet`` (the
true signals). Runs are tasks on a :mod:`fieldkit.core.executor` executor. All or nothing
(a hidden sibling directory takes the place of ``out_dir`` once complete); same plan and
seed, same bytes. The files and why they are reproducible: ``docs/campaign.md``.
"""

from __future__ import annotations

import contextlib
import errno
import json
import math
import os
import re
import secrets
import shutil
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from fieldkit._version import __version__
from fieldkit.campaign.daq import sensor_streams
from fieldkit.campaign.faults import drop_blocks, truncate_mid_chunk
from fieldkit.campaign.plan import CampaignPlan, default_plan, load_plan, write_plan
from fieldkit.campaign.runs import RunSpec, SimulatedRun, plan_runs, simulate_run
from fieldkit.campaign.thermal import temperature_curve
from fieldkit.core.atomic import NEW_FILE_MODE, atomic_write_bytes
from fieldkit.core.errors import FieldkitError, ParameterError, RecordingError
from fieldkit.core.paper import TABLE6
from fieldkit.core.run import SEAT_POSITION_KEY, SEAT_POSITION_SOURCE_KEY, VALVE_LOG_KEY
from fieldkit.core.signals import BODY_SIGNALS, CORNERS, D_ALPHA1, D_ALPHA2, D_BETA, D_MODE
from fieldkit.plant.field import EFFECTS
from fieldkit.recording import schemas
from fieldkit.recording.model import MessageStream, Recording
from fieldkit.sensors import SensorTruth, sensor_set
from fieldkit.sim.result import SimulationResult

MANIFEST = "manifest.json"
PLAN_FILE = "campaign.toml"
TRUTH_DIR = "truth"
FIELD_VEHICLE_FILE = "field_vehicle.json"
"""The field vehicle's effects, under :data:`TRUTH_DIR` (the truth the gap analysis is
checked against)."""
DEFAULT_WORKERS = 2
"""Processes a campaign is simulated with when none are asked for (at most one per core)."""
EARTH_RADIUS_M = 6_371_000.0
"""Mean Earth radius [m] for the local flat-earth GNSS positions."""
SPEED_NOISE_MPS = 0.02
"""Standard deviation of the logged ground speed's noise [m/s] (assumed radar sensor)."""
GNSS_NOISE_M = 0.02
"""Standard deviation of the logged GNSS position's noise [m] (assumed RTK fix)."""
OIL_SENSOR_NOISE_K = 0.05
"""Standard deviation of the oil temperature sensor's noise [K] (assumed)."""
LOG_LATENCY_NS = 500_000
"""Delay from a slow stream's stamp to its log time [ns]."""
SUFFIX = {"mcap": ".mcap", "rosbag2": "", "rosbag1": ".bag", "csv": ".csv"}
_OUTPUT_RE = re.compile(
    r"^(campaign\.toml|manifest\.json|\.fktmp-.+-manifest\.json|truth"
    r"|.+-\d{2,}(\.mcap|\.bag|\.csv|\.csv\.json|\.(daq|imu|can)\.\w+|\.run\.toml)?"
    r"|can\.toml|sprayer\.dbc)$"
)
"""Names of what a campaign writes into its directory (plan, manifest, truth, runs)."""


# --- one run -----------------------------------------------------------------------------
def truth_columns(result: SimulationResult, idx: np.ndarray) -> dict[str, np.ndarray]:
    """The true body and corner signals of ``result`` at the sample indices ``idx``, float64:
    ``body_acc`` [m/s^2], ``pitch_acc``, ``roll_acc`` [rad/s^2], ``z_b_rate`` [m/s],
    ``pitch_rate``, ``roll_rate`` [rad/s], ``pitch``, ``roll`` [rad], and per corner
    ``zu_rate_*`` [m/s], ``defl_*`` [m], ``defl_rate_*`` [m/s], ``q_*`` [m], ``act_force_*`` [N]."""
    cols: dict[str, np.ndarray] = {}
    for j, name in enumerate(BODY_SIGNALS):
        cols[name] = result.acc[idx, j]
    for j, name in enumerate(("z_b_rate", "pitch_rate", "roll_rate")):
        cols[name] = result.x[idx, 7 + j]
    cols["pitch"] = result.x[idx, 1]
    cols["roll"] = result.x[idx, 2]
    per_corner = {
        "zu_rate": result.x[idx, 10:14],
        "defl": result.deflection_m[idx],
        "defl_rate": result.deflection_rate_mps[idx],
        "q": result.q_m[idx],
        "act_force": result.act_force_n[idx],
    }
    for prefix, arr in per_corner.items():
        for i, c in enumerate(CORNERS):
            cols[f"{prefix}_{c}"] = arr[:, i]
    return cols


def truth_frame(sim: SimulatedRun, every: int = 1) -> pd.DataFrame:
    """The true signals of the logged window, every ``every``-th simulation sample.

    Columns: ``t`` [s] from the start of the logged window (float64), the columns of
    :func:`truth_columns`, ``speed`` [m/s] and ``x_rear`` [m] (float32: the truth files
    stay small).
    """
    r, w = sim.result, sim.window
    idx = np.arange(w.start, w.stop, every)
    cols: dict[str, Any] = {"t": (idx - w.start) / float(r.metadata["fs_hz"])}
    cols.update(truth_columns(r, idx))
    cols["speed"] = sim.speed_mps[idx - w.start]
    cols["x_rear"] = sim.x_rear_m[idx - w.start]
    frame = pd.DataFrame(cols)
    for name in frame.columns[1:]:
        frame[name] = frame[name].astype(np.float32)
    return frame


def _sensor_truth(sim: SimulatedRun, speed: np.ndarray, heading_rad: float) -> SensorTruth:
    r, w = sim.result, sim.window
    fs = float(r.metadata["fs_hz"])
    acc = r.acc[w]
    lev = r.corner_lever_m
    corner_acc = acc[:, [0]] + acc[:, [1]] * lev[:, 0] + acc[:, [2]] * lev[:, 1]
    area = sim.plant.hps.area_rodless_m2
    pressure = (r.static_strut_load_n + r.strut_force_dyn_n[w] + r.act_force_n[w]) / area
    return SensorTruth(
        fs_hz=fs,
        body_acc=np.ascontiguousarray(acc[:, 0]),
        pitch=np.ascontiguousarray(r.x[w, 1]),
        roll=np.ascontiguousarray(r.x[w, 2]),
        pitch_rate=np.ascontiguousarray(r.x[w, 8]),
        roll_rate=np.ascontiguousarray(r.x[w, 9]),
        corner_acc=np.ascontiguousarray(corner_acc),
        defl=np.ascontiguousarray(r.deflection_m[w]),
        pressure=np.ascontiguousarray(pressure),
        heading_rad=heading_rad,
        forward_acc=np.gradient(speed) * fs,
    )


def _times(start_ns: int, n: int, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    step = round(1e9 / rate_hz)
    stamp = start_ns + np.arange(n, dtype=np.int64) * step
    return stamp + LOG_LATENCY_NS, stamp


def build_recording(plan: CampaignPlan, sim: SimulatedRun) -> tuple[Recording, dict[str, Any]]:
    """The recording of one simulated run, with its planned dropout applied.

    Returns
    -------
    (Recording, dict)
        The recording and the truth the manifest keeps about it (biases, fault details).
    """
    spec, res, w = sim.spec, sim.result, sim.window
    rec_plan, sec = plan.recording, plan.section
    sset = sensor_set(plan.sprayer.sensors)
    fs = plan.runs.fs_hz
    rng = np.random.default_rng(np.random.SeedSequence([spec.seed, 1]))
    speed = sim.speed_mps
    heading = math.radians(sec.heading_deg)
    readings = sset.simulate(
        _sensor_truth(sim, speed, heading),
        seed=int(rng.integers(0, 2**31 - 1)),
        t0_ns=spec.start_time_ns,
    )
    streams: dict[str, Any] = sensor_streams(readings)
    info: dict[str, Any] = {
        "imu_bias": {k: np.asarray(v).tolist() for k, v in readings.bias.items()}
    }

    # controller output, as the logger samples it
    step = round(fs / rec_plan.command_rate_hz)
    idx = np.arange(w.start, w.stop, step)
    log, stamp = _times(spec.start_time_ns, idx.size, rec_plan.command_rate_hz)
    volts = res.command_voltage_v[idx]  # what the vehicle computer sent the valve drivers
    streams["/control/command"] = MessageStream(
        "/control/command", schemas.VALVE_COMMAND, log, stamp,
        {"lift_v": sset.command_volts(np.clip(volts, 0.0, None)),
         "drop_v": sset.command_volts(np.clip(-volts, 0.0, None))},
        frame_id="base_link", units={"lift_v": "V", "drop_v": "V"},
    )  # fmt: skip
    d = res.diagnostics[idx]
    streams["/control/state"] = MessageStream(
        "/control/state", schemas.CONTROLLER_STATE, log.copy(), stamp.copy(),
        {"alpha1": d[:, D_ALPHA1].astype(np.float32), "alpha2": d[:, D_ALPHA2].astype(np.float32),
         "beta": d[:, D_BETA].astype(np.float32),
         "mode": np.clip(np.rint(d[:, D_MODE]), 0, 255).astype(np.uint8),
         "diagnostics": np.ascontiguousarray(d[:, 4:8], dtype=np.float32)},
        frame_id="base_link",
    )  # fmt: skip

    # ground speed and position
    n_sp = round(plan.runs.duration_s * rec_plan.speed_rate_hz)
    k_sp = np.arange(n_sp) * round(fs / rec_plan.speed_rate_hz)
    log, stamp = _times(spec.start_time_ns, n_sp, rec_plan.speed_rate_hz)
    v_log = speed[k_sp] + rng.normal(0.0, SPEED_NOISE_MPS, n_sp)
    zeros = np.zeros(n_sp)
    streams["/vehicle/speed"] = MessageStream(
        "/vehicle/speed",
        schemas.TWIST_STAMPED,
        log,
        stamp,
        {"linear": np.stack([v_log, zeros, zeros], axis=1), "angular": np.zeros((n_sp, 3))},
        frame_id="base_link",
    )
    n_g = round(plan.runs.duration_s * rec_plan.gnss_rate_hz)
    k_g = np.arange(n_g) * round(fs / rec_plan.gnss_rate_hz)
    log, stamp = _times(spec.start_time_ns, n_g, rec_plan.gnss_rate_hz)
    along = sim.x_rear_m[k_g] + sim.plant.sprayer.rear_axle_m  # the centre of mass
    east = along * math.cos(heading) - spec.lateral_offset_m * math.sin(heading)
    north = along * math.sin(heading) + spec.lateral_offset_m * math.cos(heading)
    east = east + rng.normal(0.0, GNSS_NOISE_M, n_g)
    north = north + rng.normal(0.0, GNSS_NOISE_M, n_g)
    lat0 = math.radians(sec.origin_lat_deg)
    streams["/gnss/fix"] = MessageStream(
        "/gnss/fix", schemas.NAV_SAT_FIX, log, stamp,
        {"latitude": sec.origin_lat_deg + np.degrees(north / EARTH_RADIUS_M),
         "longitude": sec.origin_lon_deg + np.degrees(east / (EARTH_RADIUS_M * math.cos(lat0))),
         "altitude": np.full(n_g, 150.0), "status": np.zeros(n_g, np.int8)},
        frame_id="gnss",
    )  # fmt: skip

    # oil temperature, 1 Hz
    n_t = max(1, math.floor(plan.runs.duration_s))
    log, stamp = _times(spec.start_time_ns, n_t, 1.0)
    temp = temperature_curve(
        plan.thermal, spec.oil_start_degc, spec.heat_w, np.arange(n_t, dtype=np.float64)
    )
    streams["/hydraulics/oil_temperature"] = MessageStream(
        "/hydraulics/oil_temperature", schemas.TEMPERATURE, log, stamp,
        {"temperature": temp + rng.normal(0.0, OIL_SENSOR_NOISE_K, n_t),
         "variance": np.full(n_t, OIL_SENSOR_NOISE_K**2)},
        frame_id="tank",
    )  # fmt: skip

    dropout = spec.fault("dropout")
    if dropout is not None:
        a = spec.start_time_ns + round(dropout.start_s * 1e9)
        b = a + round(dropout.duration_s * 1e9)
        streams["/daq/analog"], info["dropout"] = drop_blocks(streams["/daq/analog"], a, b)

    ctrl_meta = res.metadata.get("controller") or {}
    ctrl_name = ctrl_meta.get("name", spec.controller) if isinstance(ctrl_meta, dict) else ""
    meta: dict[str, str | int | float | bool] = {
        "run_id": spec.run_id,
        "campaign": plan.campaign.name,
        "controller": spec.controller,
        "run_index": spec.index,
        "target_speed_mps": plan.target_speed_mps,
        "start_time_ns": spec.start_time_ns,
        "oil_temperature_start_degc": round(float(temp[0]), 3),
        "operator_notes": plan.campaign.operator_notes,
        "firmware_version": plan.sprayer.firmware_version,
        "controller_version": f"{ctrl_name or spec.controller} (fieldkit {__version__})",
        "sprayer": plan.sprayer.preset,
        "actuator": plan.sprayer.actuator,
        "section": sim.result.metadata.get("road", ""),
        "seed": spec.seed,
        "synthetic": True,
        "fieldkit_version": __version__,
        "displacement_static_m": sset.displacement_static_m,
        VALVE_LOG_KEY: "command",
    }
    if plan.seat.position_m is not None:  # the plan's [seat]; ingest parses it into extra
        meta[SEAT_POSITION_KEY] = json.dumps(list(plan.seat.position_m))
        meta[SEAT_POSITION_SOURCE_KEY] = f"campaign plan {Path(plan.source).name} [seat]"
    return Recording(meta, sset.calibration(), streams), info


def _write(rec: Recording, path: Path, plan: CampaignPlan) -> None:
    from fieldkit.recording import write_recording

    fmt = plan.recording.format
    options: dict[str, Any] = {"compression": plan.recording.compression} if fmt == "mcap" else {}
    write_recording(rec, path, format=fmt, **options)


def _round(value: float, digits: int = 9) -> float:
    return float(f"{value:.{digits}g}")


def run_one(
    plan: CampaignPlan,
    spec: RunSpec,
    out_dir: str | Path,
    *,
    write: Callable[[Recording, CampaignPlan, RunSpec, Path], tuple[Path, Path, dict[str, Any]]]
    | None = None,
) -> dict[str, Any]:
    """Simulate, record and write one run; returns its manifest entry.

    ``write`` replaces the one-file writer (:func:`fieldkit.campaign.split.write_split`):
    it returns the run's entry file, the MCAP file a planned truncation cuts and entries
    added to the manifest's.

    Raises
    ------
    FieldkitError
        From the simulation, the sensors or the writer; the message is prefixed with the run.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    try:
        sim = simulate_run(plan, spec)
        rec, info = build_recording(plan, sim)
        added: dict[str, Any] = {}
        if write is None:
            path = cut_path = out / f"{spec.stem}{SUFFIX[plan.recording.format]}"
            _write(rec, path, plan)
        else:
            path, cut_path, added = write(rec, plan, spec, out)
        faults: list[dict[str, Any]] = []
        for f in spec.faults:
            entry: dict[str, Any] = {"kind": f.kind}
            if f.kind == "dropout":
                entry |= {"start_s": f.start_s, "duration_s": f.duration_s, **info["dropout"]}
            elif f.kind == "wrong_speed":
                entry |= {"speed_kmh": f.speed_kmh}
            else:
                if plan.recording.format != "mcap":
                    raise RecordingError(f"{path}: truncation is only planned for MCAP files")
                at = spec.start_time_ns + round(f.at_fraction * plan.runs.duration_s * 1e9)
                entry |= {
                    "at_fraction": f.at_fraction,
                    "at_log_time_ns": at,
                    **truncate_mid_chunk(cut_path, at),
                }
            faults.append(entry)
        truth_dir = out / TRUTH_DIR
        truth_dir.mkdir(parents=True, exist_ok=True)
        every = round(plan.runs.fs_hz / plan.recording.truth_rate_hz)
        from fieldkit.sim.scenario import write_parquet_atomic

        write_parquet_atomic(truth_frame(sim, every), truth_dir / f"{spec.stem}.parquet")
    except FieldkitError as err:
        raise type(err)(f"campaign run {spec.run_id}: {err}") from err
    rms = sim.rms()
    v = sim.speed_mps
    hps = sim.plant.hps
    return {
        "run_id": spec.run_id,
        "controller": spec.controller,
        "run_index": spec.index,
        "sequence": spec.sequence,
        "file": path.name,
        "truth_file": f"{TRUTH_DIR}/{spec.stem}.parquet",
        "seed": spec.seed,
        "start_time_ns": spec.start_time_ns,
        "speed_mean_mps": _round(float(v.mean())),
        "speed_min_mps": _round(float(v.min())),
        "speed_max_mps": _round(float(v.max())),
        "speed_planned_mean_mps": _round(spec.speed_mean_mps),
        "start_offset_m": _round(spec.start_offset_m),
        "start_position_m": _round(sim.start_position_m),
        "lateral_offset_m": _round(spec.lateral_offset_m),
        "oil_start_degc": _round(spec.oil_start_degc),
        "oil_end_degc": _round(spec.oil_end_degc),
        "oil_mean_degc": _round(spec.oil_mean_degc),
        "gas_pressure_pa": _round(hps.gas_pressure_pa),
        "payload_kg": _round(sim.plant.field_effects.payload_kg),
        "oil_density_kgpm3": _round(hps.oil_density_kgpm3),
        "rms_body_acc_mps2": _round(rms[0]),
        "rms_pitch_acc_radps2": _round(rms[1]),
        "rms_roll_acc_radps2": _round(rms[2]),
        "faults": faults,
        "imu_bias": info["imu_bias"],
        **added,
    }


def resolve_plan(plan: CampaignPlan | str | Path | None) -> CampaignPlan:
    """The plan itself, the plan of a ``campaign.toml`` path, or the default plan (None)."""
    if plan is None:
        return default_plan()
    if isinstance(plan, CampaignPlan):
        return plan
    return load_plan(plan)


@contextlib.contextmanager
def staged_campaign(out: Path) -> Iterator[Path]:
    """A fresh hidden sibling of ``out`` to write a campaign into; it becomes ``out`` when
    the block completes and is removed when the block fails."""
    if out.exists() and not out.is_dir():
        raise ParameterError(
            f"campaign directory {out} exists and is not a directory; give a new or an "
            "existing campaign directory"
        )
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        stage = out.parent / f".{out.name}.fktmp-{secrets.token_hex(4)}"
        stage.mkdir()
    except OSError as err:
        raise ParameterError(
            f"cannot create the campaign directory {out}: {err.strerror or err}; check that "
            f"{out.parent} is a writable folder"
        ) from err
    existed = out.exists()
    try:
        yield stage
    except FieldkitError as err:
        shutil.rmtree(stage, ignore_errors=True)
        left = f"{out} is as it was" if existed else f"{out} was not created"
        raise type(err)(f"{err} (nothing was written: {left})") from err
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    _publish(stage, out)


def _publish(stage: Path, out: Path) -> None:
    """Put the complete campaign ``stage`` in the place of ``out``.

    A missing or empty ``out`` is replaced by one rename. An existing campaign is swapped
    out whole; entries of it that no campaign writes (a README, a store) move into the new
    one, so nothing but the old campaign's own files is removed.
    """
    try:
        os.rename(stage, out)  # atomic; replaces an empty directory too
        return
    except OSError as err:
        if err.errno not in (errno.ENOTEMPTY, errno.EEXIST):
            raise RecordingError(
                f"cannot move the finished campaign {stage} to {out}: {err.strerror or err}; "
                f"the campaign is complete in {stage}"
            ) from err
    old = out.parent / f".{out.name}.fkold-{secrets.token_hex(4)}"
    try:
        os.rename(out, old)
        os.rename(stage, out)
        for entry in old.iterdir():
            if not _OUTPUT_RE.match(entry.name):
                os.rename(entry, out / entry.name)
    except OSError as err:
        raise RecordingError(
            f"cannot replace the campaign in {out} by the finished one in {stage}: "
            f"{err.strerror or err}; the previous campaign is in {old}"
        ) from err
    shutil.rmtree(old, ignore_errors=True)


def prepare_campaign(
    plan: CampaignPlan | str | Path | None,
    out_dir: str | Path,
    seed: int | None = None,
    runs: int | None = None,
) -> tuple[CampaignPlan, list[RunSpec]]:
    """The plan as it will be simulated (seed and run count applied), written to
    ``out_dir/campaign.toml``, and its runs in trial order. Shared by
    :func:`fieldkit.campaign.simulate.simulate_on` (the stage :func:`simulate_campaign` runs) and
    the fleets, so both write the same bytes."""
    p = resolve_plan(plan)
    if seed is not None:
        if seed < 0:
            raise ParameterError(f"simulate_campaign: seed = {seed} must be >= 0")
        p = p.with_seed(int(seed))
    if runs is not None:
        p = p.with_runs(int(runs))
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_plan(p, out / PLAN_FILE, header=(
        f"Campaign plan as simulated by fieldkit {__version__} (seed {p.campaign.seed}).\n"
        f"Source plan: {Path(p.source).name}"
    ))  # fmt: skip
    return p, plan_runs(p)


def write_manifest(
    plan: CampaignPlan, out_dir: str | Path, entries: Sequence[dict[str, Any]], seconds: float
) -> CampaignSummary:
    """Write ``out_dir/manifest.json`` from the runs' entries (sorted into trial order)
    atomically; the campaign's summary."""
    out = Path(out_dir)
    ordered = sorted(entries, key=lambda e: int(e["sequence"]))
    manifest = {
        "campaign": plan.campaign.name,
        "seed": plan.campaign.seed,
        "fieldkit_version": __version__,
        "order": plan.campaign.order,
        "plan_file": PLAN_FILE,
        "section": _section_text(plan),
        "actuator": plan.sprayer.actuator,
        "target_speed_mps": plan.target_speed_mps,
        "speed_band_fraction": plan.speed.band_fraction,
        "runs": ordered,
    }
    text = json.dumps(manifest, indent=1, sort_keys=True) + "\n"
    atomic_write_bytes(out / MANIFEST, text.encode("utf-8"), durable=False, mode=NEW_FILE_MODE)
    write_field_vehicle(plan, out / TRUTH_DIR / FIELD_VEHICLE_FILE, ordered)
    return CampaignSummary(out, plan, tuple(ordered), seconds)


def field_vehicle_truth(
    plan: CampaignPlan, entries: Sequence[dict[str, Any]] = ()
) -> dict[str, Any]:
    """The campaign's field vehicle as ``truth/field_vehicle.json`` states it: per effect
    of :data:`fieldkit.plant.field.EFFECTS` its value (0 when switched off; the payload's
    mean over the runs in ``entries`` when they carry one), unit, physical range, source
    and whether it is on; the run-to-run spread of the payload [kg] and the pump's layout."""
    fv = plan.field_vehicle
    effects: dict[str, Any] = {}
    for e in EFFECTS:
        value = fv.value(e.name)
        if e.name == "payload":
            per_run = [float(x["payload_kg"]) for x in entries if "payload_kg" in x]
            if per_run and e.name in fv.on:
                value = float(np.mean(per_run))
        effects[e.name] = {
            "value": _round(value),
            "unit": e.unit,
            "range": list(e.range),
            "source": e.source,
            "on": e.name in fv.on,
        }
    return {
        "effects": effects,
        "payload_sd_kg": fv.payload_sd_kg if "payload" in fv.on else 0.0,
        "pump_layout": fv.pump_layout,
    }


def write_field_vehicle(
    plan: CampaignPlan, path: Path, entries: Sequence[dict[str, Any]] = ()
) -> None:
    """Write :func:`field_vehicle_truth` to ``path`` atomically."""
    path.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(field_vehicle_truth(plan, entries), indent=1, sort_keys=True) + "\n"
    atomic_write_bytes(path, text.encode("utf-8"), durable=False, mode=NEW_FILE_MODE)


def _section_text(plan: CampaignPlan) -> str:
    from fieldkit.campaign.runs import field_section

    return field_section(plan).description


# --- the result --------------------------------------------------------------------------
@dataclass(frozen=True)
class CampaignSummary:
    """What :func:`simulate_campaign` made: the plan, the directory and the manifest rows."""

    out_dir: Path
    """The campaign directory."""
    plan: CampaignPlan
    """The plan as simulated."""
    runs: tuple[dict[str, Any], ...]
    """Manifest entries in trial order (see ``manifest.json``)."""
    wall_time_s: float = float("nan")
    """Time the simulation took [s] (not in the manifest, which must be reproducible)."""

    @classmethod
    def from_dir(cls, out_dir: str | Path) -> CampaignSummary:
        """Read a campaign directory's ``campaign.toml`` and ``manifest.json``.

        Raises
        ------
        ParameterError
            The directory holds no campaign (names the missing file).
        """
        out = Path(out_dir)
        path = out / MANIFEST
        if not path.exists():
            raise ParameterError(f"{path}: no manifest; is {out} a campaign directory?")
        data = json.loads(path.read_text(encoding="utf-8"))
        return cls(out, load_plan(out / PLAN_FILE), tuple(data["runs"]))

    def to_pandas(self) -> pd.DataFrame:
        """One row per run: id, controller, index, speed [m/s], offsets [m], oil [degC],
        true RMS body [m/s^2], pitch and roll [rad/s^2], faults."""
        rows = [
            {
                "run_id": e["run_id"], "controller": e["controller"], "run_index": e["run_index"],
                "file": e["file"], "speed_mean_mps": e["speed_mean_mps"],
                "start_offset_m": e["start_offset_m"], "lateral_offset_m": e["lateral_offset_m"],
                "oil_mean_degc": e["oil_mean_degc"], "rms_body_acc_mps2": e["rms_body_acc_mps2"],
                "rms_pitch_acc_radps2": e["rms_pitch_acc_radps2"],
                "rms_roll_acc_radps2": e["rms_roll_acc_radps2"],
                "faults": ",".join(f["kind"] for f in e["faults"]),
            }
            for e in self.runs
        ]  # fmt: skip
        return pd.DataFrame(rows).set_index("run_id")

    def table(self, *, include_faulty: bool = False) -> pd.DataFrame:
        """Mean true RMS per controller, improvement over passive, and Table 6 beside.

        Parameters
        ----------
        include_faulty
            Also average the runs with a planned fault (the wrong-speed run changes RMS).
        """
        frame = self.to_pandas()
        if not include_faulty:
            frame = frame[frame["faults"] == ""]
        cols = ["rms_body_acc_mps2", "rms_pitch_acc_radps2", "rms_roll_acc_radps2"]
        means = frame.groupby("controller", sort=False)[cols].mean()
        out = means.copy()
        out.insert(0, "runs", frame.groupby("controller", sort=False).size())
        if "passive" in means.index:
            for c in cols:
                ref = float(means[c].to_numpy()[list(means.index).index("passive")])
                out[c.replace("rms_", "improvement_")] = 1.0 - means[c].to_numpy() / ref
        for j, c in enumerate(cols):
            out[f"table6_{c}"] = [
                TABLE6.row(k)[j] if k in TABLE6.values else np.nan for k in out.index
            ]
        return out

    def __str__(self) -> str:
        t = self.table()
        lines = [
            (
                f"campaign {self.plan.campaign.name!r} seed {self.plan.campaign.seed}: "
                f"{len(self.runs)} runs in {self.out_dir} (actuator "
                f"{self.plan.sprayer.actuator!r}; true RMS, fault-free runs)"
            ),
            f"{'controller':<14}{'runs':>5}{'body':>9}{'pitch':>9}{'roll':>9}   Table 6 b/p/r",
        ]
        for name, row in t.iterrows():
            lines.append(
                f"{name!s:<14}{int(row['runs']):>5}{row['rms_body_acc_mps2']:>9.3f}"
                f"{row['rms_pitch_acc_radps2']:>9.3f}{row['rms_roll_acc_radps2']:>9.3f}   "
                f"{row['table6_rms_body_acc_mps2']:.3f} / {row['table6_rms_pitch_acc_radps2']:.3f}"
                f" / {row['table6_rms_roll_acc_radps2']:.3f}"
            )
        bad = [
            f"{e['run_id']}: {', '.join(f['kind'] for f in e['faults'])}"
            for e in self.runs
            if e["faults"]
        ]
        if bad:
            lines.append("bad runs on purpose: " + "; ".join(bad))
        return "\n".join(lines)


SAMPLE_SEED = 1
"""Campaign seed of the committed sample (``recordings/sample``)."""


def sample_plan() -> CampaignPlan:
    """The committed sample: the default plan cut to 2 runs x 3 controllers x 8 s, with the
    three faults moved onto run 1 of each controller (a few MB in all)."""
    p = default_plan()
    runs = replace(
        p.runs,
        runs_per_controller=2,
        duration_s=8.0,
        rest_s=20.0,
        return_s=10.0,
        controller_change_s=120.0,
    )
    ctrls = p.runs.controllers
    faults = tuple(
        replace(
            f,
            run=1,
            controller=ctrls[i % len(ctrls)],
            start_s=min(f.start_s, 3.0),
            duration_s=min(f.duration_s, 1.0),
        )
        for i, f in enumerate(p.faults)
    )
    return replace(p, campaign=replace(p.campaign, name="sample"), runs=runs, faults=faults)
