"""The field effects of :mod:`fieldkit.plant.field` identified from a campaign's recordings.

Nothing here reads a campaign's truth: every value comes from the stored runs' channels and
the design plant the caller names.

* **payload** [kg]: the static strut pressures carry the body's weight, so the run's mean
  chamber pressures times ``A1`` over ``g``, less the design body mass, is the liquid the
  tank holds beyond the design load case (:func:`payload_from_pressures`).
* **seal friction** [N]: the chamber pressure does not see the seals' friction, the body
  does. The rigid-body balance of heave, pitch and roll (corner accelerometers against the
  pressure forces, each side passed through the other side's sensor filters and one common
  band) leaves the four struts' friction forces, fitted by least squares to the Coulomb law
  of :func:`fieldkit.plant.field.seal_friction` (:func:`friction_balance`).
* **valve deadband, latency, pump shortfall**: the charged oil ``x_p`` is not measured; it
  follows from the pressure through Eq. (1)'s gas law with the orifices passing the gas
  volume's rate (:func:`measured_charge`, ``x_p = x_tot - x_L``). The valve chain (logged
  command, latency, spool lag, deadband, compensated flow, the pump's sharing) is simulated
  from the logged command and the measured strut motion (:func:`valve_chain_rate`) and its
  charging rate fitted to the measured one in the analysis band (:func:`fit_valve_chain`).
* **seal viscous** and **tyre stiffness** are reported as not identifiable, with why.

Each effect's value is the mean of the per-run estimates, its standard uncertainty their
standard error (with each method's per-run and systematic floors). Derivation, accuracy
against truth and the commands: ``docs/field.md`` ("Identifying the field effects").
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numba import njit

from fieldkit.core.errors import AnalysisError, ParameterError
from fieldkit.core.executor import executor_from_options, map_runs
from fieldkit.core.run import VALVE_LOG_KEY, Run
from fieldkit.core.signals import CORNERS
from fieldkit.plant.actuator import AP_AREA, AP_LAM, AP_QMAX, pack_actuator, port_flow
from fieldkit.plant.field import (
    EFFECT_NAMES,
    FP_PUMP_FLOW,
    FP_PUMP_LAYOUT,
    FRICTION_VELOCITY_MPS,
    PUMP_LAYOUTS,
    FieldEffects,
    effect_info,
    pack_field,
    pump_section,
    spool_deadband,
    with_payload,
)
from fieldkit.plant.params import G_MPS2, PlantParams
from fieldkit.plant.strut import (
    SP_C2_COMP,
    SP_C2_EXT,
    SP_CHARGE_FORCE,
    SP_GAS_ENERGY,
    SP_INDEX,
    Packed,
    damper_force,
    end_stop_force,
    gas_force_dynamic,
    pack_strut,
)
from fieldkit.sensors.analog import AnalogSensor
from fieldkit.sensors.sensorset import SensorSet, sensor_set
from fieldkit.store.runstore import RunStore, worker_store

if TYPE_CHECKING:
    import pandas as pd

SIGNIFICANCE = 2.0
"""An identified effect counts as present when its value exceeds this many standard
uncertainties (:meth:`IdentifiedVehicle.field_effects`)."""


CHAIN_RATE_FACTOR = 5.0
"""The valve chain runs at the store's rate or, where that is higher, at this multiple of
the valve band's edge (the chain's nonlinearities need a rate well above the band)."""
SHORTFALL_EVIDENCE = 0.02
"""A fitted pump shortfall stands only if it lowers the valve fit's mean-square residual by
more than this share of it (else the pump delivered every demand: shortfall 0) [-]."""
FRICTION_BLOCKS = 5
"""Blocks of a run whose friction estimates' spread gives the run's uncertainty."""
SIMPLEX_STEP = 0.1
"""Edge of the valve fit's initial Nelder-Mead simplex, as a share of each parameter's
range [-]."""
SIMPLEX_TOLERANCE = 0.004
"""The valve fit stops when its simplex is below this share of each range [-] (0.4 ms of
latency, 0.001 of deadband, 0.0036 of shortfall)."""
_ORIFICE_ITERATIONS = 60
"""Largest number of iterations of each step's root in :func:`_orifice_compression`."""
LATENCY_MARGIN_S = 0.01
"""The valve fit searches latencies down to minus this [s]: a run's estimate scatters about
the true value, so a vehicle without latency must be free to come out slightly negative."""


def control_period_s(controller: str, actuator: str, plant: PlantParams) -> float:
    """Control period [s] of the shipped controller ``controller`` (0 when it is not one
    fieldkit knows: no hold correction)."""
    from fieldkit.control.registry import get_controller
    from fieldkit.core.errors import FieldkitError

    try:
        ctrl = get_controller(controller, actuator=actuator, plant=plant)
    except FieldkitError:
        return 0.0
    return 1.0 / float(ctrl.rate_hz)


# --- results -----------------------------------------------------------------------------
@dataclass(frozen=True)
class EffectEstimate:
    """One identified field effect."""

    name: str
    """One of :data:`fieldkit.plant.field.EFFECT_NAMES`."""
    value: float
    """Identified value in the effect's unit (NaN when not identifiable)."""
    unit: str
    """Its unit (:attr:`fieldkit.plant.field.EffectInfo.unit`)."""
    uncertainty: float
    """One standard uncertainty, same unit (NaN when not identifiable)."""
    identifiable: bool
    """False when the recordings do not carry what the effect needs."""
    reason: str
    """Why it is not identifiable (which channel is missing in which runs), or the method."""
    n_runs: int
    """Runs it was identified from."""

    @property
    def significant(self) -> bool:
        """Identifiable and larger than :data:`SIGNIFICANCE` standard uncertainties."""
        return (
            self.identifiable
            and math.isfinite(self.value)
            and abs(self.value) > SIGNIFICANCE * self.uncertainty
        )


@dataclass(frozen=True)
class IdentifiedVehicle:
    """The field effects identified from a store's runs."""

    effects: dict[str, EffectEstimate]
    """Every :data:`~fieldkit.plant.field.EFFECT_NAMES` entry, by name."""
    per_run_payload_kg: dict[str, float]
    """Run id -> that run's payload estimate [kg]."""
    per_run: tuple[RunIdentification, ...] = ()
    """The per-run estimates the campaign values are the mean of."""
    skipped: tuple[str, ...] = ()
    """Run ids left out because a quality flag marks them unusable."""
    pump_layout: str = "shared"
    """The pump layout most active runs' valve fits chose
    (:data:`fieldkit.plant.field.PUMP_LAYOUTS`)."""

    def field_effects(self, names: Sequence[str]) -> FieldEffects:
        """The :class:`FieldEffects` with only ``names`` switched on at their identified
        values (clipped to each effect's range); effects not identifiable or not
        significant stay 0, the payload is the campaign's mean payload, the pump layout the
        identified one."""
        values: dict[str, Any] = {"pump_layout": self.pump_layout}
        for name in names:
            est = self.effects[effect_info(name).name]
            if not est.significant:
                continue
            info = effect_info(name)
            lo, hi = info.range if name != "payload" else (-math.inf, math.inf)
            values[info.attribute] = float(min(max(est.value, lo), hi))
        return FieldEffects(**values)

    def table(self) -> pd.DataFrame:
        """One row per effect: ``effect,value,unit,uncertainty,identifiable,reason,n_runs``."""
        import pandas as pd

        rows = [
            {
                "effect": e.name,
                "value": e.value,
                "unit": e.unit,
                "uncertainty": e.uncertainty,
                "identifiable": e.identifiable,
                "reason": e.reason,
                "n_runs": e.n_runs,
            }
            for e in (self.effects[n] for n in EFFECT_NAMES)
        ]
        return pd.DataFrame(rows)


@dataclass(frozen=True)
class ValveFit:
    """The valve chain fitted to one active run."""

    latency_s: float
    """Delay from the logged command to the spool [s] (NaN: the log holds the spool)."""
    deadband: float
    """Spool overlap [-]."""
    pump_shortfall: float
    """Share of the lift valves' rated flow the pump does not deliver [-]."""
    rms_error_mps: float
    """RMS of the band-limited charging-rate residual at the optimum [m/s]."""
    pump_layout: str = "shared"
    """The pump layout of the fit (:data:`fieldkit.plant.field.PUMP_LAYOUTS`)."""


@dataclass(frozen=True)
class RunIdentification:
    """What one run gives (a task's picklable result)."""

    run_id: str
    controller: str
    active: bool
    """The run's valve commands are not all zero."""
    payload_kg: float = math.nan
    """Payload estimate [kg] (NaN: no pressures)."""
    payload_u_kg: float = math.nan
    """Its standard uncertainty from the pressure sensors' zero offset [kg]."""
    friction_n: float = math.nan
    """Coulomb seal friction per strut [N] (NaN: not identifiable from this run)."""
    friction_u_n: float = math.nan
    """Its random standard uncertainty (spread over blocks of the run) [N]."""
    friction_sys_n: float = math.nan
    """Its systematic standard uncertainty (the heave, pitch and roll estimates' spread) [N]."""
    valve: ValveFit | None = None
    """The valve chain's fit (None: passive run or channels missing)."""
    missing: dict[str, tuple[str, ...]] = field(default_factory=dict)
    """Per method (``payload``, ``friction``, ``valve``) the channels this run lacks."""
    valve_log: str = "command"
    """What the run's ``valve_cmd_*`` hold (:data:`fieldkit.core.run.VALVE_LOG_KEY`)."""


@dataclass(frozen=True)
class IdentifySettings:
    """The analysis bands and the valve fit's search."""

    band_lo_hz: float = 0.3
    """High-pass edge of the analysis band [Hz]: removes the static loads, the sensors'
    offsets and the settling of the inferred gas compression."""
    band_hi_hz: float = 10.0
    """Low-pass edge of the analysis band [Hz]: the body modes and the wheel hop, below the
    sensors' own bandwidths."""
    valve_band_hi_hz: float = 20.0
    """Low-pass edge of the valve fit's band [Hz]: wider than the body's, the deadband
    shows in the spool's passages through zero."""
    edge_s: float = 3.0
    """Samples this close to a run's ends are left out of every fit (filter transients) [s]."""
    latency_max_s: float = 0.1
    """Largest valve latency searched [s] (the effect's range)."""
    deadband_max: float = 0.25
    """Largest deadband searched [-]."""
    shortfall_max: float = 0.9
    """Largest pump shortfall searched [-]."""
    max_evaluations: int = 90
    """Largest number of valve-chain simulations of the Nelder-Mead search per run."""

    def __post_init__(self) -> None:
        if not 0.0 < self.band_lo_hz < min(self.band_hi_hz, self.valve_band_hi_hz):
            raise ParameterError(
                f"IdentifySettings: band {self.band_lo_hz:g}-{self.band_hi_hz:g} Hz (valve "
                f"{self.valve_band_hi_hz:g} Hz) must have 0 < band_lo_hz < band_hi_hz"
            )
        if self.max_evaluations < 10:
            raise ParameterError(
                f"IdentifySettings: max_evaluations = {self.max_evaluations} must be >= 10"
            )


# --- pieces ------------------------------------------------------------------------------
def sensor_response(sensor: AnalogSensor, f_hz: np.ndarray) -> np.ndarray:
    """Complex response [-] of the sensor's Butterworth low-pass at ``f_hz`` (1 for a
    sensor without a filter): the analog prototype the sensor simulation discretises."""
    f = np.asarray(f_hz, dtype=np.float64)
    if sensor.bandwidth_hz is None:
        return np.ones(f.shape, dtype=np.complex128)
    s = 1j * f / sensor.bandwidth_hz
    if sensor.filter_order == 1:
        return np.asarray(1.0 / (1.0 + s))
    return np.asarray(1.0 / (s * s + math.sqrt(2.0) * s + 1.0))


def band_response(f_hz: np.ndarray, lo_hz: float, hi_hz: float) -> np.ndarray:
    """Zero-phase band [-]: 4th-order Butterworth magnitude low-pass at ``hi_hz`` times
    2nd-order high-pass at ``lo_hz``."""
    f = np.asarray(f_hz, dtype=np.float64)
    low = 1.0 / np.sqrt(1.0 + (f / hi_hz) ** 8)
    high = (f / lo_hz) ** 2 / np.sqrt(1.0 + (f / lo_hz) ** 4)
    return np.asarray(low * high)


def apply_response(x: np.ndarray, fs_hz: float, response: np.ndarray) -> np.ndarray:
    """``x`` (along axis 0) filtered by the frequency response ``response`` sampled at
    ``np.fft.rfftfreq(len(x), 1/fs_hz)`` (circular; leave the ends out of any fit)."""
    arr = np.asarray(x, dtype=np.float64)
    spec = np.fft.rfft(arr, axis=0)
    h = response if arr.ndim == 1 else response[:, None]
    return np.asarray(np.fft.irfft(spec * h, arr.shape[0], axis=0))


def payload_from_pressures(mean_pressure_pa: Sequence[float], plant: PlantParams) -> float:
    """Payload [kg] beyond ``plant``'s body mass from the four struts' mean chamber
    pressures [Pa]: ``sum(p_i) A1 / g - m_body``."""
    total = float(np.sum(np.asarray(mean_pressure_pa, dtype=np.float64)))
    return total * plant.hps.area_rodless_m2 / G_MPS2 - plant.sprayer.body_mass_kg


def gas_compression_from_force(f_dyn_n: np.ndarray, sp: Packed) -> np.ndarray:
    """Gas compression ``x_tot`` [m] at which Eq. (1)'s elastic term changes by
    ``f_dyn_n`` [N]: the inverse of :func:`fieldkit.plant.strut.gas_force_dynamic`,
    ``x = E (1 - (1 + f/F0)^(-1/r)) / F0`` (forces at or below ``-F0`` are clipped just
    above it: the gas cannot pull)."""
    f0, e, r = sp[SP_CHARGE_FORCE], sp[SP_GAS_ENERGY], sp[SP_INDEX]
    ratio = np.maximum(1.0 + np.asarray(f_dyn_n, dtype=np.float64) / f0, 1e-6)
    return np.asarray(e * (1.0 - ratio ** (-1.0 / r)) / f0)


@njit(cache=True, error_model="numpy")
def _interp_row(a: np.ndarray, pos: float, i: int) -> float:
    n = a.shape[0]
    p = min(max(pos, 0.0), n - 1.0)
    j = math.floor(p)
    j1 = min(j + 1, n - 1)
    w = p - j
    return float(a[j, i] * (1.0 - w) + a[j1, i] * w)


@njit(cache=True, error_model="numpy")
def _chain(
    s_cmd: np.ndarray,
    dt: float,
    delay_samples: float,
    tau_s: float,
    deadband: float,
    pump_flow: float,
    layout: int,
    sub: int,
    x_tot: np.ndarray,
    v_l: np.ndarray,
    f_static: np.ndarray,
    sp: Packed,
    ap: Packed,
    out: np.ndarray,
) -> None:
    n = s_cmd.shape[0]
    h = dt / sub
    decay = math.exp(-h / tau_s) if tau_s > 0.0 else 0.0
    s = np.zeros(4)
    u_prev = np.zeros(4)
    u = np.zeros(4)
    q = np.zeros(4)
    first = True
    for k in range(n):
        for i in range(4):
            out[k, i] = 0.0
        for m in range(sub):
            pos = k - 0.5 + (m + 0.5) / sub  # sub-step times centred on the sample
            demand_a = 0.0
            demand_b = 0.0
            for i in range(4):
                u[i] = _interp_row(s_cmd, pos - delay_samples, i)
                if first or tau_s == 0.0:
                    s[i] = u[i] if tau_s == 0.0 else 0.0
                else:
                    # exact response of ds/dt = (u - s)/tau to u ramping from u_prev to u
                    slope = (u[i] - u_prev[i]) * tau_s / h
                    s[i] = u[i] - slope + (s[i] - u_prev[i] + slope) * decay
                u_prev[i] = u[i]
                se = s[i] if deadband == 0.0 else spool_deadband(s[i], deadband)
                if se == 0.0:
                    q[i] = 0.0
                else:
                    xt = _interp_row(x_tot, pos, i)
                    vl = _interp_row(v_l, pos, i)
                    q[i] = port_flow(se, xt, vl, f_static[i], sp, ap)
                if pump_section(layout, i) == 0:
                    demand_a += max(q[i], 0.0)
                else:
                    demand_b += max(q[i], 0.0)
            first = False
            share_a = 1.0
            share_b = 1.0
            if pump_flow > 0.0:
                share_a = pump_flow / demand_a if demand_a > pump_flow else 1.0
                share_b = pump_flow / demand_b if demand_b > pump_flow else 1.0
            for i in range(4):
                share = share_a if pump_section(layout, i) == 0 else share_b
                qi = q[i] * share if q[i] > 0.0 else q[i]
                out[k, i] += qi / ap[AP_AREA] / sub


def valve_chain_rate(
    s_cmd: np.ndarray,
    fs_hz: float,
    plant: PlantParams,
    *,
    latency_s: float,
    deadband: float,
    pump_shortfall: float,
    x_tot_m: np.ndarray,
    v_l_mps: np.ndarray,
    f_static_n: np.ndarray,
    spool_lag: bool = True,
    pump_layout: str = "shared",
    substeps: int = 1,
) -> np.ndarray:
    """Charging rate ``dx_p/dt = Q/A1`` [m/s] (n, 4) the valve chain of
    :mod:`fieldkit.sim.engine` gives from the logged spool commands ``s_cmd`` [-1, 1]
    (n, 4) at ``fs_hz``: latency (linear interpolation between samples), the first-order
    spool lag (``spool_lag``; exact for a command linear between samples), deadband, the
    compensated flow at the measured gas compression ``x_tot_m`` [m] and compression
    velocity ``v_l_mps`` [m/s], each pump section of ``pump_layout``
    (:data:`fieldkit.plant.field.PUMP_LAYOUTS`) shared by its lift flows. Each sample is the
    mean over ``substeps`` sub-steps centred on it (the spool's passage through the
    deadband is shorter than a sample: the mean keeps its volume)."""
    sp = pack_strut(plant.hps)
    ap = pack_actuator(plant.actuator, plant.hps)
    tau = plant.actuator.spool_time_constant_s if spool_lag else 0.0
    # the flow of each axle's pump section, as the engine reads it
    fe = FieldEffects(pump_shortfall=pump_shortfall, pump_layout=pump_layout)
    fp = pack_field(fe, fs_hz, ap[AP_QMAX])
    pump = float(fp[FP_PUMP_FLOW])
    out = np.zeros(np.shape(s_cmd))
    _chain(
        np.ascontiguousarray(s_cmd, dtype=np.float64), 1.0 / fs_hz, latency_s * fs_hz, tau,
        float(deadband), pump, int(fp[FP_PUMP_LAYOUT]), int(substeps),
        np.ascontiguousarray(x_tot_m, dtype=np.float64),
        np.ascontiguousarray(v_l_mps, dtype=np.float64),
        np.ascontiguousarray(f_static_n, dtype=np.float64), tuple(sp.tolist()),
        tuple(ap.tolist()), out,
    )  # fmt: skip
    return out


# --- per-run methods ---------------------------------------------------------------------
def _missing(run: Run, prefixes: Sequence[str]) -> tuple[str, ...]:
    names = [f"{p}_{c}" for p in prefixes for c in CORNERS]
    return tuple(n for n in names if n not in run.data.columns)


def _channels(run: Run, prefix: str) -> np.ndarray:
    from fieldkit.checks.observe import channel_array

    return np.column_stack(
        [channel_array(run, f"{prefix}_{c}", gaps="interpolate") for c in CORNERS]
    )


def _is_active(run: Run) -> bool:
    cols = [f"valve_cmd_{c}" for c in CORNERS if f"valve_cmd_{c}" in run.data.columns]
    if not cols:
        return run.meta.controller != "passive"
    v = run.data[cols].to_numpy(dtype=np.float64)
    return bool(np.nanmax(np.abs(v)) > 0.0) if v.size else False


def friction_balance(
    run: Run,
    plant: PlantParams,
    sensors: SensorSet,
    settings: IdentifySettings,
) -> tuple[float, float, float]:
    """Coulomb seal friction per strut [N] from one run's rigid-body force balance, its
    random standard uncertainty [N] (the estimate's spread over :data:`FRICTION_BLOCKS`
    blocks) and its systematic one [N] (the three modes' disagreement: the model's error).

    ``plant`` carries the run's payload (:func:`~fieldkit.plant.field.with_payload`). Per
    mode (heave, pitch, roll) ``I a - sum lever (p - mean p) A1 = sum lever F_i``, ``F_i =
    Fc tanh(v_i / v_s)``; the acceleration side is passed through the pressure and
    displacement sensors' filters, the pressure side through the accelerometer's and the
    displacement sensor's, the friction regressor through the accelerometer's and the
    pressure sensor's, all through the analysis band; each mode is weighted by its
    residual's RMS.
    """
    fs = run.fs_hz
    p = _channels(run, "pressure")
    acc = _channels(run, "corner_acc")
    v = -_channels(run, "defl_vel")  # compression velocity
    n = p.shape[0]
    f = np.fft.rfftfreq(n, 1.0 / fs)
    band = band_response(f, settings.band_lo_hz, settings.band_hi_hz)
    h_p = sensor_response(sensors.pressure, f)
    h_a = sensor_response(sensors.accelerometer, f)
    h_d = sensor_response(sensors.displacement, f)
    levers = np.asarray(plant.sprayer.corner_lever_m, dtype=np.float64)
    geometry = np.column_stack([np.ones(4), levers[:, 0], levers[:, 1]])
    rigid = np.linalg.lstsq(geometry, acc.T, rcond=None)[0].T  # (n, 3): heave, pitch, roll
    area = plant.hps.area_rodless_m2
    dp = (p - p.mean(axis=0)) * area
    tanh_v = np.tanh(v / FRICTION_VELOCITY_MPS)
    s = plant.sprayer
    inertia = (s.body_mass_kg, s.pitch_inertia_kgm2, s.roll_inertia_kgm2)
    edge = round(settings.edge_s * fs)
    keep = slice(edge, n - edge)
    if keep.stop - keep.start < round(2.0 * fs):
        raise AnalysisError(
            f"run {run.meta.run_id!r}: {n / fs:.1f} s is too short for the friction balance "
            f"(needs {2 * settings.edge_s + 2.0:.0f} s)"
        )
    lhs: list[np.ndarray] = []
    rhs: list[np.ndarray] = []
    per_mode: list[float] = []
    for k in range(3):
        lev = geometry[:, k]
        left = apply_response(inertia[k] * rigid[:, k], fs, h_p * h_d * band)
        left -= apply_response(dp @ lev, fs, h_a * h_d * band)
        x = apply_response(tanh_v @ lev, fs, h_a * h_p * band)
        lk, xk = left[keep], x[keep]
        denom = float(xk @ xk)
        coef = float(xk @ lk) / denom if denom > 0.0 else 0.0
        per_mode.append(coef)
        scale = float(np.std(lk - coef * xk)) or 1.0
        lhs.append(lk / scale)
        rhs.append(xk / scale)
    xs, ls = np.concatenate(rhs), np.concatenate(lhs)
    fc = float(xs @ ls / (xs @ xs))
    # standard uncertainty from the spread of the estimate over blocks of the run (the
    # residual is coloured by the band, so the samples are not independent)
    blocks = [
        (np.concatenate([r[j] for r in rhs]), np.concatenate([lv[j] for lv in lhs]))
        for j in (np.array_split(np.arange(len(rhs[0])), FRICTION_BLOCKS))
    ]
    per_block = [float(bx @ bl / (bx @ bx)) for bx, bl in blocks if float(bx @ bx) > 0.0]
    u_blocks = float(np.std(per_block, ddof=1)) / math.sqrt(len(per_block))
    # the three modes see the same friction: their disagreement is the model's own error
    u_modes = float(np.std(per_mode, ddof=1)) / math.sqrt(len(per_mode))
    return fc, u_blocks, u_modes


@njit(cache=True, error_model="numpy")
def _orifice_compression(
    force_n: np.ndarray, rate0: np.ndarray, dt: float, sp: Packed
) -> np.ndarray:
    """``x_tot`` (n, 4) with ``gas(x_tot) + c2 xdot |xdot| = force_n``, by the implicit
    midpoint rule (second order: no half-step lag) from the start at the rate ``rate0``
    (4,) [m/s] (``gas(x_tot[0]) = force_n[0] - c2 rate0 |rate0|``);
    each step's root by a Newton iteration kept inside a bisection bracket (the left side
    rises with ``x_tot``)."""
    n = force_n.shape[0]
    out = np.zeros(force_n.shape)
    f0, e, r = sp[SP_CHARGE_FORCE], sp[SP_GAS_ENERGY], sp[SP_INDEX]
    x_hi_gas = 0.999 * e / f0  # the gas volume stays positive
    for i in range(force_n.shape[1]):
        c20 = sp[SP_C2_COMP] if rate0[i] >= 0.0 else sp[SP_C2_EXT]
        ratio = max(1.0 + (force_n[0, i] - c20 * rate0[i] * abs(rate0[i])) / f0, 1e-6)
        x = min(e * (1.0 - ratio ** (-1.0 / r)) / f0, x_hi_gas)
        out[0, i] = x
        for k in range(1, n):
            target = 0.5 * (force_n[k, i] + force_n[k - 1, i])
            # safeguarded Newton on the increasing residual, bracketed by bisection
            lo, hi = -x_hi_gas, x_hi_gas
            y = x
            for _ in range(_ORIFICE_ITERATIONS):
                rate = (y - x) / dt
                c2 = sp[SP_C2_COMP] if rate >= 0.0 else sp[SP_C2_EXT]
                xm = 0.5 * (y + x)
                g = gas_force_dynamic(xm, sp)
                res = g + c2 * rate * abs(rate) - target
                if res > 0.0:
                    hi = y
                else:
                    lo = y
                # d/dy: half the gas stiffness at xm plus the orifice's 2 c2 |rate| / dt
                ratio = (f0 + g) / f0
                k_gas = r * f0 * ratio * f0 / (e - f0 * xm)
                slope = 0.5 * k_gas + 2.0 * c2 * abs(rate) / dt
                y_new = y - res / slope if slope > 0.0 else 0.5 * (lo + hi)
                if not (lo < y_new < hi):
                    y_new = 0.5 * (lo + hi)
                if abs(y_new - y) < 1e-12:
                    y = y_new
                    break
                y = y_new
            x = y
            out[k, i] = x
    return out


def measured_charge(
    run: Run, plant: PlantParams, p_pa: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Charged oil ``x_p`` [m], gas compression ``x_tot`` [m], compression velocity
    ``v_l`` [m/s] and static strut loads [N] (each corner's mean pressure times ``A1``)
    of one run, from its pressures ``p_pa`` (n, 4) and deflections.

    The chamber pressure is Eq. (1) at the gas compression ``x_tot = x_L + x_p`` with the
    orifices passing the gas volume's own rate when the oil is charged through the
    cylinder (``p A1 - F0 = gas(x_tot) + c2 xdot_tot |xdot_tot|``, integrated for
    ``x_tot`` by :func:`_orifice_compression`), or the piston's rate when it is charged at
    the accumulator (``gas(x_tot) = p A1 - F0 - c2 v_L |v_L|``, inverted in closed form by
    :func:`gas_compression_from_force`).
    """
    fs = run.fs_hz
    sp = pack_strut(plant.hps)
    ap = pack_actuator(plant.actuator, plant.hps)
    area = plant.hps.area_rodless_m2
    x_l = -_channels(run, "defl")
    v_l = -_channels(run, "defl_vel")
    f_static = p_pa.mean(axis=0) * area
    force = p_pa * area - f_static
    if np.any(np.abs(x_l) > plant.hps.travel_m):
        force -= np.vectorize(lambda x: end_stop_force(x, sp))(x_l)
    if ap[AP_LAM] != 0.0:
        # the start at rest through the orifices (under control the charged oil cancels
        # much of the piston's flow, so its rate is no better a guess); the start's
        # transient settles within the fits' edge IdentifySettings.edge_s
        x_tot = _orifice_compression(
            np.ascontiguousarray(force), np.zeros(4), 1.0 / fs, tuple(sp.tolist())
        )
    else:
        losses = np.vectorize(lambda v: damper_force(v, sp))(v_l)
        x_tot = gas_compression_from_force(force - losses, sp)
    return x_tot - x_l, x_tot, v_l, f_static


def fit_valve_chain(
    s_cmd: np.ndarray,
    fs_hz: float,
    plant: PlantParams,
    x_p_m: np.ndarray,
    x_tot_m: np.ndarray,
    v_l_mps: np.ndarray,
    f_static_n: np.ndarray,
    settings: IdentifySettings,
    *,
    command_log: bool = True,
    sensors: SensorSet | None = None,
    hold_s: float = 0.0,
    pump_layout: str | None = None,
) -> ValveFit:
    """Fit (latency, deadband, pump shortfall) so the valve chain's charging rate matches
    the rate of the measured ``x_p_m`` (n, 4) [m] in the analysis band (least squares): a
    coarse grid over latency and shortfall, then Nelder-Mead over all three. The vehicle
    computer holds each command for its control period ``hold_s`` [s], which delays it by
    half that beyond the latency. The pump layout is ``pump_layout`` when given, else the
    one of :data:`~fieldkit.plant.field.PUMP_LAYOUTS` whose coarse optimum is lowest.
    Without a command log
    (``command_log`` False: ``s_cmd`` is the spool opening) latency and spool lag are not
    part of the chain and the latency comes back NaN."""
    n = x_p_m.shape[0]
    f = np.fft.rfftfreq(n, 1.0 / fs_hz)
    band = band_response(f, settings.band_lo_hz, settings.valve_band_hi_hz)
    # x_p = x_tot - x_L: x_tot seen through the pressure sensor, x_L through the
    # displacement sensor; each side takes the other's filter, the model both
    sset = sensors or sensor_set("table5")
    h_p = sensor_response(sset.pressure, f)
    h_d = sensor_response(sset.displacement, f)
    x_l = x_tot_m - x_p_m
    rate = band * (2j * np.pi * f)
    target_full = apply_response(x_tot_m, fs_hz, rate * h_d)
    target_full -= apply_response(x_l, fs_hz, rate * h_p)
    # the chain at CHAIN_RATE_FACTOR x the band's edge at least
    step = max(1, int(fs_hz // (CHAIN_RATE_FACTOR * settings.valve_band_hi_hz)))
    fs_d = fs_hz / step
    s_d = np.ascontiguousarray(s_cmd[::step])
    x_tot_d = np.ascontiguousarray(x_tot_m[::step])
    v_l_d = np.ascontiguousarray(v_l_mps[::step])
    n_d = s_d.shape[0]
    f_d = np.fft.rfftfreq(n_d, 1.0 / fs_d)
    model_band = (
        band_response(f_d, settings.band_lo_hz, settings.valve_band_hi_hz)
        * sensor_response(sset.pressure, f_d)
        * sensor_response(sset.displacement, f_d)
    )
    edge = round(settings.edge_s * fs_d)
    keep = slice(edge, n_d - edge)
    target = target_full[::step][keep]
    cache: dict[tuple[float, float, float, str], float] = {}
    layout = PUMP_LAYOUTS[0]

    def cost(lat: float, dead: float, short: float) -> float:
        key = (round(lat, 9), round(dead, 9), round(short, 9), layout if short > 0.0 else "")
        if key not in cache:
            model = valve_chain_rate(
                s_d, fs_d, plant, latency_s=lat + 0.5 * hold_s if command_log else 0.0,
                deadband=dead, pump_shortfall=short,
                x_tot_m=x_tot_d, v_l_mps=v_l_d, f_static_n=f_static_n, spool_lag=command_log,
                pump_layout=layout,
            )  # fmt: skip
            r = apply_response(model, fs_d, model_band)[keep] - target
            cache[key] = float(np.mean(r * r))
        return cache[key]

    from scipy.optimize import minimize

    lat_hi = settings.latency_max_s if command_log else 0.0
    lat_lo = -LATENCY_MARGIN_S if command_log else 0.0
    bounds = [(lat_lo, lat_hi), (0.0, settings.deadband_max), (0.0, settings.shortfall_max)]
    # a coarse grid over latency and shortfall (the deadband's cost is the flattest) ...
    lat_grid = np.linspace(0.0, lat_hi, 5) if command_log else np.zeros(1)
    short_grid = np.linspace(0.0, settings.shortfall_max, 5)
    dead0 = 0.2 * settings.deadband_max
    layouts = PUMP_LAYOUTS if pump_layout is None else (pump_layout,)
    starts: list[tuple[float, str, tuple[float, float, float]]] = []
    for name in layouts:  # the layout whose coarse optimum is lowest
        layout = name
        th0 = min(
            ((float(a), dead0, float(c)) for a in lat_grid for c in short_grid),
            key=lambda th: cost(*th),
        )
        starts.append((cost(*th0), name, th0))
    _, layout, start = min(starts, key=lambda c: c[0])
    # ... then Nelder-Mead in units of each parameter's range
    scale = np.array([hi - lo if hi > lo else 1.0 for lo, hi in bounds])

    def scaled(z: np.ndarray) -> float:
        th = np.clip(z * scale, [b[0] for b in bounds], [b[1] for b in bounds])
        return cost(float(th[0]), float(th[1]), float(th[2]))

    z0 = np.asarray(start) / scale
    simplex = np.vstack([z0] + [z0 + SIMPLEX_STEP * np.eye(3)[j] for j in range(3)])
    res = minimize(
        scaled, z0, method="Nelder-Mead",
        options={"xatol": SIMPLEX_TOLERANCE, "fatol": 1e-6 * cost(*start),
                 "maxfev": settings.max_evaluations, "initial_simplex": simplex},
    )  # fmt: skip
    best = np.clip(res.x * scale, [b[0] for b in bounds], [b[1] for b in bounds])
    theta = [float(best[0]), float(best[1]), float(best[2])]
    # the pump shortfall only shows where the lift demand exceeds the pump: a value that
    # explains less than SHORTFALL_EVIDENCE of the residual is no evidence of one
    if cost(theta[0], theta[1], 0.0) <= cost(*theta) * (1.0 + SHORTFALL_EVIDENCE):
        theta[2] = 0.0
    rms = math.sqrt(cost(*theta))
    return ValveFit(
        latency_s=theta[0] if command_log else math.nan,
        deadband=theta[1],
        pump_shortfall=theta[2],
        pump_layout=layout,
        rms_error_mps=rms,
    )


# --- the per-run task --------------------------------------------------------------------
@dataclass(frozen=True)
class IdentifyItem:
    """One stored run and what its identification needs (a task's picklable argument)."""

    store_root: str
    run_id: str
    plant: PlantParams
    sensors: str
    settings: IdentifySettings


def identify_run(
    run: Run,
    plant: PlantParams,
    *,
    sensors: SensorSet | None = None,
    settings: IdentifySettings | None = None,
) -> RunIdentification:
    """Every per-run estimate of one run (:class:`RunIdentification`); a method whose
    channels the run lacks is skipped and the channels recorded in ``missing``."""
    sset = sensors or sensor_set("table5")
    cfg = settings or IdentifySettings()
    missing: dict[str, tuple[str, ...]] = {}
    active = _is_active(run)
    log = str(run.meta.extra.get(VALVE_LOG_KEY, "spool"))
    out = RunIdentification(run.meta.run_id, run.meta.controller, active, valve_log=log)
    miss = _missing(run, ("pressure",))
    if miss:
        missing["payload"] = miss
        missing["friction"] = miss
        if active:
            missing["valve"] = miss + _missing(run, ("valve_cmd", "defl", "defl_vel"))
        return replace(out, missing=missing)
    p = _channels(run, "pressure")
    payload = payload_from_pressures(p.mean(axis=0), plant)
    area = plant.hps.area_rodless_m2
    u_payload = 2.0 * sset.pressure.bias_sigma * area / G_MPS2  # four offsets in quadrature
    out = replace(out, payload_kg=payload, payload_u_kg=u_payload)
    loaded = with_payload(plant, payload)
    miss = _missing(run, ("corner_acc", "defl_vel"))
    friction, u_friction, u_sys = math.nan, math.nan, math.nan
    if miss:
        missing["friction"] = miss
    else:
        friction, u_friction, u_sys = friction_balance(run, loaded, sset, cfg)
    valve: ValveFit | None = None
    if active:
        miss = _missing(run, ("valve_cmd", "defl", "defl_vel"))
        if miss:
            missing["valve"] = miss
        else:
            x_p, x_tot, v_l, f_static = measured_charge(run, loaded, p)
            s_cmd = np.clip(_channels(run, "valve_cmd") / loaded.actuator.max_voltage_v, -1, 1)
            valve = fit_valve_chain(
                s_cmd, run.fs_hz, loaded, x_p, x_tot, v_l, f_static, cfg,
                command_log=log == "command", sensors=sset,
                hold_s=control_period_s(
                    run.meta.controller, str(run.meta.extra.get("actuator", "valve")), plant
                ),
            )  # fmt: skip
    return replace(
        out, friction_n=friction, friction_u_n=u_friction, friction_sys_n=u_sys, valve=valve,
        missing=missing,
    )  # fmt: skip


def identify_task(item: IdentifyItem) -> RunIdentification:
    """:func:`identify_run` on one stored run (the task of :func:`identify_effects`)."""
    run = worker_store(item.store_root).get(item.run_id)
    return identify_run(run, item.plant, sensors=sensor_set(item.sensors), settings=item.settings)


# --- the campaign ------------------------------------------------------------------------
def _mean_u(
    values: Sequence[float], resolution: float = 0.0, systematic: float = 0.0
) -> tuple[float, float]:
    """Mean and standard uncertainty of ``values``: their standard error, with
    ``resolution`` (the per-run estimate's own random uncertainty) standing in for the
    spread of a single value and bounding it below, and ``systematic`` (common to every
    run, so not reduced by their number) in quadrature."""
    x = np.asarray(values, dtype=np.float64)
    n = x.size
    mean = float(np.mean(x))
    spread = float(np.std(x, ddof=1)) if n > 1 else 0.0
    per_run = max(spread, resolution)
    return mean, math.hypot(per_run / math.sqrt(n), systematic)


def _not_identifiable(name: str, reason: str, n_runs: int = 0) -> EffectEstimate:
    return EffectEstimate(name, math.nan, effect_info(name).unit, math.nan, False, reason, n_runs)


def _missing_reason(
    name: str, method: str, runs: Sequence[RunIdentification], kind: str
) -> str | None:
    """The reason an effect is not identifiable when some of its runs lack channels."""
    lacking = [r for r in runs if method in r.missing]
    if not lacking:
        return None
    prefixes = sorted({c.rsplit("_", 1)[0] for r in lacking for c in r.missing[method]})
    chans = ", ".join(f"{p}_*" for p in prefixes)
    ids = ", ".join(r.run_id for r in lacking[:3]) + (" ..." if len(lacking) > 3 else "")
    return (
        f"{name}: no {chans} channel in {len(lacking)} of {len(runs)} {kind}runs ({ids}); "
        "cannot identify"
    )


def combine(runs: Sequence[RunIdentification], skipped: Sequence[str] = ()) -> IdentifiedVehicle:
    """The campaign's :class:`IdentifiedVehicle` from its per-run estimates."""
    effects: dict[str, EffectEstimate] = {}
    n_all = len(runs)
    skip_note = f"; {len(skipped)} unusable runs skipped" if skipped else ""
    if n_all == 0:
        why = f"no usable run to identify from{skip_note}"
        for name in EFFECT_NAMES:
            effects[name] = _not_identifiable(name, why)
        return IdentifiedVehicle(effects, {}, (), tuple(skipped))
    # payload
    reason = _missing_reason("payload", "payload", runs, "")
    with_p = [r for r in runs if math.isfinite(r.payload_kg)]
    if with_p and reason is None:
        mean, u = _mean_u([r.payload_kg for r in with_p], max(r.payload_u_kg for r in with_p))
        effects["payload"] = EffectEstimate(
            "payload", mean, "kg", u, True,
            "static strut pressures: sum(mean p_i) A1 / g - design body mass, mean over runs"
            + skip_note, len(with_p),
        )  # fmt: skip
    else:
        effects["payload"] = _not_identifiable("payload", reason or "no pressures", 0)
    # seal friction
    reason = _missing_reason("seal_friction", "friction", runs, "")
    with_f = [r for r in runs if math.isfinite(r.friction_n)]
    if with_f and reason is None:
        mean, u = _mean_u(
            [r.friction_n for r in with_f],
            float(np.mean([r.friction_u_n for r in with_f])),
            float(np.mean([r.friction_sys_n for r in with_f])),
        )
        effects["seal_friction"] = EffectEstimate(
            "seal_friction", mean, "N", u, True,
            "rigid-body balance of heave, pitch and roll (corner accelerometers against the "
            "strut pressures), least squares on Fc tanh(v/v_s), mean over runs" + skip_note,
            len(with_f),
        )  # fmt: skip
    else:
        effects["seal_friction"] = _not_identifiable(
            "seal_friction", reason or "no run carries the force balance's channels"
        )
    effects["seal_viscous"] = _not_identifiable(
        "seal_viscous",
        "seal_viscous: not separable from the Coulomb part: the strut velocity is "
        "differentiated from the displacement sensor with an error of the order of the "
        "Coulomb law's smoothing width, so Fc tanh(v/v_s) and c v trade off in the fit; "
        "the friction is reported as its Coulomb part",
        len(with_f),
    )
    effects["tyre_stiffness"] = _not_identifiable(
        "tyre_stiffness",
        "tyre_stiffness: the tyre force needs the road under the wheels or wheel-side "
        "accelerometers, which the recordings do not carry; not identified",
    )
    # valve effects
    active = [r for r in runs if r.active]
    valve_names = (("valve_deadband", "deadband"), ("valve_latency", "latency_s"),
                   ("pump_shortfall", "pump_shortfall"))  # fmt: skip
    if not active:
        for name, _ in valve_names:
            effects[name] = _not_identifiable(
                name,
                f"{name}: no active run (all {n_all} runs have zero valve command); "
                "cannot identify",
            )
    else:
        for name, attr in valve_names:
            reason = _missing_reason(name, "valve", active, "active ")
            fits = [r.valve for r in active if r.valve is not None]
            if reason is not None or not fits:
                effects[name] = _not_identifiable(name, reason or f"{name}: no valve fit")
                continue
            if name == "valve_latency" and any(r.valve_log != "command" for r in active):
                spool = [r.run_id for r in active if r.valve_log != "command"]
                effects[name] = _not_identifiable(
                    name,
                    f"valve_latency: valve_cmd_* holds the spool opening, not the command, "
                    f"in {len(spool)} of {len(active)} active runs ({VALVE_LOG_KEY} != "
                    "'command'); cannot identify",
                )
                continue
            values = [getattr(v, attr) for v in fits]
            lo, hi = effect_info(name).range
            mean, u = _mean_u(values, SIMPLEX_TOLERANCE * (hi - lo) / math.sqrt(3.0))
            effects[name] = EffectEstimate(
                name, mean, effect_info(name).unit, u, True,
                "valve chain (logged command, latency, spool lag, deadband, compensated "
                "flow, shared pump) fitted to the charged oil from the inverted gas law, "
                "mean over active runs" + skip_note, len(fits),
            )  # fmt: skip
    per_run_payload = {r.run_id: r.payload_kg for r in with_p}
    layouts = [r.valve.pump_layout for r in active if r.valve is not None]
    layout = max(PUMP_LAYOUTS, key=layouts.count) if layouts else PUMP_LAYOUTS[0]
    est = effects["pump_shortfall"]
    if est.identifiable:
        n_same = layouts.count(layout)
        effects["pump_shortfall"] = replace(
            est, reason=f"{est.reason}; pump layout {layout!r} ({n_same} of {len(layouts)} runs)"
        )
    return IdentifiedVehicle(
        {n: effects[n] for n in EFFECT_NAMES}, per_run_payload, tuple(runs), tuple(skipped),
        layout,
    )  # fmt: skip


def identify_effects(
    store: RunStore,
    plant: PlantParams,
    *,
    run_ids: Sequence[str] | None = None,
    workers: int | None = None,
    executor: Any = None,
    sensors: str = "table5",
    settings: IdentifySettings | None = None,
) -> IdentifiedVehicle:
    """The field effects of the store's runs, identified against the design ``plant``.

    Parameters
    ----------
    store
        The run store.
    plant
        The design model (no payload, no effects): the identified values are what the
        recordings show beyond it.
    run_ids
        Runs to use (None: every stored run); runs a quality flag marks unusable are
        skipped and counted.
    workers
        Local worker processes (None: up to 2; 1: this process); ignored with ``executor``.
    executor
        A :class:`~fieldkit.core.executor.Executor` to run the per-run tasks on.
    sensors
        Sensor set (:func:`fieldkit.sensors.sensorset.sensor_set`) whose filters and
        pressure offset the methods take.
    settings
        Band and fit grids (:class:`IdentifySettings`).
    """
    cfg = settings or IdentifySettings()
    sensor_set(sensors)  # a bad name fails here, not in a worker
    metas = {m.run_id: m for m in store.runs()}
    ids = list(run_ids) if run_ids is not None else list(metas)
    unknown = [r for r in ids if r not in metas]
    if unknown:
        raise AnalysisError(
            f"store {store.root}: run {unknown[0]!r} is not in the store; pass ids of store.runs()"
        )
    usable_rows = {m.run_id for m in store.runs(usable_only=True)}
    skipped = tuple(r for r in ids if r not in usable_rows)
    use = [r for r in ids if r in usable_rows]
    root = str(store.root.absolute())
    items = [IdentifyItem(root, r, plant, sensors, cfg) for r in use]
    if executor is not None:
        results = map_runs(executor, identify_task, items)
    else:
        with executor_from_options(workers=workers, default_workers=2) as ex:
            results = map_runs(ex.for_tasks(len(items)), identify_task, items)
    return combine(results, skipped)
