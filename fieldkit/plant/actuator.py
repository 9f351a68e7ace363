"""Active actuators: the ideal force source, and the HPS oil-charging valve of Fig. 1 / Eq. (6).

Two models, selected by name (``ACTUATORS``):

``"ideal"``
    A force source in parallel with each strut: delivered force = commanded force, no
    limit, no lag. This is what the paper's simulation appears to assume (README,
    "Readings of the paper").

``"valve"`` (default)
    The active system of Fig. 1 as the paper describes it (section 2.1.1): there is no
    separate actuator cylinder. The proportional lift valve (7), fed through the
    differential pressure reducing valve (9), charges oil into the strut's rodless-chamber
    line through the adjustable throttle valve (5); the proportional drop valve (6)
    discharges it to tank. The active system changes the oil volume in the strut. Eq. (6),
    ``K_q*x_v = A_p*dx_p/dt``, says exactly that: the valve flow sets the rate of an
    active piston displacement. Per corner:

    * state ``x_p`` [m] = injected oil volume / ``A_p`` (``A_p = A1``, the rodless chamber
      the oil enters; ``ActuatorParams.flow_area_m2``), and the spool opening ``s`` in
      [-1, 1] (+ lift valve, - drop valve) following its command with a first-order lag;
    * valve flow ``Q = s*Q_max*g`` (:func:`valve_flow`), ``dx_p/dt = Q/A1``
      (``Q_max/A1`` = 0.157 m/s at 60 L/min);
    * strut force ``F(x_L + x_p, x_L' + lam*x_p')`` with Eq. (1)'s gas spring and
      quadratic losses: the injected oil compresses the gas exactly like a piston
      compression ``x_p`` would. With ``lam = 1`` (default, ``injection_side="cylinder"``)
      the oil enters on the cylinder side of the damping orifices and must pass them to
      reach the accumulator, so the losses see the total flow ``A1*(x_L' + x_p')``; with
      ``lam = 0`` (``"accumulator"``) it enters at the accumulator node and the losses see
      only the piston's own flow. With ``s = 0`` and ``x_p = 0`` the strut is exactly the
      passive one.
    * delivered active force ``f = F(x_L + x_p, x_L' + lam*x_p') - F(x_L, x_L')`` (logged
      as ``act_force_*``); the chamber pressure the sensor sees is the total strut force
      over A1.

Orifice placement, checked against the paper (the figure itself is not in the text we
have): the lift path is "(9), (7) and the adjustable throttle valve (5), entering the
rodless chamber", and the drop path runs "from the hydraulic cylinder to the drop valve
(6)", i.e. the drop valve taps the cylinder side. Throttles (4, 5) are the damping valves
between cylinder and accumulator (2.1.1). Eq. (1) puts its dominant orifice term on the
rod-chamber flow ``Q2 = A2*x_L'`` through the proportional valve (2) plus a throttle
(``A_m1 + A_m2``), and only the small port term on ``Q3``. So the text is consistent with
the default reading (oil charged and drained at the cylinder, damping on the total flow)
for the drop path and ambiguous for the lift path; Eq. (1)'s split of the flows argues that
part of the damping stays on the piston velocity. ``injection_side`` makes the choice
explicit; both limiting cases are implemented and tested.

Valve limits (:func:`valve_flow`), each continuous in the port pressure (no switching, so
no chattering):

* pressure compensation: the reducing valve (9) holds the drop across the lift valve at
  the compensator margin ``dp_c``, so ``Q = s*Q_max`` independent of load while the port
  pressure ``p`` is below ``Ps - dp_c``. Above that the compensator is fully open and the
  valve sees only ``Ps - p``: orifice law, ``Q = s*Q_max*sqrt((Ps - p)/dp_c)``, zero at
  ``p >= Ps`` (a load-holding check valve stops reverse flow). The drop valve is read as
  compensated the same way against tank: ``Q = s*Q_max*sqrt((p - p_tank)/dp_c)`` below
  ``p_tank + dp_c``, zero at tank pressure.
* the overflow valve (8) is read as the pump-line relief (its place in a lift/drop
  circuit, listed with the supply-side reducing valve): it holds the supply at
  ``Ps <= 250 bar`` (``ActuatorParams`` rejects a higher ``Ps``), so the active system
  can never raise the chamber pressure above ``Ps``. It does not connect to the chamber:
  pressure peaks from the road are the passive strut's (Eq. 1 has no relief), which keeps
  the passive strut exact.
* the port pressure depends on ``Q`` itself when the oil passes the damper
  (``lam = 1``: ``p = (S + F_gas + F_c(x_L' + Q/A1))/A1``); :func:`port_flow` solves
  that scalar monotone equation by bisection, only when a limit is active.

Valve driver (command path, :func:`driver_command`): controllers output a force command
[N] (``fieldkit.control.kernels``). The driver, at each control tick, wants the delivered
force ``f_gas + c_inc*x_p'`` to reach the command with the time constant ``tau_drv``:
``f_gas = F_gas(x_L + x_p) - F_gas(x_L)`` is the force the injected oil already gives,
``c_inc = lam*2*c2*|x_L'|`` the incremental damping the new flow meets, so::

    x_p'* = (f_cmd - f_gas) / (k_lin*tau_drv + c_inc),   s_cmd = clip(A1*x_p'*/Q_max, -1, 1)

With ``c_inc = 0`` (strut at rest, or ``lam = 0``) this is the proportional position loop
``x_p'* = (x_p* - x_p)/tau_drv`` on the target ``x_p* = f_cmd/k_lin`` (k_lin = 84.9 kN/m,
the gas spring's linearised stiffness). The ``c_inc`` term keeps a small command a small
force while the strut moves: without it a 100 N command would push its flow through the
damper's ~60 kN s/m incremental damping and deliver kN. The linearised delivered force is
``f_gas + c_inc/(k_lin*tau_drv + c_inc)*(f_cmd - f_gas)``, between ``f_gas`` and the
command, never beyond it. ``tau_drv`` = 60 ms = 2x the spool lag: the position loop with
the 30 ms spool is then a second-order loop with damping ratio 0.5*sqrt(tau_drv/tau_s) =
0.71. A zero command with ``x_p = 0`` gives ``s_cmd = 0`` exactly: the valve stays closed
and the strut passive. The driver reads the displacement sensor (``x_L``, its rate) and its
own injected volume ``x_p`` (true values in the model).

Stroke: the cylinder stroke is taken as 300 mm with the ride height at mid-stroke (the
displacement sensor spans 0-1000 mm, so it covers it). The driver keeps the active
displacement within ``|x_p| <= x_p_max`` = 100 mm, leaving >= 50 mm each side for the
dynamic deflection, and stops lifting as the gas compression ``x_L + x_p`` approaches the
gas spring's bump stop (``HpsParams.max_compression_m``): the spool command is scaled down
linearly over the last 10 mm before each limit (soft stop; ``x_p`` may pass its limit by at
most about ``v_max*tau_s`` = 5 mm while the spool closes).

Valve voltage ``24*s`` [V] (signed, + lift, - drop), hydraulic (pump) power ``Ps*Q`` on
lift and 0 on drop.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from fieldkit.core.errors import unknown_name
from fieldkit.plant.params import ActuatorParams, HpsParams
from fieldkit.plant.strut import (
    SP_C2_COMP,
    SP_C2_EXT,
    SP_MAX_COMPRESSION,
    Packed,
    damper_force,
    gas_force_dynamic,
    pack_strut,
)

ACT_IDEAL = 0
"""Kind code of the ideal force actuator."""
ACT_VALVE = 1
"""Kind code of the oil-charging valve model."""
ACTUATORS: dict[str, int] = {"ideal": ACT_IDEAL, "valve": ACT_VALVE}
"""Actuator models by name."""

# layout of the packed actuator parameter vector
AP_QMAX = 0
"""Q_max, rated valve flow [m^3/s]."""
AP_AREA = 1
"""A_p = A1, area the injected oil fills [m^2]."""
AP_TAU = 2
"""Spool time constant [s]."""
AP_UMAX = 3
"""Full command [V]."""
AP_PS = 4
"""Supply pressure Ps [Pa]."""
AP_MARGIN = 5
"""Compensator margin dp_c [Pa]."""
AP_PTANK = 6
"""Tank pressure [Pa]."""
AP_TAU_DRV = 7
"""Driver time constant tau_drv [s]."""
AP_K_LIN = 8
"""Linearised gas-spring stiffness k_lin [N/m] (driver gain)."""
AP_XP_MAX = 9
"""Largest active displacement |x_p| [m]."""
AP_GAS_MAX = 10
"""Largest gas compression x_L + x_p the driver lifts into [m]."""
AP_BAND = 11
"""Width of the soft stroke stops [m]."""
AP_LAM = 12
"""Share of the injected flow that passes the damping orifices (1 or 0) [-]."""
N_AP = 13

_BISECT_ITERATIONS = 60  # halves the bracket to 2**-60 of s*Q_max: below float resolution
SOFT_STOP_M = 0.010
"""Width of the driver's soft stroke stops [m]."""


def actuator_kind(name: str) -> int:
    """Kind code of the actuator model ``name`` ("ideal" or "valve")."""
    try:
        return ACTUATORS[name]
    except KeyError:
        raise unknown_name("actuator model", name, list(ACTUATORS)) from None


def pack_actuator(act: ActuatorParams, hps: HpsParams) -> np.ndarray:
    """Pack the actuator parameters (and the strut quantities its driver uses) into the
    float64 vector the compiled functions read."""
    ap = np.zeros(N_AP)
    ap[AP_QMAX] = act.max_flow_m3ps
    ap[AP_AREA] = act.flow_area_m2
    ap[AP_TAU] = act.spool_time_constant_s
    ap[AP_UMAX] = act.max_voltage_v
    ap[AP_PS] = act.supply_pressure_pa
    ap[AP_MARGIN] = act.compensator_margin_pa
    ap[AP_PTANK] = act.tank_pressure_pa
    ap[AP_TAU_DRV] = act.driver_time_constant_s
    ap[AP_K_LIN] = hps.stiffness_npm
    ap[AP_XP_MAX] = act.max_active_displacement_m
    ap[AP_GAS_MAX] = hps.max_compression_m
    ap[AP_BAND] = SOFT_STOP_M
    ap[AP_LAM] = 1.0 if act.injection_side == "cylinder" else 0.0
    return ap


@njit(cache=True, error_model="numpy")
def valve_flow(s: float, p_port: float, ap: Packed) -> float:
    """Flow [m^3/s] (+ into the strut) of the compensated lift (``s > 0``) or drop
    (``s < 0``) valve at opening ``s`` against the port pressure ``p_port`` [Pa]."""
    if s == 0.0:
        return 0.0
    if s > 0.0:
        head = (ap[AP_PS] - p_port) / ap[AP_MARGIN]
    else:
        head = (p_port - ap[AP_PTANK]) / ap[AP_MARGIN]
    g = math.sqrt(min(max(head, 0.0), 1.0))
    return float(s * ap[AP_QMAX] * g)


@njit(cache=True, error_model="numpy")
def port_pressure(
    q: float, x_tot: float, v_l: float, f_static: float, sp: Packed, ap: Packed
) -> float:
    """Pressure [Pa] where the valve flow ``q`` [m^3/s] meets the strut: the chamber
    (``lam = 1``, the losses carry ``q``) or the accumulator node (``lam = 0``); ``x_tot``
    gas compression [m], ``v_l`` piston compression velocity [m/s], ``f_static`` the
    corner's static strut load [N]."""
    lam = ap[AP_LAM]
    f = f_static + gas_force_dynamic(x_tot, sp)
    if lam != 0.0:
        f += damper_force(v_l + lam * q / ap[AP_AREA], sp)
    return float(f / ap[AP_AREA])


@njit(cache=True, error_model="numpy")
def port_flow(s: float, x_tot: float, v_l: float, f_static: float, sp: Packed, ap: Packed) -> float:
    """Valve flow [m^3/s] at opening ``s`` with the port pressure it itself causes:
    the root of ``q = valve_flow(s, port_pressure(q))`` (unique: the right side falls as
    ``q`` rises), by bisection on [0, s*Q_max] when a limit is active."""
    if s == 0.0:
        return 0.0
    q_full = s * ap[AP_QMAX]
    if valve_flow(s, port_pressure(q_full, x_tot, v_l, f_static, sp, ap), ap) == q_full:
        return float(q_full)  # compensator in control: load-independent flow
    lo, hi = min(0.0, q_full), max(0.0, q_full)
    for _ in range(_BISECT_ITERATIONS):
        mid = 0.5 * (lo + hi)
        h = mid - valve_flow(s, port_pressure(mid, x_tot, v_l, f_static, sp, ap), ap)
        if h > 0.0:
            hi = mid
        else:
            lo = mid
    return float(0.5 * (lo + hi))


# inline="always": the engine calls it for every corner at every control tick, where a
# call cost more than the function
@njit(cache=True, error_model="numpy", inline="always")
def driver_command(
    f_cmd: float, x_l: float, v_l: float, x_p: float, sp: Packed, ap: Packed
) -> float:
    """Spool command in [-1, 1] for the force command ``f_cmd`` [N] at piston compression
    ``x_l`` [m], its rate ``v_l`` [m/s] and active displacement ``x_p`` [m] (module
    docstring, "Valve driver")."""
    # force the charged oil already gives (exactly 0 with nothing charged: skip the powers)
    f_gas = 0.0 if x_p == 0.0 else gas_force_dynamic(x_l + x_p, sp) - gas_force_dynamic(x_l, sp)
    c2 = 0.5 * (sp[SP_C2_COMP] + sp[SP_C2_EXT])
    c_inc = ap[AP_LAM] * 2.0 * c2 * abs(v_l)
    rate = (f_cmd - f_gas) / (ap[AP_K_LIN] * ap[AP_TAU_DRV] + c_inc)
    s = min(max(ap[AP_AREA] * rate / ap[AP_QMAX], -1.0), 1.0)
    band = ap[AP_BAND]
    if s > 0.0:
        room = min(ap[AP_XP_MAX] - x_p, min(ap[AP_GAS_MAX], sp[SP_MAX_COMPRESSION]) - x_l - x_p)
        s *= min(max(room / band, 0.0), 1.0)
    elif s < 0.0:
        s *= min(max((ap[AP_XP_MAX] + x_p) / band, 0.0), 1.0)
    return float(s)


@njit(cache=True, error_model="numpy")
def spool_step(s: float, s_cmd: float, dt: float, ap: Packed) -> float:
    """Advance the first-order spool lag by ``dt`` [s] with the command held (exact)."""
    return s_cmd + (s - s_cmd) * math.exp(-dt / ap[AP_TAU])


# --- Python-level wrappers ---------------------------------------------------------------
def valve_flow_np(
    act: ActuatorParams, hps: HpsParams, s: np.ndarray, p_port_pa: np.ndarray
) -> np.ndarray:
    """Vectorised :func:`valve_flow` [m^3/s] for plain Python use."""
    ap = pack_actuator(act, hps)
    s_b, p_b = np.broadcast_arrays(np.asarray(s, float), np.asarray(p_port_pa, float))
    out = [valve_flow(a, b, ap) for a, b in zip(s_b.ravel(), p_b.ravel(), strict=True)]
    return np.array(out).reshape(s_b.shape)


def driver_command_np(
    act: ActuatorParams,
    hps: HpsParams,
    f_cmd_n: float,
    x_l_m: float,
    v_l_mps: float,
    x_p_m: float,
) -> float:
    """:func:`driver_command` for plain Python use: spool command [-1, 1]."""
    return float(
        driver_command(f_cmd_n, x_l_m, v_l_mps, x_p_m, pack_strut(hps), pack_actuator(act, hps))
    )
