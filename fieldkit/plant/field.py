"""What a field vehicle has and a design model leaves out: the field effects.

A :class:`FieldEffects` rides on :class:`fieldkit.plant.params.PlantParams` (``field``); all
zero (the default) is the design model exactly. The engine (:mod:`fieldkit.sim.engine`)
reads the compiled ones from :func:`pack_field`:

* **valve deadband** ``valve_deadband`` [-]: the spool's overlap as a fraction of full
  opening. No flow passes below it; above it the flow gain is restored so full opening
  gives the rated flow: ``s_eff = sign(s) (|s| - d) / (1 - d)`` (:func:`spool_deadband`).
* **valve latency** ``valve_latency_s`` [s]: transport delay from the vehicle computer's
  valve command (what its logger records) to the valve driver, CAN transmission plus the
  driver's own cycle; a pure delay of the spool command.
* **seal friction** ``seal_friction_n`` [N] (Coulomb) and ``seal_viscous_Nspm`` [N s/m]
  (viscous): the rod and piston seals of each cylinder, ``F = Fc tanh(v/v_s) + c v`` along
  the compression velocity ``v``. It acts between rod and cylinder, so the chamber pressure
  does not see it.
* **pump shortfall** ``pump_shortfall`` [-]: the lift valves draw on a pump (one for all
  four, or a tandem pump's section per axle or per side: ``pump_layout``) that cannot
  deliver its valves' rated flow at once; when their demand exceeds it, their lift flows
  are scaled down alike (the section's pressure sags until the flows fit). The drop valves
  drain to tank. Heave lifts every corner and loses most with one shared pump; an axle
  layout also takes from pitch, a side layout from roll.
* **tyre stiffness** ``tyre_stiffness_change`` [-]: the tyres' vertical stiffness at the
  field's inflation pressure relative to the design model's (applied by
  :func:`apply_effects`).
* **payload** ``payload_kg`` [kg]: the liquid in the spray tank beyond the design model's
  load case, applied by :func:`with_payload` (mass, static loads, the tank's own inertia);
  the levelling keeps the ride height, so the struts' charge carries the new static load.

Sources, ranges and the reading of each: ``docs/field.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from fieldkit.core.errors import ParameterError, unknown_name

if TYPE_CHECKING:
    from fieldkit.plant.params import PlantParams

FP_DEADBAND = 0
"""Spool overlap as a fraction of full opening [-]."""
FP_DELAY_STEPS = 1
"""Valve latency in simulation steps [-] (a fraction blends two steps)."""
FP_COULOMB = 2
"""Coulomb seal friction per strut [N]."""
FP_VISCOUS = 3
"""Viscous seal friction per strut [N s/m]."""
FP_VS = 4
"""Velocity scale of the Coulomb term's tanh [m/s]."""
FP_PUMP_FLOW = 5
"""Flow each pump section delivers to its lift valves [m^3/s] (0: unlimited)."""
FP_PUMP_LAYOUT = 6
"""Pump layout code, the index in :data:`PUMP_LAYOUTS` [-]."""
N_FP = 7

PUMP_LAYOUTS: tuple[str, str, str] = ("shared", "axle", "side")
"""How the lift valves share the pump: one pump for all four (``shared``), one section of a
tandem pump per axle (``axle``) or per side (``side``)."""
_VALVES_PER_SECTION = {"shared": 4, "axle": 2, "side": 2}

FRICTION_VELOCITY_MPS = 0.005
"""Velocity scale ``v_s`` of the smoothed Coulomb friction [m/s]: 90 % of the Coulomb force
is reached at 7.4 mm/s, well below the struts' RMS velocity (about 0.1 m/s) and slow
enough for the engine's 1 ms RK4 step (the friction's time constant on the 300 kg wheel,
``m v_s / Fc``, stays above 1 ms for ``Fc`` below 1.5 kN)."""
TANK_LENGTH_M = 2.6
"""Length of the spray tank along the body [m] (assumed: a 4000 L tank of this sprayer
class); the liquid adds ``m L^2 / 12`` to the pitch inertia."""
TANK_WIDTH_M = 1.8
"""Width of the spray tank across the body [m] (assumed); it adds ``m W^2 / 12`` to the
roll inertia."""


@dataclass(frozen=True)
class EffectInfo:
    """One field effect as the truth file and the gap analysis name it."""

    name: str
    """Effect name (``truth/field_vehicle.json``, ``effects.csv``)."""
    attribute: str
    """Its :class:`FieldEffects` attribute (or ``payload_kg``)."""
    unit: str
    """SI unit of its value."""
    range: tuple[float, float]
    """Physical range the calibration keeps it in [unit]."""
    source: str
    """Where the magnitude and its range come from."""


EFFECTS: tuple[EffectInfo, ...] = (
    EffectInfo(
        "payload", "payload_kg", "kg", (-2000.0, 3000.0),
        "assumed: the spray tank's liquid beyond the design load case; a 4000 L tank of "
        "water-based spray liquid spans -2000 to +2000 kg around a half-full design case",
    ),
    EffectInfo(
        "tyre_stiffness", "tyre_stiffness_change", "-", (-0.3, 1.0),
        "assumed: relative change of the tyres' vertical stiffness from Table 2's 700 kN/m; "
        "a radial agricultural tyre's stiffness grows about linearly with its inflation "
        "pressure, and field pressures run from 0.7x to 2x the design case",
    ),
    EffectInfo(
        "seal_friction", "seal_friction_n", "N", (0.0, 1500.0),
        "assumed: Coulomb friction of a 90 mm bore cylinder's rod and piston seals, typically "
        "0.2-1.5 kN (under 2 % of the 100 kN the bore holds at 16 MPa)",
    ),
    EffectInfo(
        "seal_viscous", "seal_viscous_Nspm", "N s/m", (0.0, 3000.0),
        "assumed: viscous part of the seal friction, typically below 3 kN s/m for this bore",
    ),
    EffectInfo(
        "pump_shortfall", "pump_shortfall", "-", (0.0, 0.9),
        "assumed: share of its valves' rated 60 L/min each that a pump section cannot "
        "deliver; a sprayer's auxiliary pump of 24-240 L/min for four valves gives 0-0.9",
    ),
    EffectInfo(
        "valve_deadband", "valve_deadband", "-", (0.0, 0.25),
        "assumed: spool overlap of an overlapped proportional valve without deadband "
        "compensation, typically 5-25 % of full opening",
    ),
    EffectInfo(
        "valve_latency", "valve_latency_s", "s", (0.0, 0.1),
        "assumed: CAN transmission at a 10 ms cycle plus the valve driver's own cycle and "
        "the controller task's jitter, typically 10-100 ms from command to spool",
    ),
)  # fmt: skip
"""The field effects in the order the gap analysis adds them (load first, valve last)."""
EFFECT_NAMES: tuple[str, ...] = tuple(e.name for e in EFFECTS)
"""Names of :data:`EFFECTS`."""


def effect_info(name: str) -> EffectInfo:
    """The :class:`EffectInfo` of ``name``.

    Raises
    ------
    ParameterError
        ``name`` is not one of :data:`EFFECT_NAMES`.
    """
    for e in EFFECTS:
        if e.name == name:
            return e
    raise unknown_name("field effect", name, list(EFFECT_NAMES))


@dataclass(frozen=True)
class FieldEffects:
    """Magnitudes of the field effects on one vehicle (all zero: the design model)."""

    valve_deadband: float = 0.0
    """Spool overlap, fraction of full opening [-], in [0, 0.5]."""
    valve_latency_s: float = 0.0
    """Delay from the logged valve command to the valve driver [s], in [0, 0.5]."""
    seal_friction_n: float = 0.0
    """Coulomb seal friction per strut [N], in [0, 5000]."""
    seal_viscous_Nspm: float = 0.0
    """Viscous seal friction per strut [N s/m], in [0, 5000]."""
    payload_kg: float = 0.0
    """Liquid in the tank beyond the design load case [kg] (negative: lighter)."""
    tyre_stiffness_change: float = 0.0
    """Relative change of the tyres' vertical stiffness from the design model's [-], in
    [-0.5, 1.5] (applied by :func:`apply_effects`)."""
    pump_shortfall: float = 0.0
    """Share of its lift valves' rated flow a pump section cannot deliver [-], in
    [0, 0.95]: a section of ``n`` valves gives ``(1 - shortfall) n Q_max`` (0: every valve
    its rated flow)."""
    pump_layout: str = "shared"
    """How the lift valves share the pump (:data:`PUMP_LAYOUTS`)."""

    def __post_init__(self) -> None:
        limits = {
            "valve_deadband": (0.0, 0.5),
            "valve_latency_s": (0.0, 0.5),
            "seal_friction_n": (0.0, 5000.0),
            "seal_viscous_Nspm": (0.0, 5000.0),
            "payload_kg": (-5000.0, 10000.0),
            "pump_shortfall": (0.0, 0.95),
            "tyre_stiffness_change": (-0.5, 1.5),
        }
        if self.pump_layout not in PUMP_LAYOUTS:
            raise unknown_name("pump layout", self.pump_layout, list(PUMP_LAYOUTS))
        for name, (lo, hi) in limits.items():
            value = getattr(self, name)
            if not (math.isfinite(value) and lo <= value <= hi):
                raise ParameterError(
                    f"FieldEffects.{name} = {value!r} is outside [{lo:g}, {hi:g}]; fix the value"
                )

    @property
    def is_design(self) -> bool:
        """True when every magnitude is zero (the design model; the pump's layout matters
        only with a shortfall)."""
        return all(getattr(self, f.name) == 0.0 for f in fields(self) if f.name != "pump_layout")


VALVE_SIDE: tuple[str, ...] = ("pump_shortfall", "valve_deadband", "valve_latency")
"""Effects that act only through the valves' flow: none of them changes a passive run,
whose valves stay closed (``without_valve_side``)."""


def without_valve_side(fe: FieldEffects) -> FieldEffects:
    """``fe`` with the :data:`VALVE_SIDE` effects off: the same vehicle for a passive run."""
    return replace(
        fe, **{effect_info(n).attribute: 0.0 for n in VALVE_SIDE}, pump_layout=PUMP_LAYOUTS[0]
    )


def pack_field(fe: FieldEffects, fs_hz: float, rated_flow_m3ps: float) -> np.ndarray:
    """The compiled effects as the float64 vector the engine reads (latency in steps of
    ``1/fs_hz`` [s]; the pump's flow from the valves' rated flow ``rated_flow_m3ps``
    [m^3/s])."""
    fp = np.zeros(N_FP)
    fp[FP_DEADBAND] = fe.valve_deadband
    fp[FP_DELAY_STEPS] = fe.valve_latency_s * fs_hz
    fp[FP_COULOMB] = fe.seal_friction_n
    fp[FP_VISCOUS] = fe.seal_viscous_Nspm
    fp[FP_VS] = FRICTION_VELOCITY_MPS
    if fe.pump_shortfall > 0.0:
        n = _VALVES_PER_SECTION[fe.pump_layout]
        fp[FP_PUMP_FLOW] = (1.0 - fe.pump_shortfall) * n * rated_flow_m3ps
    fp[FP_PUMP_LAYOUT] = float(PUMP_LAYOUTS.index(fe.pump_layout))
    return fp


@njit(cache=True, error_model="numpy")
def pump_section(layout: int, corner: int) -> int:
    """Pump section (0 or 1) of ``corner`` (FL, FR, RL, RR = 0..3) in layout ``layout``
    (index in :data:`PUMP_LAYOUTS`)."""
    if layout == 1:  # axle: front 0, rear 1
        return 0 if corner < 2 else 1
    if layout == 2:  # side: left (FL, RL) 0, right 1
        return corner % 2
    return 0


@njit(cache=True, error_model="numpy")
def spool_deadband(s: float, d: float) -> float:
    """Effective opening [-] of a spool at ``s`` in [-1, 1] with overlap ``d`` [-]: zero in
    the overlap, the flow gain restored above it (full opening stays full)."""
    a = abs(s) - d
    if a <= 0.0:
        return 0.0
    return float(math.copysign(a / (1.0 - d), s))


@njit(cache=True, error_model="numpy")
def seal_friction(v_l: float, coulomb_n: float, viscous_nspm: float, v_s: float) -> float:
    """Seal friction force on the body [N], positive up, at compression velocity ``v_l``
    [m/s]: ``Fc tanh(v/v_s) + c v`` (it resists the motion like the damper)."""
    if coulomb_n == 0.0 and viscous_nspm == 0.0:
        return 0.0
    return float(coulomb_n * math.tanh(v_l / v_s) + viscous_nspm * v_l)


def with_payload(plant: PlantParams, payload_kg: float) -> PlantParams:
    """``plant`` carrying ``payload_kg`` [kg] more at its centre of mass, spread over the
    tank's footprint for the inertias. The levelling restores the ride height, so each
    strut's charge force scales with the body weight at the same gas energy ``pa0 Va0``
    (same gas, same temperature): the gas-spring stiffness grows with the square of it."""
    if payload_kg == 0.0:
        return plant
    s = plant.sprayer
    mass = s.body_mass_kg + payload_kg
    if mass <= 0.0:
        raise ParameterError(
            f"with_payload: payload {payload_kg:g} kg leaves a body mass of {mass:g} kg; "
            "it must stay positive"
        )
    sprayer = replace(
        s,
        body_mass_kg=mass,
        pitch_inertia_kgm2=s.pitch_inertia_kgm2 + payload_kg * TANK_LENGTH_M**2 / 12.0,
        roll_inertia_kgm2=s.roll_inertia_kgm2 + payload_kg * TANK_WIDTH_M**2 / 12.0,
    )
    hps = replace(plant.hps, charge_mass_kg=plant.hps.charge_mass_kg * mass / s.body_mass_kg)
    return plant.with_(sprayer=sprayer, hps=hps)


def apply_effects(plant: PlantParams, effects: FieldEffects) -> PlantParams:
    """The field vehicle: the design ``plant`` with ``effects``: the payload
    (:func:`with_payload`), the tyres' stiffness change, and the compiled effects the engine
    reads from ``field_effects``."""
    out = with_payload(plant, effects.payload_kg)
    if effects.tyre_stiffness_change != 0.0:
        s = out.sprayer
        k = s.tyre_stiffness_npm * (1.0 + effects.tyre_stiffness_change)
        out = out.with_(sprayer=replace(s, tyre_stiffness_npm=k))
    return out.with_(field_effects=effects)
