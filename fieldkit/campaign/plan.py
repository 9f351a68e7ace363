"""The trial plan, ``campaign.toml``: what a field campaign drives, with what, and how often.

A plan is a tree of frozen dataclasses, one per TOML table (``[campaign]``, ``[sprayer]``,
``[section]``, ``[section.corrugation]``, ``[runs]``, ``[speed]``, ``[position]``,
``[thermal]``, ``[recording]``, ``[seat]`` and the ``[[faults]]`` array). Every key has a
unit in its name; :func:`load_plan` rejects unknown keys, wrong types and values out of
range with an error naming the file, the table and the key. :func:`write_plan` writes a plan back as
TOML that :func:`load_plan` reads to an equal plan.

The default plan, ``fieldkit/data/campaigns/paper-field.toml`` (:func:`default_plan`), is
the paper's field trial (section 3.2): the ``paper`` sprayer on the valve actuator, three
controllers x 20 runs x 50 s at 15 km/h over one straight section, 60 s rest between runs,
and three deliberately bad runs. Its road-section parameters come from
:func:`fieldkit.studies.calibrate_section.calibrate_field_section`.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fieldkit.campaign.tomlio import build, fail, table_lines, toml_value
from fieldkit.core.atomic import NEW_FILE_MODE, atomic_write_bytes
from fieldkit.core.errors import ParameterError
from fieldkit.core.run import seat_position
from fieldkit.core.schema import as_table, check_keys, load_toml, suggestion
from fieldkit.core.units import KMH

ORDERS: tuple[str, ...] = ("blocked", "interleaved")
"""Trial orders: ``blocked`` drives all runs of one controller in a row (the paper:
"each type of algorithm was tested 20 times"), ``interleaved`` cycles the controllers."""
FORMATS: tuple[str, ...] = ("mcap", "rosbag2", "rosbag1", "csv")
"""Recording formats a plan may ask for (MCAP is the default and the fastest)."""
FAULT_KINDS: tuple[str, ...] = ("dropout", "wrong_speed", "truncated")
"""Bad runs a plan can inject: an analog-stream dropout, a run driven at the wrong speed,
a file truncated in the middle of a chunk."""
DEFAULT_PLAN_NAME = "paper-field"
"""Name of the shipped default plan (``fieldkit/data/campaigns/<name>.toml``)."""
PLAN_MAX_BYTES = 1024**2
"""Largest ``campaign.toml`` read [bytes]; a plan is a few kilobytes."""


@dataclass(frozen=True)
class CampaignInfo:
    """``[campaign]``: name, seed, start time and trial order."""

    name: str = "campaign"
    """Campaign name, the first part of every run id."""
    seed: int = 0
    """Seed of the run-to-run variation (speed, offsets, sensor noise and bias)."""
    start_time: dt.datetime = dt.datetime(2024, 6, 15, 9, 0, tzinfo=dt.UTC)
    """Start of the first run (TOML offset date-time, UTC recommended)."""
    order: str = "blocked"
    """``"blocked"`` or ``"interleaved"`` (:data:`ORDERS`)."""
    operator_notes: str = ""
    """Free text copied into every run's metadata."""


@dataclass(frozen=True)
class SprayerPlan:
    """``[sprayer]``: the machine, its actuator model and its sensors."""

    preset: str = "paper"
    """Plant preset (:data:`fieldkit.plant.params.PRESETS`)."""
    actuator: str = "valve"
    """Actuator model of the active runs: ``"valve"`` (Eqs. 6-7 with Table 5's 60 L/min,
    250 bar valve and a 30 ms spool lag) or ``"ideal"`` (force = command)."""
    sensors: str = "table5"
    """Sensor set (:data:`fieldkit.sensors.PRESETS`)."""
    firmware_version: str = "daq-2.1.0"
    """DAQ firmware version written into the run metadata."""


@dataclass(frozen=True)
class CorrugationPlan:
    """``[section.corrugation]``: narrow-band undulation worn into the two wheel tracks.

    A zero-mean Gaussian process along each track whose displacement PSD is a Gaussian bump
    at ``1/wavelength_m`` with relative standard deviation ``relative_bandwidth``. The left
    and right tracks are correlated by ``left_right_correlation``; the rear wheels follow
    the front ones in the same track. ``rms_m = 0`` switches it off.
    """

    wavelength_m: float = 4.6 / 3.0
    """Centre wavelength [m]."""
    relative_bandwidth: float = 0.02
    """Standard deviation of the spatial frequency over its centre value [-]."""
    rms_m: float = 0.0
    """RMS height of the undulation in each track [m]."""
    left_right_correlation: float = 0.0
    """Correlation of the left and right tracks' undulation, in [-1, 1] [-]."""


@dataclass(frozen=True)
class SectionPlan:
    """``[section]``: the one straight road section every run drives."""

    length_m: float = 320.0
    """Section length [m]; must hold the approach, the offsets and the longest run."""
    dx_m: float = 0.02
    """Longitudinal sample spacing of the surface [m]."""
    approach_m: float = 30.0
    """Distance from the section's start to the start marker [m]: the logged window of a
    run begins when the rear axle passes ``approach_m + start offset``; the lead-in is
    driven before it."""
    roughness_gd_n0_m3: float = 1024e-6
    """Gd(n0) of the random surface at n0 = 0.1 1/m [m^3] (ISO 8608; 1024e-6 is the class
    D mean)."""
    convention: str = "iso"
    """Road PSD convention, ``"iso"`` (ISO 8608) or ``"paper"`` (doubled)."""
    n_cut_per_m: float = 0.011
    """Low-wavenumber cut-off of the PSD [1/m] (Eq. 8's n_0)."""
    coherence_rho: float = 0.0
    """Share of the random surface common to the whole width [-]
    (:class:`fieldkit.plant.road.section.Coherence`)."""
    lateral_scale: float = 1.0
    """Lateral stretch of the isotropic part [-] (1: isotropic)."""
    seed: int = 0
    """Seed of the surface; the section is the same in every campaign with this seed."""
    heading_deg: float = 0.0
    """Driving direction, degrees from east, counter-clockwise (ENU) [deg]."""
    origin_lat_deg: float = 45.75
    """Latitude of the section's start [deg] (for ``/gnss/fix``)."""
    origin_lon_deg: float = 126.63
    """Longitude of the section's start [deg]."""
    corrugation: CorrugationPlan = field(default_factory=CorrugationPlan)
    """Narrow-band undulation of the wheel tracks."""


@dataclass(frozen=True)
class RunsPlan:
    """``[runs]``: controllers, how many runs, how long, and the pauses between them."""

    controllers: tuple[str, ...] = ("passive", "bp-ts", "afsa-bp-ts")
    """Controller names (:data:`fieldkit.control.registry.NAMES`) or model ``.json`` paths."""
    runs_per_controller: int = 20
    """Runs of each controller."""
    duration_s: float = 50.0
    """Logged duration of a run [s]."""
    lead_in_s: float = 5.0
    """Driving before the logged window [s], simulated and discarded (the machine is up to
    speed and the road has entered the wheels when logging starts)."""
    rest_s: float = 60.0
    """Stationary rest after a run's return to the start [s] (the paper's 60 s)."""
    return_s: float = 50.0
    """Drive back to the start after a run [s]."""
    controller_change_s: float = 900.0
    """Pause when the controller changes ("algorithm burning") [s]."""
    fs_hz: float = 1000.0
    """Simulation and DAQ rate [Hz]."""


@dataclass(frozen=True)
class SpeedPlan:
    """``[speed]``: the target speed and how well the driver holds it."""

    target_kmh: float = 15.0
    """Target ground speed [km/h] (the paper's 15 km/h)."""
    band_fraction: float = 0.10
    """Accepted band around the target, as a fraction [-]; the speed of a good run never
    leaves it (the ingest's ``speed_band_fraction`` uses the same figure)."""
    mean_sd_fraction: float = 0.02
    """Run-to-run standard deviation of the mean speed, as a fraction of the target [-]."""
    fluctuation_sd_fraction: float = 0.015
    """Standard deviation of the slow speed fluctuation within a run, fraction [-]."""
    correlation_time_s: float = 4.0
    """Correlation time of that fluctuation (first-order Gauss-Markov process) [s]."""


@dataclass(frozen=True)
class PositionPlan:
    """``[position]``: where along and across the section a run drives."""

    start_offset_max_m: float = 6.0
    """Start offsets past the marker are uniform in ``[0, start_offset_max_m]`` [m]."""
    lateral_offset_sd_m: float = 0.05
    """Standard deviation of the sideways offset of both wheel tracks [m]."""
    lateral_offset_max_m: float = 0.15
    """Largest sideways offset [m]; draws are clipped to it."""


@dataclass(frozen=True)
class ThermalPlan:
    """``[thermal]``: the lumped oil-temperature model (:mod:`fieldkit.campaign.thermal`)."""

    ambient_degc: float = 25.0
    """Ambient temperature [degC]."""
    start_degc: float = 30.0
    """Oil temperature at the start of the first run [degC]."""
    reference_degc: float = 40.0
    """Temperature at which the plant preset's values hold [degC]."""
    capacity_j_per_k: float = 4.0e5
    """Heat capacity of oil, tank and lines [J/K]."""
    conductance_w_per_k: float = 250.0
    """Heat rejected per kelvin above ambient [W/K]."""
    heat_passive_w: float = 3000.0
    """Heat into the oil while driving a passive run [W]."""
    heat_active_w: float = 9000.0
    """Heat into the oil while driving an active run [W] (valve throttling losses)."""
    heat_return_w: float = 3000.0
    """Heat while driving back to the start [W]."""
    heat_rest_w: float = 1000.0
    """Heat while standing with the engine idling [W]."""


@dataclass(frozen=True)
class RecordingPlan:
    """``[recording]``: how each run is written."""

    format: str = "mcap"
    """File format (:data:`FORMATS`)."""
    compression: str = "zstd"
    """MCAP chunk compression ``"zstd"``, ``"lz4"`` or ``"none"``."""
    command_rate_hz: float = 100.0
    """Rate at which the logger records ``/control/command`` and ``/control/state`` [Hz]."""
    speed_rate_hz: float = 20.0
    """Rate of ``/vehicle/speed`` [Hz]."""
    gnss_rate_hz: float = 10.0
    """Rate of ``/gnss/fix`` [Hz]."""
    truth_rate_hz: float = 200.0
    """Rate of the truth Parquet tables written under ``truth/`` [Hz] (every k-th sample
    of the simulation, no filtering: the RMS of a subsample is unbiased)."""


@dataclass(frozen=True)
class SeatPlan:
    """``[seat]``: where the operator sits, for the whole-body vibration exposure."""

    position_m: tuple[float, float, float] | None = None
    """Seat position ``[x, y, z]`` in the body frame of :mod:`fieldkit.core.signals`: x
    forward of the centre of mass, y left, z up [m]; written into every run's metadata
    (``seat_position_m``). None: the report assumes a default and says so."""


@dataclass(frozen=True)
class FieldVehiclePlan:
    """``[field_vehicle]``: what the campaign's vehicle has that the design model lacks
    (:mod:`fieldkit.plant.field`). An effect acts only when its name is in ``on``; the
    controllers stay the design model's."""

    on: tuple[str, ...] = ()
    """Effects switched on (:data:`fieldkit.plant.field.EFFECT_NAMES`)."""
    payload_kg: float = 0.0
    """Mean liquid in the tank beyond the design load case [kg]."""
    payload_sd_kg: float = 0.0
    """Run-to-run standard deviation of it (the tank's fill level between refills) [kg]."""
    seal_friction_n: float = 0.0
    """Coulomb seal friction per strut [N]."""
    seal_viscous_Nspm: float = 0.0
    """Viscous seal friction per strut [N s/m]."""
    tyre_stiffness_change: float = 0.0
    """Relative change of the tyres' vertical stiffness from the design model's [-]."""
    pump_shortfall: float = 0.0
    """Share of its lift valves' rated flow a pump section cannot deliver [-]."""
    pump_layout: str = "shared"
    """How the lift valves share the pump: ``shared``, ``axle`` or ``side``
    (:data:`fieldkit.plant.field.PUMP_LAYOUTS`)."""
    valve_deadband: float = 0.0
    """Spool overlap as a fraction of full opening [-]."""
    valve_latency_s: float = 0.0
    """Delay from the logged valve command to the spool [s]."""

    def value(self, name: str) -> float:
        """Magnitude of the effect ``name`` as simulated [its unit]: 0 when switched off."""
        from fieldkit.plant.field import effect_info

        info = effect_info(name)
        return float(getattr(self, info.attribute)) if name in self.on else 0.0


@dataclass(frozen=True)
class FaultPlan:
    """One ``[[faults]]`` entry: a bad run on purpose."""

    controller: str
    """Controller of the run."""
    run: int
    """Run index within that controller's series, from 0."""
    kind: str
    """``"dropout"``, ``"wrong_speed"`` or ``"truncated"`` (:data:`FAULT_KINDS`)."""
    start_s: float = 20.0
    """dropout: start of the gap in the analog stream, from the run's start [s]."""
    duration_s: float = 1.5
    """dropout: length of the gap [s]."""
    speed_kmh: float = 12.0
    """wrong_speed: the speed actually driven [km/h]."""
    at_fraction: float = 0.6
    """truncated: the file is cut inside the chunk that holds this fraction of the run [-]."""


@dataclass(frozen=True)
class CampaignPlan:
    """A whole ``campaign.toml``."""

    campaign: CampaignInfo = field(default_factory=CampaignInfo)
    sprayer: SprayerPlan = field(default_factory=SprayerPlan)
    section: SectionPlan = field(default_factory=SectionPlan)
    runs: RunsPlan = field(default_factory=RunsPlan)
    speed: SpeedPlan = field(default_factory=SpeedPlan)
    position: PositionPlan = field(default_factory=PositionPlan)
    thermal: ThermalPlan = field(default_factory=ThermalPlan)
    recording: RecordingPlan = field(default_factory=RecordingPlan)
    seat: SeatPlan = field(default_factory=SeatPlan)
    field_vehicle: FieldVehiclePlan = field(default_factory=FieldVehiclePlan)
    faults: tuple[FaultPlan, ...] = ()
    source: str = field(default="<plan>", compare=False)
    """File the plan was read from (for messages; not written)."""

    @property
    def target_speed_mps(self) -> float:
        """Target speed [m/s]."""
        return self.speed.target_kmh * KMH

    def faults_of(self, controller: str, run: int) -> tuple[FaultPlan, ...]:
        """The faults planned for one run."""
        return tuple(f for f in self.faults if f.controller == controller and f.run == run)

    def with_runs(self, runs_per_controller: int) -> CampaignPlan:
        """The plan cut to the first ``runs_per_controller`` runs of each controller (the
        faults of the dropped runs go with them)."""
        if not runs_per_controller >= 1:
            raise ParameterError(f"{self.source}: runs must be >= 1, got {runs_per_controller}")
        runs = dataclasses.replace(self.runs, runs_per_controller=runs_per_controller)
        faults = tuple(f for f in self.faults if f.run < runs_per_controller)
        return dataclasses.replace(self, runs=runs, faults=faults)

    def with_seed(self, seed: int) -> CampaignPlan:
        """The plan with another campaign seed."""
        return dataclasses.replace(self, campaign=dataclasses.replace(self.campaign, seed=seed))


_TABLES: dict[str, type] = {
    "campaign": CampaignInfo,
    "sprayer": SprayerPlan,
    "section": SectionPlan,
    "runs": RunsPlan,
    "speed": SpeedPlan,
    "position": PositionPlan,
    "thermal": ThermalPlan,
    "recording": RecordingPlan,
    "field_vehicle": FieldVehiclePlan,
}


# --- reading -----------------------------------------------------------------------------
def plan_from_dict(data: Mapping[str, Any], *, source: str = "<plan>") -> CampaignPlan:
    """Build and validate a plan from parsed TOML.

    Raises
    ------
    ParameterError
        Naming ``source``, the table and the key: unknown table or key, wrong type, value
        out of range, unknown controller, preset, sensor set or actuator, a fault on a run
        that is not planned, a section too short for the runs.
    """
    valid = [*_TABLES, "seat", "faults"]
    unknown = [name for name in data if name not in valid]
    if unknown:
        raise fail(
            source,
            f"table [{unknown[0]}]",
            f"is unknown{suggestion(unknown[0], valid)}; valid tables: {', '.join(valid)}",
        )
    kwargs: dict[str, Any] = {
        name: build(cls, data[name], source, name) for name, cls in _TABLES.items() if name in data
    }
    if "seat" in data:
        kwargs["seat"] = _seat(data["seat"], source)
    raw_faults = data.get("faults", [])
    if not isinstance(raw_faults, list):
        raise fail(source, "[[faults]]", "must be an array of tables")
    kwargs["faults"] = tuple(
        build(FaultPlan, f, source, f"faults[{i}]") for i, f in enumerate(raw_faults)
    )
    plan = CampaignPlan(**kwargs, source=source)
    _validate_plan(plan)
    return plan


def load_plan(path: str | Path) -> CampaignPlan:
    """Read and validate a ``campaign.toml``.

    Raises
    ------
    ParameterError
        The file is missing, is not TOML, or holds an invalid plan (the message names the
        file, the table and the key).
    """
    p = Path(path)
    data = load_toml(p, what="campaign plan", error=ParameterError, max_bytes=PLAN_MAX_BYTES)
    return plan_from_dict(data, source=str(p))


def default_plan_path(name: str = DEFAULT_PLAN_NAME) -> Path:
    """Path of a plan shipped in ``fieldkit/data/campaigns``."""
    from fieldkit.core.data import data_path

    return data_path("campaigns", f"{name}.toml")


def default_plan() -> CampaignPlan:
    """The paper's field trial, ``fieldkit/data/campaigns/paper-field.toml``."""
    return load_plan(default_plan_path())


def _seat(table: Any, source: str) -> SeatPlan:
    """``[seat]``: only ``position_m``, three finite numbers in metres."""

    def error(message: str) -> ParameterError:
        return ParameterError(f"{source}: {message}")

    as_table(table, where="[seat]", error=error)
    check_keys(table, ("position_m",), where="[seat]", error=error)
    if "position_m" not in table:
        return SeatPlan()
    return SeatPlan(seat_position(table["position_m"], where="[seat] position_m", error=error))


# --- validation --------------------------------------------------------------------------
def _check(ok: bool, source: str, where: str, what: str) -> None:
    if not ok:
        raise fail(source, where, what)


def _known_names() -> dict[str, list[str]]:
    from fieldkit.control.registry import NAMES
    from fieldkit.core.signals import ACTUATORS
    from fieldkit.plant.params import PRESETS
    from fieldkit.sensors import PRESETS as SENSOR_SETS

    return {
        "controller": list(NAMES),
        "actuator": sorted(ACTUATORS),
        "preset": list(PRESETS),
        "sensors": list(SENSOR_SETS),
    }


def _validate_plan(plan: CampaignPlan) -> None:
    """Check the values of a plan (types are checked while reading).

    Raises
    ------
    ParameterError
        Naming the plan's file, the table and the key, what is wrong and what is valid.
    """
    src = plan.source
    known = _known_names()
    c, sp, sec, cor = plan.campaign, plan.sprayer, plan.section, plan.section.corrugation
    r, v, pos, th, rec = plan.runs, plan.speed, plan.position, plan.thermal, plan.recording

    def one_of(where: str, value: str, valid: list[str] | tuple[str, ...]) -> None:
        _check(value in valid, src, where, f"= {value!r} is unknown; valid: {', '.join(valid)}")

    one_of("[campaign] order", c.order, ORDERS)
    _check(c.seed >= 0, src, "[campaign] seed", f"= {c.seed} must be >= 0")
    one_of("[sprayer] preset", sp.preset, known["preset"])
    one_of("[sprayer] actuator", sp.actuator, known["actuator"])
    one_of("[sprayer] sensors", sp.sensors, known["sensors"])
    _check(bool(r.controllers), src, "[runs] controllers", "must name at least one controller")
    for name in r.controllers:
        if not name.endswith(".json"):
            one_of("[runs] controllers", name, [*known["controller"], "<model>.json"])
    _check(
        len(set(r.controllers)) == len(r.controllers),
        src,
        "[runs] controllers",
        "must not repeat a controller",
    )
    positive = {
        "[section] length_m": sec.length_m,
        "[section] dx_m": sec.dx_m,
        "[section] roughness_gd_n0_m3": sec.roughness_gd_n0_m3,
        "[section.corrugation] wavelength_m": cor.wavelength_m,
        "[section.corrugation] relative_bandwidth": cor.relative_bandwidth,
        "[runs] duration_s": r.duration_s,
        "[runs] fs_hz": r.fs_hz,
        "[speed] target_kmh": v.target_kmh,
        "[speed] band_fraction": v.band_fraction,
        "[speed] correlation_time_s": v.correlation_time_s,
        "[thermal] capacity_j_per_k": th.capacity_j_per_k,
        "[thermal] conductance_w_per_k": th.conductance_w_per_k,
        "[recording] command_rate_hz": rec.command_rate_hz,
        "[recording] speed_rate_hz": rec.speed_rate_hz,
        "[recording] gnss_rate_hz": rec.gnss_rate_hz,
        "[recording] truth_rate_hz": rec.truth_rate_hz,
    }
    for where, value in positive.items():
        _check(value > 0.0, src, where, f"= {value!r} must be > 0")
    non_negative = {
        "[section] approach_m": sec.approach_m,
        "[section] n_cut_per_m": sec.n_cut_per_m,
        "[section.corrugation] rms_m": cor.rms_m,
        "[runs] lead_in_s": r.lead_in_s,
        "[runs] rest_s": r.rest_s,
        "[runs] return_s": r.return_s,
        "[runs] controller_change_s": r.controller_change_s,
        "[speed] mean_sd_fraction": v.mean_sd_fraction,
        "[speed] fluctuation_sd_fraction": v.fluctuation_sd_fraction,
        "[position] start_offset_max_m": pos.start_offset_max_m,
        "[position] lateral_offset_sd_m": pos.lateral_offset_sd_m,
        "[position] lateral_offset_max_m": pos.lateral_offset_max_m,
        "[section] seed": float(sec.seed),
    }
    for where, value in non_negative.items():
        _check(value >= 0.0, src, where, f"= {value!r} must be >= 0")
    for name, value in (
        ("heat_passive_w", th.heat_passive_w),
        ("heat_active_w", th.heat_active_w),
        ("heat_return_w", th.heat_return_w),
        ("heat_rest_w", th.heat_rest_w),
    ):
        _check(value >= 0.0, src, f"[thermal] {name}", f"= {value!r} must be >= 0 [W]")
    _check(0.0 <= sec.coherence_rho <= 1.0, src, "[section] coherence_rho", "must be in [0, 1]")
    _check(sec.lateral_scale > 0.0, src, "[section] lateral_scale", "must be > 0")
    _check(
        -1.0 <= cor.left_right_correlation <= 1.0,
        src,
        "[section.corrugation] left_right_correlation",
        "must be in [-1, 1]",
    )
    _check(
        cor.relative_bandwidth < 0.5,
        src,
        "[section.corrugation] relative_bandwidth",
        "must be below 0.5 (a narrow band)",
    )
    _check(
        cor.wavelength_m > 4.0 * sec.dx_m,
        src,
        "[section.corrugation] wavelength_m",
        f"= {cor.wavelength_m} m must be longer than 4 samples of dx_m = {sec.dx_m} m",
    )
    one_of("[section] convention", sec.convention, ("iso", "paper"))
    _check(v.band_fraction < 1.0, src, "[speed] band_fraction", "must be below 1")
    _check(r.runs_per_controller >= 1, src, "[runs] runs_per_controller", "must be >= 1")
    ratio = r.fs_hz / rec.command_rate_hz
    _check(
        abs(ratio - round(ratio)) < 1e-9,
        src,
        "[recording] command_rate_hz",
        f"= {rec.command_rate_hz:g} Hz must divide [runs] fs_hz = {r.fs_hz:g} Hz",
    )
    ratio = r.fs_hz / rec.truth_rate_hz
    _check(
        abs(ratio - round(ratio)) < 1e-9,
        src,
        "[recording] truth_rate_hz",
        f"= {rec.truth_rate_hz:g} Hz must divide [runs] fs_hz = {r.fs_hz:g} Hz",
    )
    one_of("[recording] format", rec.format, FORMATS)
    one_of("[recording] compression", rec.compression, ("zstd", "lz4", "none"))
    # the fastest planned run must stay on the section
    fastest = v.target_kmh * KMH * (1.0 + v.band_fraction)
    for f in plan.faults:
        if f.kind == "wrong_speed":
            fastest = max(fastest, f.speed_kmh * KMH * (1.0 + v.fluctuation_sd_fraction * 4))
    lead = fastest * r.lead_in_s
    _check(
        sec.approach_m >= lead,
        src,
        "[section] approach_m",
        f"= {sec.approach_m:g} m is shorter than the lead-in at the top of the speed band "
        f"({lead:.1f} m = {r.lead_in_s:g} s at {fastest:.2f} m/s); raise it",
    )
    from fieldkit.plant.params import get_preset

    wheelbase = get_preset(sp.preset).sprayer.wheelbase_m
    need = sec.approach_m + pos.start_offset_max_m + fastest * r.duration_s + wheelbase + 1.0
    _check(
        sec.length_m >= need,
        src,
        "[section] length_m",
        f"= {sec.length_m:g} m is too short: approach, start offsets and a {r.duration_s:g} s "
        f"run at {fastest:.2f} m/s need {need:.1f} m (wheelbase and 1 m margin included)",
    )
    _validate_field_vehicle(plan)
    seen: set[tuple[str, int, str]] = set()
    for i, f in enumerate(plan.faults):
        where = f"[[faults]] #{i} ({f.kind} on {f.controller} run {f.run})"
        one_of(f"{where} kind", f.kind, FAULT_KINDS)
        _check(
            f.controller in r.controllers,
            src,
            f"{where} controller",
            f"= {f.controller!r} is not in [runs] controllers {list(r.controllers)}",
        )
        _check(
            0 <= f.run < r.runs_per_controller,
            src,
            f"{where} run",
            f"= {f.run} is outside 0..{r.runs_per_controller - 1}",
        )
        _check((f.controller, f.run, f.kind) not in seen, src, where, "is planned twice")
        seen.add((f.controller, f.run, f.kind))
        if f.kind == "dropout":
            _check(
                f.duration_s > 0.0 and f.start_s >= 0.0 and f.start_s + f.duration_s < r.duration_s,
                src,
                f"{where} start_s",
                f"and duration_s must give a gap inside the {r.duration_s:g} s run",
            )
        elif f.kind == "wrong_speed":
            _check(f.speed_kmh > 0.0, src, f"{where} speed_kmh", "must be > 0")
            _check(
                abs(f.speed_kmh / v.target_kmh - 1.0) > v.band_fraction,
                src,
                f"{where} speed_kmh",
                f"= {f.speed_kmh:g} km/h is inside the speed band "
                f"({v.target_kmh:g} km/h +-{v.band_fraction:.0%}); a wrong speed must be "
                "outside it",
            )
        else:
            _check(0.0 < f.at_fraction < 1.0, src, f"{where} at_fraction", "must be in (0, 1)")
            _check(
                rec.format == "mcap",
                src,
                f"{where} kind",
                f"= 'truncated' cuts an MCAP chunk; [recording] format is {rec.format!r}",
            )


def _validate_field_vehicle(plan: CampaignPlan) -> None:
    """``[field_vehicle]``: known effect names, each magnitude inside its physical range."""
    from fieldkit.plant.field import EFFECT_NAMES, EFFECTS

    src, fv = plan.source, plan.field_vehicle
    for name in fv.on:
        _check(
            name in EFFECT_NAMES,
            src,
            "[field_vehicle] on",
            f"names {name!r}, which is not an effect{suggestion(name, list(EFFECT_NAMES))}; "
            f"valid: {', '.join(EFFECT_NAMES)}",
        )
    _check(len(set(fv.on)) == len(fv.on), src, "[field_vehicle] on", "repeats an effect")
    from fieldkit.plant.field import PUMP_LAYOUTS

    _check(
        fv.pump_layout in PUMP_LAYOUTS,
        src,
        "[field_vehicle] pump_layout",
        f"= {fv.pump_layout!r} is unknown; valid: {', '.join(PUMP_LAYOUTS)}",
    )
    for e in EFFECTS:
        value = float(getattr(fv, e.attribute))
        lo, hi = e.range
        _check(
            math.isfinite(value) and lo <= value <= hi,
            src,
            f"[field_vehicle] {e.attribute}",
            f"= {value!r} is outside its physical range [{lo:g}, {hi:g}] {e.unit} ({e.source})",
        )
    _check(
        math.isfinite(fv.payload_sd_kg) and 0.0 <= fv.payload_sd_kg <= 2000.0,
        src,
        "[field_vehicle] payload_sd_kg",
        f"= {fv.payload_sd_kg!r} must be in [0, 2000] kg",
    )


# --- writing -----------------------------------------------------------------------------
def plan_to_toml(plan: CampaignPlan, *, header: str = "") -> str:
    """The plan as TOML text (every key written, so the file states the whole plan)."""
    lines = [f"# {line}" if line else "#" for line in header.splitlines()] if header else []
    for name in _TABLES:
        if lines:
            lines.append("")
        lines += table_lines(name, getattr(plan, name))
    if plan.seat.position_m is not None:
        lines += ["", "[seat]", f"position_m = {toml_value(plan.seat.position_m)}"]
    for f in plan.faults:
        lines += ["", "[[faults]]"]
        lines += [f"{x.name} = {toml_value(getattr(f, x.name))}" for x in dataclasses.fields(f)]
    return "\n".join(lines) + "\n"


def write_plan(plan: CampaignPlan, path: str | Path, *, header: str = "") -> Path:
    """Write ``plan`` as a ``campaign.toml`` (atomically: temporary file, then rename).

    Parameters
    ----------
    plan
        The plan.
    path
        Target file.
    header
        Comment lines written at the top.

    Returns
    -------
    Path
        The file written.
    """
    target = Path(path)
    text = plan_to_toml(plan, header=header)
    atomic_write_bytes(target, text.encode("utf-8"), durable=False, mode=NEW_FILE_MODE)
    return target
