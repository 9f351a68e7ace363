"""The compiled simulation engine: 7-DOF sprayer (Eqs. 2-5), HPS struts (Eq. 1), actuator
(Eq. 6, :mod:`fieldkit.plant.actuator`) and a controller, stepped in one numba-compiled loop.

:func:`simulate` integrates the plant by fixed-step RK4 at ``fs_hz`` (1 kHz default) with
the controller's kernel called at its own rate inside the loop, tyre lift-off, the
cylinder's end stops and, under the valve, the four active displacements ``x_p`` [m] as
extra states; it returns a :class:`fieldkit.sim.result.SimulationResult`. The equations and
the choice of integrator: ``docs/sim.md`` ("The engine")."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit

from fieldkit.control import kernels
from fieldkit.control.base import Controller, Passive
from fieldkit.control.kernels import control_step
from fieldkit.core.errors import FieldkitError, ParameterError, SimulationError
from fieldkit.core.numba_cache import CacheGuard
from fieldkit.core.signals import (
    N_D,
    N_Y,
    Y_BODY_ACC,
    Y_CORNER_ACC,
    Y_DEFL,
    Y_PITCH_ACC,
    Y_PITCH_RATE,
    Y_PRESSURE,
    Y_ROLL_ACC,
    Y_ROLL_RATE,
    Y_SPEED,
    Y_UNSPRUNG_ACC,
)
from fieldkit.plant.actuator import (
    ACT_IDEAL,
    AP_AREA,
    AP_LAM,
    AP_UMAX,
    actuator_kind,
    driver_command,
    pack_actuator,
    port_flow,
    port_pressure,
    spool_step,
)
from fieldkit.plant.field import (
    FP_COULOMB,
    FP_DEADBAND,
    FP_DELAY_STEPS,
    FP_PUMP_FLOW,
    FP_PUMP_LAYOUT,
    FP_VISCOUS,
    FP_VS,
    pack_field,
    pump_section,
    seal_friction,
    spool_deadband,
)
from fieldkit.plant.params import PlantParams
from fieldkit.plant.road.inputs import WheelInputs
from fieldkit.plant.strut import (
    Packed,
    damper_force,
    end_stop_force,
    gas_force_dynamic,
    pack_strut,
    strut_force_dynamic,
)
from fieldkit.sim.result import SimulationResult

# layout of the packed body parameter vector
BP_M, BP_JP, BP_JR, BP_MU, BP_KT, BP_CT, BP_A1 = 0, 1, 2, 3, 4, 5, 6
BP_P = 7  # 4 pitch levers [m]
BP_R = 11  # 4 roll levers [m]
BP_T0 = 15  # 4 static tyre loads [N]
BP_F0 = 19  # 4 static strut loads [N]
N_BP = 23

# indices into the per-evaluation force scratch array (rows of corner quantities)
# strut, tyre, active force; defl rate; valve flow; seal friction
_FS, _FT, _FA, _DR, _FQ, _FF = 0, 1, 2, 3, 4, 5
N_FRC = 6
N_X = 18
"""Length of the integrated state: the 14 of ``STATE_NAMES`` and the four ``x_p`` [m]."""


def pack_body(plant: PlantParams) -> np.ndarray:
    """Pack the sprayer parameters into the float64 vector the compiled loop reads."""
    s = plant.sprayer
    bp = np.zeros(N_BP)
    bp[BP_M], bp[BP_JP], bp[BP_JR] = s.body_mass_kg, s.pitch_inertia_kgm2, s.roll_inertia_kgm2
    bp[BP_MU], bp[BP_KT], bp[BP_CT] = s.unsprung_mass_kg, s.tyre_stiffness_npm, s.tyre_damping_Nspm
    bp[BP_A1] = plant.hps.area_rodless_m2
    for i, (p, r) in enumerate(s.corner_lever_m):
        bp[BP_P + i], bp[BP_R + i] = p, r
    bp[BP_T0 : BP_T0 + 4] = s.static_tyre_load_n
    bp[BP_F0 : BP_F0 + 4] = s.static_strut_load_n
    return bp


# inline="always": inlined into _run at the numba level (a call per RK4 stage is a large
# share of the loop's time); still callable on its own (tests)
# No value-changing fastmath: a fresh compile and numba's cache must give the same bits.
@njit(
    cache=True,
    error_model="numpy",
    fastmath=False,
    inline="always",
)
def _deriv(
    x: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    k: int,
    w: float,
    act_kind: int,
    f_cmd: np.ndarray,
    s: np.ndarray,
    bp: Packed,
    sp: Packed,
    ap: Packed,
    fp: Packed,
    xdot: np.ndarray,
    frc: np.ndarray,
) -> None:
    """Right-hand side of the 7-DOF plant and the valve displacements at ``t_k + w*dt``;
    fills ``xdot`` (N_X) and ``frc`` (N_FRC, 4). ``x`` holds the N_X states. The road height
    is interpolated between samples ``k`` and ``k+1`` (``w`` in [0, 1]); its rate is the
    slope ``qd[k]`` of that interval. ``fp`` holds the field effects
    (:mod:`fieldkit.plant.field`): seal friction, the spool's deadband and the pump, whose
    sections' flow their lift valves share (each lift flow scaled by
    ``min(1, Q_section / the section's lift demand)``)."""
    k1 = min(k + 1, q.shape[0] - 1)
    zb, ph, th = x[0], x[1], x[2]
    vzb, vph, vth = x[7], x[8], x[9]
    if act_kind != ACT_IDEAL:
        # the valves' flows first: the lift valves of one pump section share its flow
        layout = int(fp[FP_PUMP_LAYOUT])
        demand_a = 0.0  # section a: all four (shared), the front axle or the left side
        demand_b = 0.0  # section b: the rear axle or the right side
        for i in range(4):
            p, r = bp[BP_P + i], bp[BP_R + i]
            defl = zb + p * ph + r * th - x[3 + i]
            drate = vzb + p * vph + r * vth - x[10 + i]
            s_eff = s[i] if fp[FP_DEADBAND] == 0.0 else spool_deadband(s[i], fp[FP_DEADBAND])
            flow = (
                0.0
                if s_eff == 0.0
                else port_flow(s_eff, x[14 + i] - defl, -drate, bp[BP_F0 + i], sp, ap)
            )
            frc[_FQ, i] = flow
            if pump_section(layout, i) == 0:
                demand_a += max(flow, 0.0)
            else:
                demand_b += max(flow, 0.0)
        q_pump = fp[FP_PUMP_FLOW]
        if q_pump > 0.0:
            share_a = q_pump / demand_a if demand_a > q_pump else 1.0
            share_b = q_pump / demand_b if demand_b > q_pump else 1.0
            for i in range(4):
                if frc[_FQ, i] > 0.0:
                    frc[_FQ, i] *= share_a if pump_section(layout, i) == 0 else share_b
    sum_f = 0.0
    sum_p = 0.0
    sum_r = 0.0
    for i in range(4):
        p, r = bp[BP_P + i], bp[BP_R + i]
        defl = zb + p * ph + r * th - x[3 + i]  # Eq. (5): z_s - z_u
        drate = vzb + p * vph + r * vth - x[10 + i]
        f_eq1 = strut_force_dynamic(-defl, -drate, sp)  # Eq. (1), xL = -defl
        f_s = f_eq1 + end_stop_force(-defl, sp)  # the passive strut, end stops included
        # seal friction: between rod and cylinder, so not part of the chamber pressure
        f_fr = seal_friction(-drate, fp[FP_COULOMB], fp[FP_VISCOUS], fp[FP_VS])
        if act_kind == ACT_IDEAL:
            f_a = f_cmd[i]
            flow = 0.0
            xdot[14 + i] = 0.0
        else:
            # Eq. (6): the valve flow charges the strut; the oil compresses the gas and
            # (lam = 1) passes the Eq. (1) losses with the piston's own flow
            x_p = x[14 + i]
            flow = frc[_FQ, i]
            v_p = flow / ap[AP_AREA]
            xdot[14 + i] = v_p
            if flow == 0.0 and x_p == 0.0:
                f_a = 0.0  # valve closed, nothing charged: exactly the passive strut
            else:
                f_tot = gas_force_dynamic(x_p - defl, sp) + damper_force(
                    -drate + ap[AP_LAM] * v_p, sp
                )
                f_a = f_tot - f_eq1
        q_i = q[k, i] + w * (q[k1, i] - q[k, i])
        t_dyn = -bp[BP_KT] * (x[3 + i] - q_i) - bp[BP_CT] * (x[10 + i] - qd[k, i])
        t_dyn = max(t_dyn, -bp[BP_T0 + i])  # lift-off: the tyre cannot pull
        tot = f_s + f_a + f_fr
        sum_f += tot
        sum_p += p * tot
        sum_r += r * tot
        xdot[10 + i] = (t_dyn - tot) / bp[BP_MU]  # Eq. (3)
        frc[_FS, i] = f_s
        frc[_FT, i] = t_dyn
        frc[_FA, i] = f_a
        frc[_DR, i] = drate
        frc[_FQ, i] = flow
        frc[_FF, i] = f_fr
    for j in range(7):
        xdot[j] = x[7 + j]
    xdot[7] = sum_f / bp[BP_M]  # Eq. (2)
    xdot[8] = sum_p / bp[BP_JP]
    xdot[9] = sum_r / bp[BP_JR]


@njit(cache=True, error_model="numpy")
def _lagged(s0: np.ndarray, s_cmd: np.ndarray, h: float, ap: Packed, out: np.ndarray) -> None:
    for i in range(4):
        # a settled spool stays where it is (the same value, without the exp)
        out[i] = s_cmd[i] if s0[i] == s_cmd[i] else spool_step(s0[i], s_cmd[i], h, ap)


@njit(cache=True, error_model="numpy")
def _run(
    x: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    speed: np.ndarray,
    dt: float,
    n_sub: int,
    ctrl_kind: int,
    cp: np.ndarray,
    cs: np.ndarray,
    noise: np.ndarray,
    act_kind: int,
    bp: Packed,
    sp: Packed,
    ap: Packed,
    fp: Packed,
    out_x: np.ndarray,
    out_acc: np.ndarray,
    out_fs: np.ndarray,
    out_ft: np.ndarray,
    out_fa: np.ndarray,
    out_fcmd: np.ndarray,
    out_s: np.ndarray,
    out_flow: np.ndarray,
    out_xp: np.ndarray,
    out_d: np.ndarray,
    out_scmd: np.ndarray,
    out_ff: np.ndarray,
) -> int:
    """The whole simulation loop over the N_X-state ``x`` (zeros at rest). Returns -1 on
    success or the index of the first sample at which the state stopped being finite.
    ``bp``, ``sp``, ``ap``, ``fp`` may be arrays or (faster, see :func:`simulate`) tuples.
    The spool commands the driver issues at the control ticks reach the spool
    ``fp[FP_DELAY_STEPS]`` steps later (the valve latency; a fraction of a step blends the
    commands of the two steps either side, so the latency acts continuously)."""
    n = q.shape[0]
    has_noise = noise.shape[0] > 0
    k1 = np.zeros(N_X)
    k2 = np.zeros(N_X)
    k3 = np.zeros(N_X)
    k4 = np.zeros(N_X)
    xt = np.zeros(N_X)
    frc = np.zeros((N_FRC, 4))
    f_cmd = np.zeros(4)
    s = np.zeros(4)
    s_cmd = np.zeros(4)  # the driver's spool command as issued (what the logger records)
    s_tgt = np.zeros(4)  # the command the spool follows, ``delay`` steps later
    s_h = np.zeros(4)
    u = np.zeros(4)
    d = np.zeros(N_D)
    y = np.zeros(N_Y)
    dt_ctrl = dt * n_sub
    delay = math.floor(fp[FP_DELAY_STEPS])  # whole steps of the latency
    frac = fp[FP_DELAY_STEPS] - delay  # and its fraction: linear between two steps
    n_buf = (delay + 1) // n_sub + 2  # ticks a delayed command may lag behind the current one
    s_buf = np.zeros((n_buf, 4))
    tick = 0
    for k in range(n):
        # stage 1 at t_k (with the command held from the previous tick)
        _deriv(x, q, qd, k, 0.0, act_kind, f_cmd, s, bp, sp, ap, fp, k1, frc)
        if k % n_sub == 0:
            # what the sensors see now (the previous command still acts)
            xdot = k1
            y[Y_BODY_ACC] = xdot[7]
            y[Y_PITCH_ACC] = xdot[8]
            y[Y_ROLL_ACC] = xdot[9]
            y[Y_PITCH_RATE] = x[8]
            y[Y_ROLL_RATE] = x[9]
            for i in range(4):
                p, r = bp[BP_P + i], bp[BP_R + i]
                y[Y_CORNER_ACC + i] = xdot[7] + p * xdot[8] + r * xdot[9]
                y[Y_DEFL + i] = x[0] + p * x[1] + r * x[2] - x[3 + i]
                y[Y_PRESSURE + i] = (bp[BP_F0 + i] + frc[_FS, i] + frc[_FA, i]) / bp[BP_A1]
                y[Y_UNSPRUNG_ACC + i] = xdot[10 + i]
            y[Y_SPEED] = speed[k]
            if has_noise:
                for j in range(N_Y):
                    y[j] += noise[tick, j]
            control_step(ctrl_kind, cp, cs, y, dt_ctrl, u, d)
            changed = False
            for i in range(4):
                if act_kind == ACT_IDEAL:
                    changed = changed or f_cmd[i] != u[i]
                else:
                    # the driver turns the force command into a spool command; the spool
                    # is lagged, so s(t_k) and k1 do not change with it
                    p, r = bp[BP_P + i], bp[BP_R + i]
                    x_l = -(x[0] + p * x[1] + r * x[2] - x[3 + i])
                    s_cmd[i] = driver_command(u[i], x_l, -frc[_DR, i], x[14 + i], sp, ap)
                    s_buf[tick % n_buf, i] = s_cmd[i]
                f_cmd[i] = u[i]
            if changed:  # the ideal actuator acts at once: stage 1 with the new force
                _deriv(x, q, qd, k, 0.0, act_kind, f_cmd, s, bp, sp, ap, fp, k1, frc)
            tick += 1
        if delay == 0 and frac == 0.0:
            for i in range(4):
                s_tgt[i] = s_cmd[i]
        else:
            # the command issued delay (+ frac) steps ago; 0 before the first one
            ja = ((k - delay) // n_sub) % n_buf
            jb = ((k - delay - 1) // n_sub) % n_buf
            for i in range(4):
                a = s_buf[ja, i] if k >= delay else 0.0
                b = s_buf[jb, i] if k >= delay + 1 else 0.0
                s_tgt[i] = a + frac * (b - a)
        for j in range(14):
            out_x[k, j] = x[j]
        for j in range(7):
            out_acc[k, j] = k1[7 + j]
        for i in range(4):
            out_fs[k, i] = frc[_FS, i]
            out_ft[k, i] = frc[_FT, i]
            out_fa[k, i] = frc[_FA, i]
            out_fcmd[k, i] = f_cmd[i]
            out_s[k, i] = s[i]
            out_scmd[k, i] = s_cmd[i]
            out_ff[k, i] = frc[_FF, i]
            out_xp[k, i] = x[14 + i]
            if act_kind == ACT_IDEAL:
                # the flow an ideal cylinder on the rodless side would need to follow
                out_flow[k, i] = ap[AP_AREA] * frc[_DR, i] if f_cmd[i] != 0.0 else 0.0
            else:
                out_flow[k, i] = frc[_FQ, i]
        for j in range(N_D):
            out_d[k, j] = d[j]
        if k == n - 1:
            break
        _lagged(s, s_tgt, 0.5 * dt, ap, s_h)
        for j in range(N_X):
            xt[j] = x[j] + 0.5 * dt * k1[j]
        _deriv(xt, q, qd, k, 0.5, act_kind, f_cmd, s_h, bp, sp, ap, fp, k2, frc)
        for j in range(N_X):
            xt[j] = x[j] + 0.5 * dt * k2[j]
        _deriv(xt, q, qd, k, 0.5, act_kind, f_cmd, s_h, bp, sp, ap, fp, k3, frc)
        _lagged(s, s_tgt, dt, ap, s_h)
        for j in range(N_X):
            xt[j] = x[j] + dt * k3[j]
        _deriv(xt, q, qd, k, 1.0, act_kind, f_cmd, s_h, bp, sp, ap, fp, k4, frc)
        ok = True
        for j in range(N_X):
            x[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
            if not math.isfinite(x[j]):
                ok = False
        for i in range(4):
            s[i] = s_h[i]
        if not ok:
            return k + 1
    return -1


# --- numba cache freshness ---------------------------------------------------------------
# numba invalidates a cached function only when its own source file changes, not when a
# function it calls (the controller kernels, the strut, the actuator) changes in another
# file. The engine therefore hashes the files its compiled loop depends on and flushes the
# stale caches itself before the first call.
_CACHE = CacheGuard(
    _run,
    (
        _run,
        _deriv,
        _lagged,
        control_step,
        port_flow,
        port_pressure,
        driver_command,
        seal_friction,
        spool_deadband,
        pump_section,
    ),
    # sim/*.py, plant/*.py (strut, actuator), control/*.py (the kernels)
    (Path(__file__).parent, Path(__file__).parents[1] / "plant", Path(kernels.__file__).parent),
    "fieldkit-engine-deps.sha256",
)


# --- Python front end --------------------------------------------------------------------
def _resample(inputs: WheelInputs, fs_hz: float, n: int) -> tuple[np.ndarray, ...]:
    """Heights and speed linearly interpolated onto ``n`` samples at ``fs_hz``."""
    t = np.arange(n) / fs_hz
    q = np.column_stack([np.interp(t, inputs.t_s, inputs.q_m[:, i]) for i in range(4)])
    v = np.interp(t, inputs.t_s, inputs.speed_mps)
    return t, q, v


def simulate(
    plant: PlantParams,
    inputs: WheelInputs,
    controller: Controller | None = None,
    *,
    actuator: str = "valve",
    fs_hz: float = 1000.0,
    meas_noise: np.ndarray | None = None,
    duration_s: float | None = None,
    seed: int | None = None,
) -> SimulationResult:
    """Simulate the sprayer over the wheel inputs, optionally under a controller.

    Parameters
    ----------
    plant
        Plant parameters (e.g. ``get_preset("paper")``).
    inputs
        Road heights under the four wheels (``fieldkit.plant.road.profile``); resampled linearly to
        ``fs_hz`` if their own rate differs. The road rate used is the slope of the linear
        interpolant of the heights (``docs/sim.md``), logged as ``qdot_*``.
    controller
        Controller run at its ``rate_hz``, which must divide ``fs_hz``; None = passive.
    actuator
        ``"valve"`` (default: the oil-charging valves of Fig. 1 / Eq. 6 with the Table 5
        limits, :mod:`fieldkit.plant.actuator`) or ``"ideal"`` (force = command).
    fs_hz
        Integration and logging rate [Hz].
    meas_noise
        Optional (n_ticks, N_Y) array added to the measurement vector at each control tick
        (``n_ticks = (n - 1) // (fs_hz/rate_hz) + 1``), layout of
        :mod:`fieldkit.core.signals`; draw it from a seeded generator.
    duration_s
        Simulate only the first ``duration_s`` seconds of ``inputs``.
    seed
        Seed the road / noise were drawn with, carried into the result metadata only.

    Returns
    -------
    SimulationResult

    Raises
    ------
    ParameterError
        Bad rate, duration, actuator name or noise array.
    SimulationError
        The state diverged (not finite).
    """
    if not isinstance(plant, PlantParams):
        raise ParameterError(f"simulate: plant must be PlantParams, got {type(plant).__name__}")
    act_kind = actuator_kind(actuator)
    if not (math.isfinite(fs_hz) and fs_hz > 0.0):
        raise ParameterError(f"simulate: fs_hz = {fs_hz!r} must be a positive rate [Hz]")
    ctrl = controller if controller is not None else Passive()
    ratio = fs_hz / ctrl.rate_hz
    n_sub = round(ratio)
    if n_sub < 1 or abs(ratio - n_sub) > 1e-9 * ratio:
        raise ParameterError(
            f"simulate: controller {ctrl.name!r} runs at {ctrl.rate_hz:g} Hz, which does not "
            f"divide the simulation rate fs_hz = {fs_hz:g} Hz; choose fs_hz as a multiple of it"
        )
    if fs_hz == inputs.fs_hz:
        n_in = inputs.n
    else:
        n_in = int(np.floor(float(inputs.t_s[-1]) * fs_hz + 1e-9)) + 1
    n = n_in
    if duration_s is not None:
        if not (math.isfinite(duration_s) and duration_s > 0.0):
            raise ParameterError(f"simulate: duration_s = {duration_s!r} must be > 0 [s]")
        n = round(duration_s * fs_hz) + 1
        if n > n_in + 1:
            raise ParameterError(
                f"simulate: duration_s = {duration_s:g} s is longer than the road "
                f"{inputs.road!r} ({inputs.duration_s:g} s); make a longer road"
            )
        n = min(n, n_in)
    if n < 2:
        raise ParameterError(f"simulate: fewer than 2 samples to simulate on road {inputs.road!r}")
    if fs_hz == inputs.fs_hz:
        t = inputs.t_s[:n].astype(float)
        q = np.ascontiguousarray(inputs.q_m[:n], dtype=float)
        v = np.ascontiguousarray(inputs.speed_mps[:n], dtype=float)
    else:
        t, q, v = _resample(inputs, fs_hz, n)
    # rate of the piecewise-linear road over each step (the last sample repeats the slope)
    qd = np.empty_like(q)
    qd[:-1] = np.diff(q, axis=0) * fs_hz
    qd[-1] = qd[-2]
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd)) and np.all(np.isfinite(v))):
        raise ParameterError(f"simulate: road {inputs.road!r} holds NaN or inf samples")
    n_ticks = (n - 1) // n_sub + 1
    if meas_noise is None:
        noise = np.zeros((0, N_Y))
    else:
        noise = np.ascontiguousarray(meas_noise, dtype=float)
        if noise.shape != (n_ticks, N_Y):
            raise ParameterError(
                f"simulate: meas_noise has shape {noise.shape}, expected ({n_ticks}, {N_Y}) "
                f"(one row per control tick, layout of fieldkit.core.signals)"
            )
        if not np.all(np.isfinite(noise)):
            raise ParameterError("simulate: meas_noise holds NaN or inf")
    valid_kinds = {v for k, v in vars(kernels).items() if k.startswith("KIND_")}
    try:
        cp = np.ascontiguousarray(ctrl.pack(), dtype=float)
        cs = np.ascontiguousarray(ctrl.initial_state(), dtype=float).copy()
        kind = int(ctrl.kind)
    except FieldkitError:
        raise
    except Exception as err:
        raise SimulationError(
            f"simulate: controller {ctrl.name!r} could not be packed: {err}"
        ) from err
    if kind not in valid_kinds:
        raise ParameterError(
            f"simulate: controller {ctrl.name!r} has kernel kind {kind}, which "
            f"fieldkit.control.kernels does not dispatch (known: {sorted(valid_kinds)})"
        )

    bp, sp = pack_body(plant), pack_strut(plant.hps)
    ap = pack_actuator(plant.actuator, plant.hps)
    out_x = np.zeros((n, 14))
    out_acc = np.zeros((n, 7))
    out_fs = np.zeros((n, 4))
    out_ft = np.zeros((n, 4))
    out_fa = np.zeros((n, 4))
    out_fcmd = np.zeros((n, 4))
    out_s = np.zeros((n, 4))
    out_flow = np.zeros((n, 4))
    out_xp = np.zeros((n, 4))
    out_d = np.zeros((n, N_D))
    out_scmd = np.zeros((n, 4))
    out_ff = np.zeros((n, 4))
    fp = pack_field(plant.field_effects, fs_hz, plant.actuator.max_flow_m3ps)
    _CACHE.ensure_fresh()
    # the parameter vectors go in as tuples: values, not arrays, so the loop does no
    # reference counting on them (an atomic incref/decref pair per array per RK4 stage);
    # the compiled code indexes both the same way
    status = _run(
        np.zeros(N_X), q, qd, v, 1.0 / fs_hz, n_sub, kind, cp, cs, noise, act_kind,
        tuple(bp.tolist()), tuple(sp.tolist()), tuple(ap.tolist()), tuple(fp.tolist()),
        out_x, out_acc, out_fs, out_ft, out_fa, out_fcmd, out_s, out_flow, out_xp, out_d,
        out_scmd, out_ff,
    )  # fmt: skip
    if status >= 0:
        raise SimulationError(
            f"simulate: the state diverged at t = {status / fs_hz:.3f} s on road "
            f"{inputs.road!r} with controller {ctrl.name!r}; check the controller gains and "
            f"the plant parameters"
        )
    meta: dict[str, Any] = {
        "plant": plant.name,
        "actuator": actuator,
        "controller": ctrl.describe(),
        "road": inputs.road,
        "seed": seed,
        "fs_hz": fs_hz,
    }
    return SimulationResult(
        t_s=t,
        x=out_x,
        acc=out_acc,
        strut_force_dyn_n=out_fs,
        tyre_force_dyn_n=out_ft,
        act_force_n=out_fa,
        act_cmd_n=out_fcmd,
        valve_opening=out_s,
        flow_m3ps=out_flow,
        active_disp_m=out_xp,
        diagnostics=out_d,
        q_m=q,
        qdot_mps=qd,
        static_strut_load_n=np.array(plant.sprayer.static_strut_load_n),
        static_tyre_load_n=np.array(plant.sprayer.static_tyre_load_n),
        supply_pressure_pa=plant.actuator.supply_pressure_pa,
        max_voltage_v=float(ap[AP_UMAX]),
        piston_area_m2=plant.hps.area_rodless_m2,
        corner_lever_m=np.array(plant.sprayer.corner_lever_m),
        metadata=meta,
        valve_command=out_scmd,
        friction_force_n=out_ff,
    )
