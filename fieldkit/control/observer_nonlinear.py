"""Extended Kalman observer whose process model is the plant as it is (paper §2.2.1, Fig. 5).

The linear design model of :mod:`fieldkit.control.observer` (7-DOF plant + Eq. 8 road,
18 states) is extended by

* the Eq. (1) strut: the difference between the Eq. (1) force (gas spring, quadratic flow
  losses, end stops) and the linear strut of the linear model acts on each corner as a
  force, re-evaluated at the estimate every step (:mod:`observer_nonlinear_kernel`);
* the valve's oil charging (Eq. 6): under the valve four states ``x_p`` [m], the injected
  oil over the piston area, driven by the valve flow at the known spool opening, with the
  gas force at ``x_p - defl`` and the injected flow through the losses;
* the chamber pressure sensors of Table 5 (``"pressure"``): ``(F0 + F_strut) / A1`` [Pa];
* the sensors' own low-pass filters, where given (:class:`SensorFilter`): each filtered
  reading is a state of the model, so the filter's lag is predicted through, not suffered.

With the linear strut (``strut="linear"``) and no valve it is the linear Kalman filter
exactly. Offline: :meth:`NonlinearObserver.run`; in the loop the compiled
:func:`observer_nonlinear_kernel.inloop_step` (one
:func:`~observer_nonlinear_kernel.ekf_step` per tick, packed by :func:`pack_inloop`, run by
the observer-based peers of :mod:`fieldkit.control.linear`; its cost is measured in
``benchmarks/bench_observer.py``). Why an EKF and not filterpy's UKF: the EKF step costs
one ``n^3`` covariance propagation, a UKF ``2n + 1`` model evaluations and the same
propagation, and the Eq. (1) strut is smooth (C1) except at the end stops, where its
linearisation error is what the force noise covers. Model, tuning and measured Er:
``docs/control.md`` ("The nonlinear observer").
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np
import scipy.linalg

from fieldkit.control import observer_nonlinear_kernel as nk
from fieldkit.control.observer import (
    SENSORS,
    KalmanTuning,
    plant_model,
    steady_state_gain,
    van_loan,
)
from fieldkit.control.observer_kernel import N_OUT, OBS_X
from fieldkit.control.observer_result import ObserverResult
from fieldkit.core import signals as sig
from fieldkit.core.errors import AnalysisError, ControllerError, ParameterError, unknown_name
from fieldkit.plant.actuator import AP_TAU, AP_UMAX, pack_actuator
from fieldkit.plant.field import (
    FP_PUMP_FLOW,
    FP_PUMP_LAYOUT,
    FRICTION_VELOCITY_MPS,
    pack_field,
    pump_section,
)
from fieldkit.plant.params import PlantParams
from fieldkit.plant.strut import pack_strut

NONLINEAR_SENSORS: tuple[str, ...] = (*SENSORS, "pressure")
"""Sensor groups of the nonlinear observer: the linear observer's and the chamber pressures."""
STARTS = ("moving", "rest")
"""Initial covariance: the stationary state covariance (a run logged on a vehicle under
way) or ``p0_scale`` times the steady-state filter covariance (a run started at rest)."""
STRUTS = ("nonlinear", "linear")
"""Strut models: Eq. (1) with end stops, or the linear strut of the linear model."""
_N_LIN = 18
"""States of the linear design model (14 plant + 4 road)."""
_RICCATI_DT_S = 0.005
"""Nominal period counting the Riccati recursion's steps when the DARE fails [s]."""


@dataclass(frozen=True)
class SensorFilter:
    """A sensor group's low-pass (Butterworth, ``order`` 1 or 2, -3 dB at ``bandwidth_hz``).

    The recording's sensors are filtered before they are sampled (Table 5 sensors as
    :mod:`fieldkit.sensors.sensorset` models them); the observer carries the filter as
    states so it predicts through its lag.
    """

    group: str
    bandwidth_hz: float
    order: int = 1

    def __post_init__(self) -> None:
        if self.group not in NONLINEAR_SENSORS:
            raise unknown_name("sensor group", self.group, NONLINEAR_SENSORS)
        if self.order not in (1, 2):
            raise ParameterError(f"SensorFilter {self.group}: order {self.order} must be 1 or 2")
        if not (np.isfinite(self.bandwidth_hz) and self.bandwidth_hz > 0.0):
            raise ParameterError(
                f"SensorFilter {self.group}: bandwidth_hz = {self.bandwidth_hz!r} must be > 0"
            )


@dataclass(frozen=True)
class SensorBias:
    """A sensor group's per-run offset: one random-constant state per channel, prior
    standard deviation ``sigma`` [SI unit of the group], wandering by ``sigma`` over
    ``wander_s`` [s] (a slow random walk, so the filter keeps tracking it)."""

    group: str
    sigma: float
    wander_s: float = 600.0

    def __post_init__(self) -> None:
        if self.group not in NONLINEAR_SENSORS:
            raise unknown_name("sensor group", self.group, NONLINEAR_SENSORS)
        for key in ("sigma", "wander_s"):
            val = getattr(self, key)
            if not (np.isfinite(val) and val > 0.0):
                raise ParameterError(f"SensorBias {self.group}: {key} = {val!r} must be > 0")


@dataclass(frozen=True)
class NonlinearTuning:
    """Noise model and options of the nonlinear observer.

    Attributes
    ----------
    kalman
        Road, speed and sensor noise levels shared with the linear observer; its
        ``force_noise_n`` is replaced by :attr:`force_noise_n` and its ``sensors`` by the
        non-pressure groups of :attr:`sensors`.
    sensors
        Sensor groups used, from :data:`NONLINEAR_SENSORS`.
    force_noise_n
        Standard deviation per tick of the strut force the model still misses [N] (oil
        compressibility, friction, parameter spread, the residual held over the tick).
        Far below the linear filter's 2 kN because Eq. (1) itself is in the model.
    pressure_noise_pa
        Pressure sensor noise [Pa] (Table 5's 0-30 MPa sensor: 1 kPa/sqrt(Hz) over the
        sampled band plus its 0.1 % FS offset, ~30 kPa).
    flow_noise_mps
        Standard deviation per tick of the oil rate ``dx_p/dt`` the valve model misses
        [m/s] (flow gain spread, leakage, command-to-spool timing).
    strut
        ``"nonlinear"`` (Eq. 1) or ``"linear"`` (the linear model's strut: the linear
        Kalman filter).
    valve
        True: carry the valve's oil states ``x_p`` (runs under the valve actuator).
    filters
        Low-pass filters of the sensor groups (none: readings are taken as unfiltered).
    biases
        Offsets of the sensor groups estimated as states (none: offsets are noise).
    p0_scale
        Initial covariance as a multiple of the steady-state a-posteriori covariance.
    """

    kalman: KalmanTuning = field(default_factory=KalmanTuning)
    sensors: tuple[str, ...] = ("corner_acc", "gyro", "defl", "pressure")
    force_noise_n: float = 300.0
    pressure_noise_pa: float = 30e3
    flow_noise_mps: float = 0.01
    strut: str = "nonlinear"
    valve: bool = False
    filters: tuple[SensorFilter, ...] = ()
    biases: tuple[SensorBias, ...] = ()
    p0_scale: float = 1.0
    start: str = "moving"
    covariance: str = "ekf"
    max_substep_s: float = 0.001

    def __post_init__(self) -> None:
        bad = [s for s in self.sensors if s not in NONLINEAR_SENSORS]
        if bad or not [s for s in self.sensors if s != "pressure"]:
            raise ParameterError(
                f"NonlinearTuning.sensors {self.sensors!r}: unknown groups {bad} or no group "
                f"besides 'pressure'; choose from {', '.join(NONLINEAR_SENSORS)}"
            )
        if self.strut not in STRUTS:
            raise unknown_name("strut model", self.strut, STRUTS)
        if self.start not in STARTS:
            raise unknown_name("observer start", self.start, STARTS)
        if self.covariance not in nk.COV_MODES:
            raise unknown_name("covariance mode", self.covariance, list(nk.COV_MODES))
        for key in (
            "force_noise_n",
            "pressure_noise_pa",
            "flow_noise_mps",
            "p0_scale",
            "max_substep_s",
        ):
            val = getattr(self, key)
            if not (np.isfinite(val) and val > 0.0):
                raise ParameterError(f"NonlinearTuning.{key} = {val!r}: must be finite and > 0")
        named = [f.group for f in self.filters] + [b.group for b in self.biases]
        unused = [g for g in named if g not in self.sensors]
        if unused:
            raise ParameterError(
                f"NonlinearTuning.filters/biases: groups {unused} are not in sensors {self.sensors}"
            )

    @property
    def linear_tuning(self) -> KalmanTuning:
        """The :class:`KalmanTuning` of the linear part."""
        groups = tuple(s for s in self.sensors if s != "pressure")
        return replace(self.kalman, sensors=groups, force_noise_n=self.force_noise_n)


@dataclass(frozen=True)
class NonlinearModel:
    """The discretised nonlinear observer (arrays as :func:`ekf_step` reads them).

    ``ad, bd, qd`` discrete linear part and process noise; ``c, d, y0, r`` measurement rows
    ``y = C x + D (u + r(x)) + y0`` and their noise variances; ``geo_d, geo_v`` (4, n) rows
    giving each strut's deflection [m] and rate [m/s]; ``xp_idx`` the ``x_p`` states (-1:
    none); ``f0`` static strut loads [N]; ``cfg`` the kernel settings; ``sp, ap`` packed
    strut and actuator; ``h`` (19, n) output map; ``y_index`` measured slots of ``y`` and
    ``y_scale`` the unit each is filtered in (its noise standard deviation, SI);
    ``p_post`` steady-state a-posteriori covariance of the linear part; ``p0`` the initial
    covariance (:attr:`NonlinearTuning.start`).
    """

    ad: np.ndarray
    bd: np.ndarray
    ad_s: np.ndarray
    bd_s: np.ndarray
    k_ss: np.ndarray
    qd: np.ndarray
    c: np.ndarray
    d: np.ndarray
    y0: np.ndarray
    r: np.ndarray
    geo_d: np.ndarray
    geo_v: np.ndarray
    xp_idx: np.ndarray
    f0: np.ndarray
    cfg: np.ndarray
    sp: np.ndarray
    ap: np.ndarray
    h: np.ndarray
    y_index: np.ndarray
    y_scale: np.ndarray
    p_post: np.ndarray
    p0: np.ndarray
    state_names: tuple[str, ...]
    dt_s: float

    @property
    def n(self) -> int:
        """Number of states."""
        return int(self.ad.shape[0])

    @property
    def m(self) -> int:
        """Number of measurements."""
        return int(self.c.shape[0])


def build_nonlinear(plant: PlantParams, tuning: NonlinearTuning, dt_s: float) -> NonlinearModel:
    """Discretised nonlinear observer of ``plant`` at the period ``dt_s`` [s]."""
    if not (np.isfinite(dt_s) and dt_s > 0.0):
        raise ParameterError(f"observer period dt_s = {dt_s!r}: must be finite and > 0")
    ktun = tuning.linear_tuning
    lin = plant_model(plant, ktun)
    hps = plant.hps
    k_lin = hps.stiffness_npm
    c_lin = hps.linear_damping_Nspm(None)
    area = hps.area_rodless_m2
    n_xp = 4 if tuning.valve else 0
    n0 = _N_LIN + n_xp
    names = list(lin.state_names) + [f"x_p_{c}" for c in sig.CORNERS][:n_xp]
    a = np.zeros((n0, n0))
    a[:_N_LIN, :_N_LIN] = lin.a
    b = np.zeros((n0, 4))
    b[:_N_LIN] = lin.b
    g = np.zeros((n0, 12))
    g[:_N_LIN, :8] = lin.g
    qc = np.concatenate([lin.qc[:4], np.full(4, tuning.force_noise_n**2 * dt_s), np.zeros(4)])
    xp_idx = np.full(4, -1, dtype=np.int64)
    for i in range(n_xp):
        xp_idx[i] = _N_LIN + i
        a[:_N_LIN, _N_LIN + i] = k_lin * lin.b[:, i]  # the charged oil's linear gas force
        g[_N_LIN + i, 8 + i] = 1.0
        qc[8 + i] = tuning.flow_noise_mps**2 * dt_s
    geo_d = np.zeros((4, n0))
    geo_v = np.zeros((4, n0))
    geo_d[:, :_N_LIN] = lin.h[8:12]  # deflection rows of the output map
    geo_v[:, :_N_LIN] = lin.h[12:16]
    # measurement rows y = C x + D (u + r) + y0
    c_rows = np.zeros((lin.m, n0))
    c_rows[:, :_N_LIN] = lin.c
    for i in range(n_xp):
        c_rows[:, _N_LIN + i] = k_lin * lin.d[:, i]
    d_rows = lin.d.copy()
    y0 = np.zeros(lin.m)
    r_var = lin.r.copy()
    groups = [_group_of(int(i)) for i in lin.y_index]
    y_index = list(lin.y_index)
    if "pressure" in tuning.sensors:
        lin_force = k_lin * (-geo_d) - c_lin * geo_v  # linear strut force rows [N]
        for i in range(n_xp):
            lin_force[i, _N_LIN + i] += k_lin
        c_rows = np.vstack([c_rows, lin_force / area])
        d_rows = np.vstack([d_rows, np.eye(4) / area])
        y0 = np.concatenate([y0, np.asarray(plant.sprayer.static_strut_load_n) / area])
        r_var = np.concatenate([r_var, np.full(4, tuning.pressure_noise_pa**2)])
        groups += ["pressure"] * 4
        y_index += [sig.Y_PRESSURE + i for i in range(4)]
    # every measurement in units of its own noise: the filter states of pressures [Pa] and
    # deflections [m] then share one scale, and the covariance updates keep their precision
    y_scale = np.sqrt(r_var)
    c_rows = c_rows / y_scale[:, None]
    d_rows = d_rows / y_scale[:, None]
    y0 = y0 / y_scale
    a, b, g, c_rows, d_rows, names = _add_filters(
        a, b, g, c_rows, d_rows, groups, names, tuning.filters
    )
    a, b, g, qc, c_rows, names, bias_prior = _add_biases(
        a, b, g, qc, c_rows, groups, names, tuning.biases, y_scale
    )
    n = a.shape[0]
    qc_full = qc
    # road-noise feed of the unsprung accelerometers: as in the linear observer's discretise
    for j, yi in enumerate(y_index):
        if sig.Y_UNSPRUNG_ACC <= yi < sig.Y_UNSPRUNG_ACC + 4:
            feed = lin.g[10 + yi - sig.Y_UNSPRUNG_ACC, yi - sig.Y_UNSPRUNG_ACC]
            r_var[j] += feed**2 * lin.qc[yi - sig.Y_UNSPRUNG_ACC] / dt_s
    r_var = r_var / y_scale**2
    ad, bd, qd = van_loan(a, b, g, qc_full, dt_s)
    n_sub = max(1, int(np.ceil(dt_s / tuning.max_substep_s - 1e-9)))
    ad_s, bd_s, _ = van_loan(a, b, g, qc_full, dt_s / n_sub)
    p_post, k_ss = _initial_covariance(ad, c_rows, qd, r_var, tuning.sensors)
    prior = dict(bias_prior)
    for i in range(n_xp):
        prior[_N_LIN + i] = plant.actuator.max_active_displacement_m**2
    if tuning.start == "moving":
        p0 = _stationary_covariance(ad, qd, prior)
    else:
        p0 = tuning.p0_scale * p_post
    for idx, var in prior.items():
        p0[idx, :] = 0.0
        p0[:, idx] = 0.0
        p0[idx, idx] = var
    h = np.zeros((N_OUT, n))
    h[:, :_N_LIN] = lin.h
    geo_d_full = np.zeros((4, n))
    geo_v_full = np.zeros((4, n))
    geo_d_full[:, :n0] = geo_d
    geo_v_full[:, :n0] = geo_v
    cfg = np.zeros(nk.N_CFG)
    cfg[nk.CFG_K_LIN] = k_lin
    cfg[nk.CFG_C_LIN] = c_lin
    cfg[nk.CFG_NONLINEAR] = 1.0 if tuning.strut == "nonlinear" else 0.0
    cfg[nk.CFG_VALVE] = 1.0 if tuning.valve else 0.0
    cfg[nk.CFG_DT] = dt_s
    cfg[nk.CFG_N_SUB] = n_sub
    cfg[nk.CFG_COV] = nk.COV_MODES[tuning.covariance]
    fe = plant.field_effects  # the seal friction of a field vehicle (zero on the design model)
    cfg[nk.CFG_COULOMB] = fe.seal_friction_n
    cfg[nk.CFG_VISCOUS] = fe.seal_viscous_Nspm
    cfg[nk.CFG_VS] = FRICTION_VELOCITY_MPS
    cfg[nk.CFG_P_ROW] = float(lin.m) if "pressure" in tuning.sensors else -1.0
    return NonlinearModel(
        ad=np.ascontiguousarray(ad),
        bd=np.ascontiguousarray(bd),
        ad_s=np.ascontiguousarray(ad_s),
        bd_s=np.ascontiguousarray(bd_s),
        k_ss=np.ascontiguousarray(k_ss),
        qd=np.ascontiguousarray(qd),
        c=np.ascontiguousarray(c_rows),
        d=np.ascontiguousarray(d_rows),
        y0=y0,
        r=r_var,
        geo_d=geo_d_full,
        geo_v=geo_v_full,
        xp_idx=xp_idx,
        f0=np.asarray(plant.sprayer.static_strut_load_n, dtype=np.float64),
        cfg=cfg,
        sp=pack_strut(hps),
        ap=pack_actuator(plant.actuator, hps),
        h=h,
        y_index=np.asarray(y_index, dtype=np.int64),
        y_scale=y_scale,
        p_post=p_post,
        p0=p0,
        state_names=tuple(names),
        dt_s=float(dt_s),
    )


def _initial_covariance(
    ad: np.ndarray, c: np.ndarray, qd: np.ndarray, r_var: np.ndarray, sensors: tuple[str, ...]
) -> tuple[np.ndarray, np.ndarray]:
    """Steady-state a-posteriori covariance and gain of the linear part (DARE); where the
    DARE is ill-conditioned (the oil states are only weakly observable without pressures),
    those after 20 s of the Riccati recursion from ``Qd``."""
    try:
        _, k, p_post = steady_state_gain(ad, c, qd, np.diag(r_var), sensors)
        return p_post, k
    except ControllerError:
        pass
    p = qd.copy()
    k = np.zeros((ad.shape[0], c.shape[0]))
    for _ in range(int(20.0 / _RICCATI_DT_S)):
        p = ad @ p @ ad.T + qd
        s = c @ p @ c.T + np.diag(r_var)
        k = np.linalg.solve(s, c @ p).T
        p = p - k @ c @ p
        p = 0.5 * (p + p.T)
    return p, k


def _stationary_covariance(ad: np.ndarray, qd: np.ndarray, prior: dict[int, float]) -> np.ndarray:
    """Covariance of the stable states as they are on a vehicle already under way: the
    stationary solution of ``P = Ad P Ad' + Qd`` over the states not in ``prior`` (the
    random walks: oil, offsets), whose own prior is set by the caller."""
    keep = np.array([i for i in range(ad.shape[0]) if i not in prior], dtype=np.int64)
    sub = np.asarray(
        scipy.linalg.solve_discrete_lyapunov(ad[np.ix_(keep, keep)], qd[np.ix_(keep, keep)])
    )
    p0 = np.zeros_like(ad)
    p0[np.ix_(keep, keep)] = 0.5 * (sub + sub.T)
    return p0


def _group_of(y_slot: int) -> str:
    """Sensor group of a slot of the measurement vector."""
    if sig.Y_CORNER_ACC <= y_slot < sig.Y_CORNER_ACC + 4:
        return "corner_acc"
    if sig.Y_DEFL <= y_slot < sig.Y_DEFL + 4:
        return "defl"
    if sig.Y_UNSPRUNG_ACC <= y_slot < sig.Y_UNSPRUNG_ACC + 4:
        return "unsprung_acc"
    if y_slot in (sig.Y_PITCH_RATE, sig.Y_ROLL_RATE):
        return "gyro"
    if y_slot == sig.Y_BODY_ACC:
        return "body_acc"
    return "angular_acc"


def _add_filters(
    a: np.ndarray,
    b: np.ndarray,
    g: np.ndarray,
    c: np.ndarray,
    d: np.ndarray,
    groups: list[str],
    names: list[str],
    filters: tuple[SensorFilter, ...],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, list[str]]:
    """Append each filtered measurement's low-pass as states; its row then reads the filter
    output (``z`` = the unfiltered row ``C x + D u``; order 1: ``m' = w (z - m)``; order 2,
    Butterworth: ``m'' = w^2 (z - m) - sqrt(2) w m'``)."""
    by_group = {f.group: f for f in filters}
    for j, grp in enumerate(groups):
        filt = by_group.get(grp)
        if filt is None:
            continue
        w = 2.0 * np.pi * filt.bandwidth_hz
        n = a.shape[0]
        add = filt.order
        a2 = np.zeros((n + add, n + add))
        a2[:n, :n] = a
        b2 = np.zeros((n + add, b.shape[1]))
        b2[:n] = b
        g2 = np.zeros((n + add, g.shape[1]))
        g2[:n] = g
        c_row = np.concatenate([c[j], np.zeros(add)])
        d_row = d[j].copy()
        c = np.hstack([c, np.zeros((c.shape[0], add))])
        if add == 1:
            a2[n, :] = w * c_row
            a2[n, n] = -w
            b2[n] = w * d_row
        else:
            a2[n, n + 1] = 1.0
            a2[n + 1, :] = w * w * c_row
            a2[n + 1, n] = -w * w
            a2[n + 1, n + 1] = -np.sqrt(2.0) * w
            b2[n + 1] = w * w * d_row
        c[j] = 0.0
        c[j, n] = 1.0
        d[j] = 0.0
        names = [*names, *(f"filter_{grp}_{j}_{q}" for q in range(add))]
        a, b, g = a2, b2, g2
    return a, b, g, c, d, names


def _add_biases(
    a: np.ndarray,
    b: np.ndarray,
    g: np.ndarray,
    qc: np.ndarray,
    c: np.ndarray,
    groups: list[str],
    names: list[str],
    biases: tuple[SensorBias, ...],
    y_scale: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, list[str], dict[int, float]]:
    """Append one offset state per biased measurement (read additively by its row, a random
    walk of intensity ``sigma^2 / wander_s``), in the unit ``y_scale`` of its row; returns
    the prior variance per new state."""
    by_group = {bb.group: bb for bb in biases}
    rows = [j for j, grp in enumerate(groups) if grp in by_group]
    if not rows:
        return a, b, g, qc, c, names, {}
    n = a.shape[0]
    k = len(rows)
    a2 = np.zeros((n + k, n + k))
    a2[:n, :n] = a
    b2 = np.vstack([b, np.zeros((k, b.shape[1]))])
    g2 = np.zeros((n + k, g.shape[1] + k))
    g2[:n, : g.shape[1]] = g
    qc2 = np.concatenate([qc, np.zeros(k)])
    c2 = np.hstack([c, np.zeros((c.shape[0], k))])
    prior: dict[int, float] = {}
    for q, j in enumerate(rows):
        bias = by_group[groups[j]]
        g2[n + q, g.shape[1] + q] = 1.0
        sigma = bias.sigma / y_scale[j]
        qc2[g.shape[1] + q] = sigma**2 / bias.wander_s
        c2[j, n + q] = 1.0
        prior[n + q] = sigma**2
        names = [*names, f"bias_{groups[j]}_{j}"]
    return a2, b2, g2, qc2, c2, names, prior


def inloop_tuning(kalman: KalmanTuning, actuator: str) -> NonlinearTuning:
    """The nonlinear observer a controller runs in the loop: ``kalman``'s road, speed and
    sensor noise, every strut sensor the engine's measurement vector carries (strut-top
    accelerometers, gyros, deflections, chamber pressures), the valve's oil states under
    ``actuator == "valve"``, unfiltered and unbiased readings (the engine's are)."""
    if actuator not in sig.ACTUATORS:
        raise unknown_name("actuator", actuator, sig.ACTUATORS)
    return NonlinearTuning(kalman=kalman, valve=actuator == "valve", start="rest", p0_scale=1.0)


def pack_inloop(model: NonlinearModel) -> np.ndarray:
    """The packed parameters of ``model`` for the compiled in-loop step
    (:func:`observer_nonlinear_kernel.inloop_step`, layout ``IL_*`` there)."""
    n, m = model.n, model.m
    parts = [
        np.array([float(n), float(m)]),
        model.cfg,
        model.y_index.astype(np.float64),
        model.y_scale,
        model.ad,
        model.bd,
        model.ad_s,
        model.bd_s,
        model.qd,
        model.c,
        model.d,
        model.y0,
        model.r,
        model.k_ss,
        model.geo_d,
        model.geo_v,
        model.xp_idx.astype(np.float64),
        model.f0,
        model.sp,
        model.ap,
        model.h,
    ]
    out = np.ascontiguousarray(np.concatenate([np.ravel(a) for a in parts]), dtype=np.float64)
    if out.size != nk.inloop_packed_size(n, m):  # pragma: no cover - layout guard
        raise ControllerError(
            f"in-loop observer packs {out.size} values, its layout needs "
            f"{nk.inloop_packed_size(n, m)}; fieldkit.control.observer_nonlinear_kernel and "
            "pack_inloop disagree"
        )
    return out


def inloop_initial_state(model: NonlinearModel) -> np.ndarray:
    """The in-loop filter's slice of the controller state at the start of a run: the
    estimate at the static equilibrium the engine starts from (zero), the covariance the
    converged one of the linear part (``p_post``), the spool closed."""
    n, m = model.n, model.m
    out = np.zeros(nk.inloop_state_size(n, m))
    at = OBS_X + n
    out[at : at + n * n] = np.ascontiguousarray(model.p_post).ravel()
    return out


def spool_from_command(command_v: np.ndarray, plant: PlantParams, dt_s: float) -> np.ndarray:
    """Effective spool openings [-1, 1] (N, 4) from logged valve commands [V] (N, 4): the
    command over the full-scale voltage, delayed by the plant's valve latency (linear
    between samples), through the spool's first-order lag (exact for a held command), the
    spool's deadband, and scaled where a pump section's lift demand exceeds its flow
    (``plant.field_effects``, :mod:`fieldkit.plant.field`; the compensated flow is
    proportional to the opening, so scaling the opening scales the flow). With no field
    effects: the lagged command."""
    ap = pack_actuator(plant.actuator, plant.hps)
    fe = plant.field_effects
    cmd = np.clip(np.asarray(command_v, dtype=np.float64) / ap[AP_UMAX], -1.0, 1.0)
    if fe.valve_latency_s > 0.0 and cmd.shape[0] > 0:
        k = np.arange(cmd.shape[0], dtype=np.float64) - fe.valve_latency_s / dt_s
        cmd = np.column_stack(
            [np.interp(k, np.arange(cmd.shape[0]), cmd[:, i], left=0.0) for i in range(4)]
        )
    decay = float(np.exp(-dt_s / ap[AP_TAU]))
    out: np.ndarray = np.empty_like(cmd)
    s = np.zeros(cmd.shape[1])
    for k_ in range(cmd.shape[0]):
        s = cmd[k_] + (s - cmd[k_]) * decay
        out[k_] = s
    if fe.valve_deadband > 0.0:
        d = fe.valve_deadband
        out = np.sign(out) * np.clip(np.abs(out) - d, 0.0, None) / (1.0 - d)
    if fe.pump_shortfall > 0.0:
        fp = pack_field(fe, 1.0 / dt_s, plant.actuator.max_flow_m3ps)
        cap = fp[FP_PUMP_FLOW] / plant.actuator.max_flow_m3ps  # in valve openings
        layout = int(fp[FP_PUMP_LAYOUT])
        section = np.array([pump_section(layout, i) for i in range(4)])
        lift = np.clip(out, 0.0, None)
        for sec in (0, 1):
            cols = section == sec
            if not cols.any():
                continue
            demand = lift[:, cols].sum(axis=1)
            share = np.where(demand > cap, cap / np.where(demand > 0.0, demand, 1.0), 1.0)
            sub = out[:, cols]
            out[:, cols] = np.where(sub > 0.0, sub * share[:, None], sub)
    return out


class NonlinearObserver:
    """The extended Kalman observer of one plant (offline; :func:`ekf_step` in the loop).

    Parameters
    ----------
    plant
        Plant parameters (Eq. 1 strut, actuator, body).
    tuning
        Noise model and options.
    dt_s
        Sample period of the data it will filter [s].
    """

    def __init__(self, plant: PlantParams, tuning: NonlinearTuning, dt_s: float) -> None:
        self.tuning = tuning
        self.model = build_nonlinear(plant, tuning, dt_s)

    def describe(self) -> dict[str, Any]:
        """JSON-able description (tuning and dimensions)."""
        tun = asdict(self.tuning)
        return {
            "tuning": tun,
            "dt_s": self.model.dt_s,
            "n_states": self.model.n,
            "measurements": [int(i) for i in self.model.y_index],
            "filter": f"extended Kalman ({self.tuning.strut} strut)",
        }

    def run(
        self,
        y: np.ndarray,
        u: np.ndarray | None = None,
        spool: np.ndarray | None = None,
        *,
        truth: np.ndarray | None = None,
        t0_s: float = 0.0,
    ) -> ObserverResult:
        """Filter a record of measurements.

        Parameters
        ----------
        y
            (N, signals.N_Y) measurement vectors at the observer period [SI]; a NaN
            reading is missing (no update from it at that sample).
        u
            (N, 4) known active force held over the period ending at each sample [N]
            (the ideal actuator); zeros when None.
        spool
            (N, 4) valve spool openings [-1, 1] over the same periods (under the valve,
            :func:`spool_from_command`); zeros when None.
        truth
            Optional (N, 19) true outputs, kept in the result for Er.
        t0_s
            Time of the first sample [s].
        """
        mdl = self.model
        y = np.asarray(y, dtype=np.float64)
        if y.ndim != 2 or y.shape[1] != sig.N_Y:
            raise AnalysisError(
                f"observer input y has shape {y.shape}; expected (N, {sig.N_Y}) in the "
                "layout of fieldkit.core.signals"
            )
        n_samples = y.shape[0]
        uu = _inputs(u, n_samples, "force u")
        ss = _inputs(spool, n_samples, "spool")
        ysel = np.ascontiguousarray(y[:, mdl.y_index] / mdl.y_scale)
        if np.isinf(ysel).any() or not (np.all(np.isfinite(uu)) and np.all(np.isfinite(ss))):
            raise AnalysisError(
                "observer input holds inf, or NaN in a force or spool; fill or drop those "
                "samples (a NaN reading is taken as missing)"
            )
        x = np.zeros(mdl.n)
        p = mdl.p0.copy()
        out = np.empty((n_samples, N_OUT))
        work = nk.empty_work(mdl.n, mdl.m, 4)
        status = nk.ekf_run(
            x, p, ysel, uu, ss, mdl.ad, mdl.bd, mdl.ad_s, mdl.bd_s, mdl.qd, mdl.c, mdl.d,
            mdl.y0, mdl.r, mdl.k_ss, mdl.geo_d, mdl.geo_v, mdl.xp_idx, mdl.f0, mdl.cfg,
            mdl.sp, mdl.ap, mdl.h, out, work,
        )  # fmt: skip
        if status >= 0:
            raise AnalysisError(
                f"nonlinear observer diverged at sample {status}; check the sensor channels "
                "and the noise levels of NonlinearTuning"
            )
        t_s = t0_s + mdl.dt_s * np.arange(n_samples)
        return ObserverResult(t_s, out, truth, self.describe())


def _inputs(arr: np.ndarray | None, n_samples: int, what: str) -> np.ndarray:
    if arr is None:
        return np.zeros((n_samples, 4))
    out = np.ascontiguousarray(arr, dtype=np.float64)
    if out.shape != (n_samples, 4):
        raise AnalysisError(f"observer {what} has shape {out.shape}; expected ({n_samples}, 4)")
    return out
