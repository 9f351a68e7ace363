"""Plant parameters: the HPS strut (Table 1), the sprayer (Table 2), the valve (Table 5).

Every field carries its SI unit in its name or docstring. Values the paper misprints or
leaves unpublished are set here with the reading beside each; the reasoning (the two
masses of Eqs. 1-2, the misprinted areas, the calibrated values, the presets) is in
``docs/plant.md`` ("Parameters")."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from fieldkit.core.errors import ParameterError, unknown_name
from fieldkit.plant.field import FieldEffects

G_MPS2 = 9.81
"""Gravitational acceleration [m/s^2] (the paper's value is not printed; 9.81 is the
usual engineering value)."""


def _positive(owner: str, **values: float) -> None:
    for name, value in values.items():
        if not (math.isfinite(value) and value > 0.0):
            raise ParameterError(
                f"{owner}.{name} = {value!r} must be a finite positive number; fix the value"
            )


@dataclass(frozen=True)
class HpsParams:
    """Hydro-pneumatic strut of Eq. (1), Table 1 (one strut; all four are equal).

    The damping terms of Eq. (1) are all quadratic in strut velocity at the fixed
    ``Re = 2000``; they are summed into ``c2_comp_Ns2pm2`` / ``c2_ext_Ns2pm2`` (properties),
    so the strut force is ``F = F_s(xL) + c2 * xL_dot*|xL_dot|`` with ``xL`` the piston
    compression [m]. The damper is read as dissipative (the printed signs of Eq. (1) would
    make some terms push with the motion).
    """

    oil_density_kgpm3: float = 900.0
    """Hydraulic oil density rho [kg/m^3] (Table 1)."""
    charge_mass_kg: float = 2100.0
    """ms of Eq. (1) [kg]: the load ``ms*g`` the gas spring is charged for (Table 1, "front
    wheel sprung mass"; how it relates to the body mass: ``docs/plant.md``)."""
    polytropic_index: float = 1.4
    """Gas polytropic index r [-] (Table 1)."""
    area_rodless_m2: float = 6.358e-3
    """A1, rodless chamber area [m^2]. Table 1 prints 0.6358 m^2, 100x too large; 6.358e-3
    m^2 is a 90 mm bore."""
    area_rod_m2: float = 4.768e-3
    """A2, rod chamber (annulus) area [m^2]. Table 1 prints 0.4768 m^2; 4.768e-3 m^2 is the
    annulus of the 90 mm bore with a 45 mm rod."""
    gas_pressure_pa: float = 5.0e6
    """pa0, accumulator initial gas pressure [Pa] (Table 1)."""
    gas_volume_m3: float = 1.4e-3
    """Va0, accumulator initial gas volume [m^3] (Table 1; Table 2's 3.5 L is the
    accumulator's total volume)."""
    flow_coefficient: float = 0.68
    """Cd, orifice flow coefficient [-] (Table 1)."""
    pipe_diameter_m: float = 0.012
    """d_q, pipe inner diameter [m] (Table 1)."""
    pipe_length_m: float = 1.0
    """L, pipe length [m] (Table 1)."""
    accumulator_port_area_m2: float = 5.0e-5
    """A1d, accumulator port area [m^2]. Table 1 prints 0.05 m^2, larger than the cylinder;
    5e-5 m^2 (an 8 mm port) is read. Its term is < 1 % of the damping."""
    orifice_area_m2: float = 20.07e-6
    """Am1 + Am2, the flow area of the proportional and throttle valves in series with the
    rod chamber [m^2]. Unpublished; calibrated (see ``fieldkit.studies.calibrate_plant``)."""
    reynolds_number: float = 2000.0
    """Re, fixed at 2000 by the paper [-]."""
    zeta: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    """zeta_1..zeta_4, local pressure-loss coefficients of Eq. (1) [-]. Unpublished; zero,
    their effect is absorbed by the calibrated orifice area. Read as in the printed sign
    pattern: zeta_2 (on Q1) and zeta_3 (on Q2) act in compression, zeta_1 and zeta_4 in
    extension."""
    damper_linearisation_velocity_rms_mps: float = 0.127
    """RMS strut velocity [m/s] at which the quadratic damper is replaced by its
    statistically equivalent linear damper for :mod:`fieldkit.plant.linear` (Gaussian
    velocity: ``c_eq = 2*sqrt(2/pi) * c2 * sigma``): the RMS strut velocity of the passive
    ``paper`` plant on class D at 20 km/h (paper convention)."""
    travel_m: float = 0.150
    """Cylinder travel either side of the ride height [m]: the 300 mm stroke with the ride
    height at mid-stroke that the actuator assumes (``ActuatorParams.
    max_active_displacement_m``; unpublished). Beyond it the end stops act."""
    end_stop_stiffness_npm: float = 5.0e6
    """Stiffness of the elastomer end stops [N/m] (assumed): 50 kN at 10 mm overlap. The
    passive plant does not reach them on the paper's roads; they bound what an active force
    can do with the stroke."""
    max_compression_fraction: float = 0.8
    """Bump stop: the gas volume may shrink to ``1 - max_compression_fraction`` of Va0 at
    most [-]; beyond, Eq. (1)'s elastic force is held (the strut bottoms out). Eq. (1) is
    singular at ``xL = pa0*Va0/(ms*g)`` (0.34 m for Table 1)."""

    def __post_init__(self) -> None:
        _positive(
            "HpsParams",
            oil_density_kgpm3=self.oil_density_kgpm3,
            charge_mass_kg=self.charge_mass_kg,
            polytropic_index=self.polytropic_index,
            area_rodless_m2=self.area_rodless_m2,
            area_rod_m2=self.area_rod_m2,
            gas_pressure_pa=self.gas_pressure_pa,
            gas_volume_m3=self.gas_volume_m3,
            flow_coefficient=self.flow_coefficient,
            pipe_diameter_m=self.pipe_diameter_m,
            pipe_length_m=self.pipe_length_m,
            accumulator_port_area_m2=self.accumulator_port_area_m2,
            orifice_area_m2=self.orifice_area_m2,
            reynolds_number=self.reynolds_number,
            damper_linearisation_velocity_rms_mps=self.damper_linearisation_velocity_rms_mps,
            max_compression_fraction=self.max_compression_fraction,
            travel_m=self.travel_m,
            end_stop_stiffness_npm=self.end_stop_stiffness_npm,
        )
        if self.area_rod_m2 >= self.area_rodless_m2:
            raise ParameterError(
                f"HpsParams.area_rod_m2 = {self.area_rod_m2} must be smaller than "
                f"area_rodless_m2 = {self.area_rodless_m2} (the rod takes area away)"
            )
        if not self.max_compression_fraction < 1.0:
            raise ParameterError("HpsParams.max_compression_fraction must be below 1")
        if len(self.zeta) != 4 or any(not (math.isfinite(z) and z >= 0.0) for z in self.zeta):
            raise ParameterError(f"HpsParams.zeta = {self.zeta!r} must be four values >= 0")

    # --- derived quantities ----------------------------------------------------------
    @property
    def charge_force_n(self) -> float:
        """``ms*g`` [N]: gas-spring force at ``xL = 0``."""
        return self.charge_mass_kg * G_MPS2

    @property
    def gas_energy_j(self) -> float:
        """``pa0*Va0`` [J]."""
        return self.gas_pressure_pa * self.gas_volume_m3

    @property
    def stiffness_npm(self) -> float:
        """Linearised gas-spring stiffness ``k = r*F0**2/(pa0*Va0)`` [N/m] (Eq. 1 at
        ``xL = 0``, ``F0 = ms*g``): 84.9 kN/m for Table 1."""
        return self.polytropic_index * self.charge_force_n**2 / self.gas_energy_j

    @property
    def max_compression_m(self) -> float:
        """Compression ``xL`` [m] at which the bump stop holds the elastic force."""
        return self.max_compression_fraction * self.gas_energy_j / self.charge_force_n

    @property
    def pipe_area_m2(self) -> float:
        """A3, pipe cross-section [m^2]."""
        return math.pi * self.pipe_diameter_m**2 / 4.0

    @property
    def c2_orifice_Ns2pm2(self) -> float:
        """Quadratic coefficient [N s^2/m^2] of Eq. (1)'s valve term
        ``A2*rho/2*(Q2/(Cd*(Am1+Am2)))**2`` with ``Q2 = A2*xL_dot``."""
        a2 = self.area_rod_m2
        return (
            a2
            * self.oil_density_kgpm3
            / 2.0
            * (a2 / (self.flow_coefficient * self.orifice_area_m2)) ** 2
        )

    @property
    def c2_pipe_Ns2pm2(self) -> float:
        """Quadratic coefficient [N s^2/m^2] of the laminar pipe terms of Eq. (1).

        Printed as ``75*A2*L*xL_dot**2/(Re*dq)``, which lacks ``rho/2`` and the pipe
        velocity; read as the Darcy loss ``dp = 75/Re * L/dq * rho/2 * (Q/A3)**2`` on the
        rod-side flow ``Q2 = A2*xL_dot`` acting on ``A2``, plus the same loss on the
        accumulator flow ``Q3 = (A1-A2)*xL_dot`` over half the length (Eq. 1's ``2*dq``)
        acting on ``A1 - A2``.
        """
        rho, a1, a2, a3 = (
            self.oil_density_kgpm3,
            self.area_rodless_m2,
            self.area_rod_m2,
            self.pipe_area_m2,
        )
        lam = 75.0 / self.reynolds_number
        rod = a2 * lam * self.pipe_length_m / self.pipe_diameter_m * rho / 2.0 * (a2 / a3) ** 2
        acc_a = a1 - a2
        acc = (
            acc_a
            * lam
            * self.pipe_length_m
            / (2.0 * self.pipe_diameter_m)
            * rho
            / 2.0
            * (acc_a / a3) ** 2
        )
        return rod + acc

    @property
    def c2_accumulator_Ns2pm2(self) -> float:
        """Quadratic coefficient [N s^2/m^2] of the accumulator port term
        ``(A1-A2)*rho/2*(Q3/(Cd*A1d))**2``, ``Q3 = (A1-A2)*xL_dot``."""
        acc_a = self.area_rodless_m2 - self.area_rod_m2
        return (
            acc_a
            * self.oil_density_kgpm3
            / 2.0
            * (acc_a / (self.flow_coefficient * self.accumulator_port_area_m2)) ** 2
        )

    def _c2_zeta(self, compression: bool) -> float:
        rho, a1, a2, a3 = (
            self.oil_density_kgpm3,
            self.area_rodless_m2,
            self.area_rod_m2,
            self.pipe_area_m2,
        )
        z1, z2, z3, z4 = self.zeta
        zq1, zq2 = (z2, z3) if compression else (z1, z4)
        return rho * a2 * ((a1 / a3) ** 2 * zq1 + (a2 / a3) ** 2 * zq2)

    @property
    def c2_comp_Ns2pm2(self) -> float:
        """Total quadratic damping coefficient in compression [N s^2/m^2]."""
        return (
            self.c2_orifice_Ns2pm2
            + self.c2_pipe_Ns2pm2
            + self.c2_accumulator_Ns2pm2
            + self._c2_zeta(compression=True)
        )

    @property
    def c2_ext_Ns2pm2(self) -> float:
        """Total quadratic damping coefficient in extension [N s^2/m^2]."""
        return (
            self.c2_orifice_Ns2pm2
            + self.c2_pipe_Ns2pm2
            + self.c2_accumulator_Ns2pm2
            + self._c2_zeta(compression=False)
        )

    def linear_damping_Nspm(self, velocity_rms_mps: float | None = None) -> float:
        """Statistically equivalent linear damping [N s/m] of the quadratic damper.

        For a zero-mean Gaussian strut velocity of RMS ``sigma`` the least-squares linear
        fit of ``c2*v*|v|`` is ``c2 * E|v|^3 / E v^2 = 2*sqrt(2/pi) * c2 * sigma``; ``c2`` is
        the mean of the compression and extension coefficients.

        Parameters
        ----------
        velocity_rms_mps
            RMS strut velocity [m/s]; ``damper_linearisation_velocity_rms_mps`` if None.
        """
        sigma = (
            self.damper_linearisation_velocity_rms_mps
            if velocity_rms_mps is None
            else velocity_rms_mps
        )
        _positive("linear_damping_Nspm", velocity_rms_mps=sigma)
        c2 = 0.5 * (self.c2_comp_Ns2pm2 + self.c2_ext_Ns2pm2)
        return 2.0 * math.sqrt(2.0 / math.pi) * c2 * sigma


@dataclass(frozen=True)
class SprayerParams:
    """The 7-DOF sprayer of Eqs. (2)-(5), Table 2 plus the unpublished masses."""

    front_axle_m: float = 2.3
    """a, CoM to front axle [m] (Table 2)."""
    rear_axle_m: float = 2.3
    """b, CoM to rear axle [m] (Table 2)."""
    track_m: float = 1.9
    """l, track width [m] (Table 2); the roll lever arm is l/2 (Eq. 5's "1/2" read as l/2)."""
    body_mass_kg: float = 7600.0
    """m_ts, sprung (body) mass of Eq. (2) [kg] (Table 2 "overall weight")."""
    unsprung_mass_kg: float = 300.0
    """m_u, unsprung mass per wheel [kg]. Unpublished; 300 kg (not identifiable from the
    paper's data, any 200-400 kg fits; a sprayer wheel with hub motor and tyre)."""
    pitch_inertia_kgm2: float = 15299.0
    """J_p, pitch inertia about the CoM [kg m^2]. Unpublished; calibrated to Tables 3-4."""
    roll_inertia_kgm2: float = 28895.0
    """J_r, roll inertia about the CoM [kg m^2]. Unpublished; calibrated to Tables 3-4 (large
    for the track because the boom spreads mass wide)."""
    tyre_stiffness_npm: float = 700000.0
    """k_t, tyre vertical stiffness [N/m] (Table 2)."""
    tyre_damping_Nspm: float = 2400.0
    """c_t, tyre vertical damping [N s/m] (Table 2)."""

    def __post_init__(self) -> None:
        _positive(
            "SprayerParams",
            front_axle_m=self.front_axle_m,
            rear_axle_m=self.rear_axle_m,
            track_m=self.track_m,
            body_mass_kg=self.body_mass_kg,
            unsprung_mass_kg=self.unsprung_mass_kg,
            pitch_inertia_kgm2=self.pitch_inertia_kgm2,
            roll_inertia_kgm2=self.roll_inertia_kgm2,
            tyre_stiffness_npm=self.tyre_stiffness_npm,
        )
        if not (math.isfinite(self.tyre_damping_Nspm) and self.tyre_damping_Nspm >= 0.0):
            raise ParameterError("SprayerParams.tyre_damping_Nspm must be >= 0")

    @property
    def wheelbase_m(self) -> float:
        """a + b [m]."""
        return self.front_axle_m + self.rear_axle_m

    @property
    def static_strut_load_n(self) -> tuple[float, float, float, float]:
        """Static strut force FL, FR, RL, RR [N]: the body weight shared by lever rule."""
        w = self.body_mass_kg * G_MPS2
        front = w * self.rear_axle_m / self.wheelbase_m / 2.0
        rear = w * self.front_axle_m / self.wheelbase_m / 2.0
        return (front, front, rear, rear)

    @property
    def static_tyre_load_n(self) -> tuple[float, float, float, float]:
        """Static tyre force FL..RR [N]: strut load plus unsprung weight."""
        wu = self.unsprung_mass_kg * G_MPS2
        fl, fr, rl, rr = self.static_strut_load_n
        return (fl + wu, fr + wu, rl + wu, rr + wu)

    @property
    def corner_lever_m(self) -> tuple[tuple[float, float], ...]:
        """Per corner (pitch lever, roll lever) [m] of Eq. (5): ``z_s = z_b + p*phi + r*theta``."""
        a, b, h = self.front_axle_m, self.rear_axle_m, self.track_m / 2.0
        return ((-a, h), (-a, -h), (b, h), (b, -h))


INJECTION_SIDES: tuple[str, str] = ("cylinder", "accumulator")
"""Readings of where the charged oil meets the strut (``ActuatorParams.injection_side``)."""


@dataclass(frozen=True)
class ActuatorParams:
    """The active oil-charging valves of Fig. 1 (Eq. 6), Table 5; one set per corner.

    The lift valve (7) charges oil into the strut, the drop valve (6) drains it; the
    injected volume per ``flow_area_m2`` is the active displacement ``x_p`` of Eq. (6)
    (``A_p*dx_p/dt = Q``). The model, its limits and its driver are described in
    :mod:`fieldkit.plant.actuator`.
    """

    supply_pressure_pa: float = 16.0e6
    """Ps, supply pressure [Pa]. Unpublished; 16 MPa is a usual mobile-hydraulics supply
    and below the valve's 250 bar rating (Table 5)."""
    pressure_rating_pa: float = 25.0e6
    """Valve pressure rating [Pa] (Table 5, 250 bar); Ps must not exceed it."""
    max_flow_m3ps: float = 60.0 / 60000.0
    """Q_max, rated valve flow [m^3/s] (Table 5, 60 L/min)."""
    max_voltage_v: float = 24.0
    """u_max, full command of either valve [V] (Table 5, 0-24 V)."""
    spool_time_constant_s: float = 0.030
    """First-order lag of the spool opening [s] (unpublished; ~30 ms is typical of a
    proportional valve of this size)."""
    force_area_m2: float = 4.768e-3
    """A2 [m^2], the area of the per-corner command saturation ``max_force_n = Ps*A2`` the
    shipped controllers are tuned with; not a limit of the valve model."""
    flow_area_m2: float = 6.358e-3
    """A_p of Eq. (6) [m^2]: the area the injected oil fills, the rodless chamber A1, so
    ``x_p = V/A1`` and ``dx_p/dt <= Q_max/A1`` = 0.157 m/s."""
    compensator_margin_pa: float = 1.0e6
    """Pressure margin dp_c of the differential pressure reducing valve (9) [Pa]
    (unpublished; 10 bar is a usual compensator spring): the flow is load-independent while
    the valve has at least this drop across it, and falls as an orifice below it."""
    tank_pressure_pa: float = 0.0
    """Tank (return) pressure [Pa, gauge] the drop valve discharges to."""
    driver_time_constant_s: float = 0.060
    """tau_drv of the valve driver's displacement loop [s]: 2x the spool lag, damping
    ratio 0.71 with it (see :mod:`fieldkit.plant.actuator`)."""
    max_active_displacement_m: float = 0.100
    """Largest active displacement |x_p| [m]: a 300 mm stroke (assumed; the 0-1000 mm
    displacement sensor covers it) with the ride height at mid-stroke, less 50 mm kept
    for the dynamic deflection on each side."""
    injection_side: str = "cylinder"
    """Where the charged oil meets the strut: ``"cylinder"`` (it passes the damping
    orifices to reach the accumulator; default) or ``"accumulator"`` (it enters at the
    accumulator node; the orifices see the piston flow only)."""

    def __post_init__(self) -> None:
        _positive(
            "ActuatorParams",
            supply_pressure_pa=self.supply_pressure_pa,
            pressure_rating_pa=self.pressure_rating_pa,
            max_flow_m3ps=self.max_flow_m3ps,
            max_voltage_v=self.max_voltage_v,
            spool_time_constant_s=self.spool_time_constant_s,
            force_area_m2=self.force_area_m2,
            flow_area_m2=self.flow_area_m2,
            compensator_margin_pa=self.compensator_margin_pa,
            driver_time_constant_s=self.driver_time_constant_s,
            max_active_displacement_m=self.max_active_displacement_m,
        )
        if not (math.isfinite(self.tank_pressure_pa) and self.tank_pressure_pa >= 0.0):
            raise ParameterError(
                f"ActuatorParams.tank_pressure_pa = {self.tank_pressure_pa!r} must be >= 0 [Pa]"
            )
        if self.tank_pressure_pa + self.compensator_margin_pa >= self.supply_pressure_pa:
            raise ParameterError(
                "ActuatorParams: tank_pressure_pa + compensator_margin_pa must be below "
                f"supply_pressure_pa ({self.supply_pressure_pa:g} Pa); lower the margin"
            )
        if self.injection_side not in INJECTION_SIDES:
            raise unknown_name("injection side", self.injection_side, list(INJECTION_SIDES))
        if self.supply_pressure_pa > self.pressure_rating_pa:
            raise ParameterError(
                f"ActuatorParams.supply_pressure_pa = {self.supply_pressure_pa:g} Pa exceeds "
                f"the valve rating {self.pressure_rating_pa:g} Pa (Table 5: 250 bar)"
            )

    @property
    def max_force_n(self) -> float:
        """``Ps*A2`` [N] (76.3 kN): the per-corner command saturation of the shipped
        controllers. Not a limit of the valve model, whose force is bounded by the flow,
        the supply pressure and the stroke (:mod:`fieldkit.plant.actuator`)."""
        return self.supply_pressure_pa * self.force_area_m2

    @property
    def max_velocity_mps(self) -> float:
        """``v_max = Q_max/A1`` [m/s], the largest active displacement rate ``dx_p/dt``
        (0.157 m/s at 60 L/min)."""
        return self.max_flow_m3ps / self.flow_area_m2


@dataclass(frozen=True)
class PlantParams:
    """Everything the engine needs: strut, sprayer, actuator, and the preset's name."""

    hps: HpsParams = field(default_factory=HpsParams)
    """The four (equal) struts."""
    sprayer: SprayerParams = field(default_factory=SprayerParams)
    """Body, wheels and tyres."""
    actuator: ActuatorParams = field(default_factory=ActuatorParams)
    """The active valve-cylinder of each corner."""
    field_effects: FieldEffects = field(default_factory=FieldEffects)
    """What a field vehicle adds to the design model (all zero: none)."""
    name: str = "custom"
    """Preset name, carried into result metadata."""
    description: str = ""
    """One line on where the values come from."""

    def with_(self, **changes: object) -> PlantParams:
        """Copy with sub-parameters changed, e.g. ``p.with_(sprayer=..., name="x")``."""
        return replace(self, **changes)  # type: ignore[arg-type]


# --- presets -----------------------------------------------------------------------------
# "paper": Tables 1, 2, 5 with the misprints corrected; Jp, Jr and the orifice area are the
# values ``fieldkit calibrate`` (fieldkit.studies.calibrate_plant.calibrate_paper_preset)
# fits to the six passive figures of Tables 4 and 3 (docs/plant.md, "Presets").
_PAPER = PlantParams(
    hps=HpsParams(orifice_area_m2=20.07e-6),
    sprayer=SprayerParams(pitch_inertia_kgm2=15299.0, roll_inertia_kgm2=28895.0),
    actuator=ActuatorParams(),
    name="paper",
    description="paper Tables 1, 2, 5 (areas corrected), Jp/Jr/orifice fitted to Tables 3-4",
)

# "ordinary": a physically ordinary HPS sprayer of the same size, not fitted to anything:
# the spring charged for the static share, a heave damping ratio near 0.3, dynamic index 1
# in pitch (docs/plant.md, "Presets").
_ORDINARY = PlantParams(
    hps=HpsParams(
        charge_mass_kg=1900.0, orifice_area_m2=60.0e-6, damper_linearisation_velocity_rms_mps=0.1
    ),
    sprayer=SprayerParams(pitch_inertia_kgm2=7600.0 * 2.3 * 2.3, roll_inertia_kgm2=20000.0),
    actuator=ActuatorParams(),
    name="ordinary",
    description="ordinary HPS sprayer: spring charged for the static load, damping ratio ~0.3",
)

PRESETS: dict[str, PlantParams] = {"paper": _PAPER, "ordinary": _ORDINARY}
"""Named plant parameter sets."""


def get_preset(name: str) -> PlantParams:
    """Return the named plant preset.

    Raises
    ------
    ParameterError
        If ``name`` is not a preset; the message lists the valid names.
    """
    try:
        return PRESETS[name]
    except KeyError:
        raise unknown_name("plant preset", name, list(PRESETS)) from None
