"""The runs of a campaign: what differs from run to run, and one run's simulation.

:func:`plan_runs` turns a plan and a seed into one :class:`RunSpec` per run (in trial
order): the mean speed the driver held, where along and across the section the run went,
when it was driven and how warm the oil was, its seeds and its planned faults. Each run's
draws come from its own ``SeedSequence([seed, controller position, run index])``, so a run
is the same whether the whole campaign or only its first runs are simulated.

:func:`simulate_run` drives one run over the field section: a lead-in (inputs faded in,
then driven up to the marker), the logged window, the plant at the run's oil temperature,
the run's controller on the plan's actuator. It returns the whole simulation and the slice
of the logged window; the recording is built from that by :mod:`fieldkit.campaign.synth`.
"""

from __future__ import annotations

import datetime as dt
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from scipy import signal

from fieldkit.campaign.plan import CampaignPlan, FaultPlan, SectionPlan
from fieldkit.campaign.section import FieldSection
from fieldkit.campaign.thermal import plant_at_temperature, schedule
from fieldkit.control.base import Controller
from fieldkit.core.units import KMH
from fieldkit.plant.field import FieldEffects, apply_effects, effect_info
from fieldkit.plant.params import PlantParams, get_preset
from fieldkit.plant.road.profile import FADE_IN_S
from fieldkit.sim.engine import simulate
from fieldkit.sim.result import SimulationResult

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class RunSpec:
    """Everything that makes one run differ from the others (drawn before simulating)."""

    controller: str
    """Controller name (or model path) as in the plan."""
    index: int
    """Run index within its controller's series, from 0."""
    sequence: int
    """Position in the trial order, from 0."""
    run_id: str
    """``<campaign>/<controller>/<index:02d>``."""
    stem: str
    """File name without extension, ``<controller>-<index:02d>``."""
    seed: int
    """The run's own seed (speed fluctuation, sensor noise and bias, logged noise)."""
    speed_mean_mps: float
    """Mean speed the driver holds [m/s] (a wrong-speed fault replaces it)."""
    start_offset_m: float
    """Rear axle's position past the start marker when logging starts [m]."""
    lateral_offset_m: float
    """Sideways offset of both tracks [m], left positive."""
    start_time_ns: int
    """Start of the logged window [ns since the Unix epoch]."""
    oil_start_degc: float
    """Oil temperature at the start of the logged window [degC]."""
    oil_end_degc: float
    """Oil temperature at its end [degC]."""
    heat_w: float
    """Heat flow into the oil during the run [W]."""
    faults: tuple[FaultPlan, ...] = ()
    """Faults planned for this run."""

    @property
    def oil_mean_degc(self) -> float:
        """Mean oil temperature of the run [degC]."""
        return 0.5 * (self.oil_start_degc + self.oil_end_degc)

    def fault(self, kind: str) -> FaultPlan | None:
        """The planned fault of ``kind``, if any."""
        return next((f for f in self.faults if f.kind == kind), None)


def _controller_stem(name: str) -> str:
    """File-name form of a controller name (a model path gives its stem)."""
    return Path(name).stem if name.endswith(".json") else name


def _epoch_ns(t: dt.datetime) -> int:
    delta = t - dt.datetime(1970, 1, 1, tzinfo=dt.UTC)
    return (delta.days * 86_400 + delta.seconds) * 1_000_000_000 + delta.microseconds * 1000


def plan_runs(plan: CampaignPlan) -> list[RunSpec]:
    """One :class:`RunSpec` per run of ``plan``, in trial order (seed: the plan's)."""
    seed = plan.campaign.seed
    v, pos = plan.speed, plan.position
    target = plan.target_speed_mps
    start0 = _epoch_ns(plan.campaign.start_time)
    specs: list[RunSpec] = []
    for slot in schedule(plan):
        ci = plan.runs.controllers.index(slot.controller)
        rng = np.random.default_rng(np.random.SeedSequence([seed, ci, slot.index]))
        half = 0.5 * v.band_fraction
        dev = float(np.clip(rng.normal(0.0, v.mean_sd_fraction), -half, half))
        start = float(rng.uniform(0.0, pos.start_offset_max_m))
        lat_max = pos.lateral_offset_max_m
        lat = float(np.clip(rng.normal(0.0, pos.lateral_offset_sd_m), -lat_max, lat_max))
        run_seed = int(rng.integers(0, 2**31 - 1))
        faults = plan.faults_of(slot.controller, slot.index)
        mean = target * (1.0 + dev)
        for f in faults:
            if f.kind == "wrong_speed":
                mean = f.speed_kmh * KMH
        stem = f"{_controller_stem(slot.controller)}-{slot.index:02d}"
        specs.append(
            RunSpec(
                controller=slot.controller,
                index=slot.index,
                sequence=slot.sequence,
                run_id=f"{plan.campaign.name}/{_controller_stem(slot.controller)}/{slot.index:02d}",
                stem=stem,
                seed=run_seed,
                speed_mean_mps=mean,
                start_offset_m=start,
                lateral_offset_m=lat,
                start_time_ns=start0 + round(slot.start_s * 1e6) * 1000,
                oil_start_degc=slot.oil_start_degc,
                oil_end_degc=slot.oil_end_degc,
                heat_w=slot.heat_w,
                faults=faults,
            )
        )
    return specs


def _speed_profile(
    plan: CampaignPlan, spec: RunSpec, n: int, rng: np.random.Generator
) -> FloatArray:
    """Ground speed [m/s] at ``n`` samples: the run's mean times ``1 + x``, ``x`` a
    stationary first-order Gauss-Markov process (``fluctuation_sd_fraction``,
    ``correlation_time_s``), clipped to the band around the run's own target (the plan's
    target; for a wrong-speed run, the speed it was driven at)."""
    v = plan.speed
    fs = plan.runs.fs_hz
    a = math.exp(-1.0 / (fs * v.correlation_time_s))
    w = rng.standard_normal(n) * v.fluctuation_sd_fraction * math.sqrt(1.0 - a * a)
    x0 = rng.normal(0.0, v.fluctuation_sd_fraction)
    x, _ = signal.lfilter([1.0], [1.0, -a], w, zi=np.array([a * x0]))
    centre = spec.speed_mean_mps if spec.fault("wrong_speed") else plan.target_speed_mps
    lo, hi = centre * (1.0 - v.band_fraction), centre * (1.0 + v.band_fraction)
    return np.asarray(np.clip(spec.speed_mean_mps * (1.0 + x), lo, hi))


# --- per-process caches (the pool's workers build each once) ------------------------------
_SECTIONS: dict[tuple[SectionPlan, float], FieldSection] = {}
_CONTROLLERS: dict[tuple[str, str, str], Controller | None] = {}


def field_section(plan: CampaignPlan) -> FieldSection:
    """The plan's section (built once per process)."""
    track = get_preset(plan.sprayer.preset).sprayer.track_m
    key = (plan.section, track)
    sec = _SECTIONS.get(key)
    if sec is None:
        if len(_SECTIONS) > 4:
            _SECTIONS.clear()
        sec = FieldSection.from_plan(plan.section, track_m=track)
        _SECTIONS[key] = sec
    return sec


def _controller_for(plan: CampaignPlan, name: str) -> Controller | None:
    """The named controller for the plan's sprayer and actuator (None for passive)."""
    key = (name, plan.sprayer.actuator, plan.sprayer.preset)
    if key not in _CONTROLLERS:
        from fieldkit.control.registry import get_controller

        ctrl = (
            None
            if name == "passive"
            else get_controller(
                name, actuator=plan.sprayer.actuator, plant=get_preset(plan.sprayer.preset)
            )
        )
        _CONTROLLERS[key] = ctrl
    return _CONTROLLERS[key]


@dataclass(frozen=True)
class SimulatedRun:
    """One run's simulation: the whole of it, and where its logged window lies."""

    spec: RunSpec
    plant: PlantParams
    """The plant at the run's oil temperature."""
    result: SimulationResult
    """Lead-in and logged window."""
    n_lead: int
    """Samples of the lead-in; the logged window is ``[n_lead, n_lead + n_log)``."""
    n_log: int
    """Samples of the logged window."""
    start_position_m: float
    """Rear-axle position on the section at the start of the logged window [m]."""
    x_rear_m: FloatArray
    """(n_log,) rear-axle position on the section over the logged window [m]."""
    speed_mps: FloatArray
    """(n_log,) ground speed over the logged window [m/s]."""

    @property
    def window(self) -> slice:
        """Slice of the logged window in the result's arrays."""
        return slice(self.n_lead, self.n_lead + self.n_log)

    def rms(self) -> tuple[float, float, float]:
        """RMS of body [m/s^2], pitch and roll [rad/s^2] acceleration over the logged
        window (the simulation's own rate)."""
        acc = self.result.acc[self.window, :3]
        r = np.sqrt(np.mean(acc * acc, axis=0))
        return (float(r[0]), float(r[1]), float(r[2]))


def run_payload_kg(plan: CampaignPlan, spec: RunSpec) -> float:
    """The run's payload beyond the design load case [kg]: the plan's mean plus the run's
    own draw of the fill level (``SeedSequence([run seed, 3])``; 0 when switched off)."""
    fv = plan.field_vehicle
    mean = fv.value("payload")
    if "payload" not in fv.on or fv.payload_sd_kg == 0.0:
        return mean
    rng = np.random.default_rng(np.random.SeedSequence([spec.seed, 3]))
    lo, hi = effect_info("payload").range
    return float(np.clip(mean + fv.payload_sd_kg * rng.standard_normal(), lo, hi))


def field_vehicle(plant: PlantParams, plan: CampaignPlan, spec: RunSpec) -> PlantParams:
    """The run's vehicle: ``plant`` (the design model at the run's oil temperature) with the
    plan's field effects (:mod:`fieldkit.plant.field`) and the run's payload."""
    fv = plan.field_vehicle
    if not fv.on:
        return plant
    effects = FieldEffects(
        valve_deadband=fv.value("valve_deadband"),
        valve_latency_s=fv.value("valve_latency"),
        seal_friction_n=fv.value("seal_friction"),
        seal_viscous_Nspm=fv.value("seal_viscous"),
        pump_shortfall=fv.value("pump_shortfall"),
        pump_layout=fv.pump_layout,
        tyre_stiffness_change=fv.value("tyre_stiffness"),
        payload_kg=run_payload_kg(plan, spec),
    )
    return apply_effects(plant, effects)


def simulate_run(plan: CampaignPlan, spec: RunSpec) -> SimulatedRun:
    """Simulate one run's lead-in and logged window (no recording).

    Raises
    ------
    SimulationError, RoadError, ControllerError
        From the engine, the section or the controller registry, naming the run.
    """
    r = plan.runs
    fs = r.fs_hz
    n_lead = round(r.lead_in_s * fs)
    n_log = round(r.duration_s * fs)
    n = n_lead + n_log
    rng = np.random.default_rng(np.random.SeedSequence([spec.seed, 0]))
    v = _speed_profile(plan, spec, n, rng)
    base = get_preset(plan.sprayer.preset)
    plant = field_vehicle(
        plant_at_temperature(base, spec.oil_mean_degc, plan.thermal.reference_degc), plan, spec
    )
    wb = plant.sprayer.wheelbase_m
    dist = np.concatenate(([0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) / fs)))
    x_log0 = plan.section.approach_m + spec.start_offset_m
    start = x_log0 - float(dist[n_lead])
    section = field_section(plan)
    inputs = section.drive(
        v, start, spec.lateral_offset_m, fs, wheelbase_m=wb, ramp_s=min(FADE_IN_S, r.lead_in_s)
    )
    ctrl = _controller_for(plan, spec.controller)
    result = simulate(plant, inputs, ctrl, actuator=plan.sprayer.actuator, fs_hz=fs, seed=spec.seed)
    x_rear = start + dist[n_lead:]
    return SimulatedRun(
        spec, plant, result, n_lead, n_log, x_log0, np.asarray(x_rear), np.asarray(v[n_lead:])
    )
