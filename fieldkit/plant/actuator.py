"""Active actuators: the ideal force source and the oil-charging valve of Fig. 1 / Eq. (6).

``"ideal"``: delivered force = commanded force, no limit, no lag. ``"valve"`` (default):
the lift and drop valves charge oil into the strut's own line; each corner carries the
injected displacement ``x_p`` [m] (``A1*dx_p/dt = Q``, Eq. 6), the strut force is Eq. (1)
at ``x_L + x_p``, and the flow is pressure-compensated and bounded by the rated flow, the
supply pressure and the stroke. With the valve closed the strut is exactly passive. The
compiled functions here are called by :mod:`fieldkit.sim.engine`; the model, its limits
and the driver law are derived in ``docs/plant.md`` ("The actuator")."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from fieldkit.core.errors import unknown_name
from fieldkit.core.signals import ACTUATORS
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
_KIND_CODES: dict[str, int] = {"ideal": ACT_IDEAL, "valve": ACT_VALVE}
"""Kind code of each of :data:`fieldkit.core.signals.ACTUATORS`."""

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
        return _KIND_CODES[name]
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
    ``x_l`` [m], its rate ``v_l`` [m/s] and active displacement ``x_p`` [m]
    (``docs/plant.md``, "Valve driver")."""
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
