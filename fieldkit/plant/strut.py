"""The hydro-pneumatic strut force of Eq. (1), the cylinder's end stops, and the linearisation.

``F = F_s(xL) - F_s(0) + F_c(xL')`` [N], positive up: the gas spring's change from its
static value plus the quadratic flow losses, with ``xL`` the piston compression [m]
(deviations from static equilibrium). The scalar functions are numba-compiled for the
engine's loop; :func:`strut_force` and :func:`strut_force_linear` take arrays. Derivation
and the reading of the loss terms: ``docs/plant.md`` ("The strut, Eq. (1)")."""

from __future__ import annotations

import numpy as np
from numba import njit

from fieldkit.plant.params import HpsParams

# layout of the packed strut parameter vector used inside compiled code
SP_CHARGE_FORCE = 0
"""ms*g [N]."""
SP_GAS_ENERGY = 1
"""pa0*Va0 [J]."""
SP_INDEX = 2
"""Polytropic index r [-]."""
SP_C2_COMP = 3
"""Quadratic damping coefficient in compression [N s^2/m^2]."""
SP_C2_EXT = 4
"""Quadratic damping coefficient in extension [N s^2/m^2]."""
SP_MAX_COMPRESSION = 5
"""Bump-stop compression [m]."""
SP_GAS_PRESSURE = 6
"""pa0 [Pa]."""
SP_TRAVEL = 7
"""Travel either side of the ride height before the end stops [m]."""
SP_STOP_K = 8
"""End-stop stiffness [N/m]."""
N_SP = 9
Packed = np.ndarray | tuple[float, ...]
"""A packed parameter vector as the compiled functions take it: the float64 array of a
``pack_*`` function, or its values as a tuple (what the engine passes: a tuple is a value,
so the compiled loop does no reference counting on it)."""


def pack_strut(hps: HpsParams) -> np.ndarray:
    """Pack the strut parameters into the float64 vector the compiled functions read."""
    sp = np.zeros(N_SP)
    sp[SP_CHARGE_FORCE] = hps.charge_force_n
    sp[SP_GAS_ENERGY] = hps.gas_energy_j
    sp[SP_INDEX] = hps.polytropic_index
    sp[SP_C2_COMP] = hps.c2_comp_Ns2pm2
    sp[SP_C2_EXT] = hps.c2_ext_Ns2pm2
    sp[SP_MAX_COMPRESSION] = hps.max_compression_m
    sp[SP_GAS_PRESSURE] = hps.gas_pressure_pa
    sp[SP_TRAVEL] = hps.travel_m
    sp[SP_STOP_K] = hps.end_stop_stiffness_npm
    return sp


# No value-changing fastmath: a fresh compile and numba's cache must give the same bits.
@njit(cache=True, error_model="numpy", fastmath=False)
def gas_ratio(x_l: float, sp: Packed) -> float:
    """``(pa0*Va0/(pa0*Va0 - ms*g*xL))**r`` [-] of Eq. (1), held beyond the bump stop."""
    x = min(x_l, sp[SP_MAX_COMPRESSION])
    e = sp[SP_GAS_ENERGY]
    return float((e / (e - sp[SP_CHARGE_FORCE] * x)) ** sp[SP_INDEX])


@njit(cache=True, error_model="numpy")
def gas_force_dynamic(x_l: float, sp: Packed) -> float:
    """Gas-spring force change ``F_s(xL) - F_s(0)`` [N] (Eq. 1, elastic term)."""
    return float(sp[SP_CHARGE_FORCE] * (gas_ratio(x_l, sp) - 1.0))


@njit(cache=True, error_model="numpy")
def damper_force(v_l: float, sp: Packed) -> float:
    """Flow-loss force ``F_c`` [N] at compression velocity ``v_l`` [m/s] (Eq. 1)."""
    if v_l >= 0.0:
        return float(sp[SP_C2_COMP] * v_l * v_l)
    return float(-sp[SP_C2_EXT] * v_l * v_l)


@njit(cache=True, error_model="numpy")
def end_stop_force(x_l: float, sp: Packed) -> float:
    """Force of the end stops on the body [N], positive up, at compression ``x_l`` [m]:
    ``k (x_l - travel)`` past the travel in compression, ``-k (-x_l - travel)`` past it in
    extension, zero between (not part of Eq. (1); see ``HpsParams.travel_m``)."""
    t = sp[SP_TRAVEL]
    if x_l > t:
        return float(sp[SP_STOP_K] * (x_l - t))
    if x_l < -t:
        return float(sp[SP_STOP_K] * (x_l + t))
    return 0.0


@njit(cache=True, error_model="numpy")
def end_stop_potential(x_l: float, sp: Packed) -> float:
    """Energy stored in the end stops [J] at compression ``x_l`` [m]: ``k overlap^2 / 2``."""
    over = max(abs(x_l) - sp[SP_TRAVEL], 0.0)
    return float(0.5 * sp[SP_STOP_K] * over * over)


@njit(cache=True, error_model="numpy")
def strut_force_dynamic(x_l: float, v_l: float, sp: Packed) -> float:
    """Dynamic strut force on the body [N], positive up, at compression ``x_l`` [m] and
    compression velocity ``v_l`` [m/s] (Eq. 1 minus its static value)."""
    return gas_force_dynamic(x_l, sp) + damper_force(v_l, sp)


@njit(cache=True, error_model="numpy")
def gas_potential_dynamic(x_l: float, sp: Packed) -> float:
    """Energy [J] stored by the dynamic gas force from 0 to ``x_l`` (below the bump stop):
    ``int_0^xL (F_s - F_s(0)) dx = E/(r-1) * ((E/(E - F0 xL))**(r-1) - 1) - F0 xL``."""
    e, f0, r = sp[SP_GAS_ENERGY], sp[SP_CHARGE_FORCE], sp[SP_INDEX]
    return float(e / (r - 1.0) * ((e / (e - f0 * x_l)) ** (r - 1.0) - 1.0) - f0 * x_l)


@njit(cache=True, error_model="numpy")
def gas_pressure(x_l: float, sp: Packed) -> float:
    """Accumulator gas pressure [Pa] at compression ``x_l``: ``pa0 * ratio`` (Eq. 1's
    elastic term divided by ``ms*g``, times ``pa0``)."""
    return float(sp[SP_GAS_PRESSURE] * gas_ratio(x_l, sp))


# --- Python-level wrappers ---------------------------------------------------------------
def strut_force(
    hps: HpsParams, x_l_m: np.ndarray, v_l_mps: np.ndarray, *, end_stops: bool = False
) -> np.ndarray:
    """Dynamic strut force [N] of Eq. (1) for arrays of compression [m] and compression
    velocity [m/s] (broadcast against each other); with ``end_stops`` the force of the
    cylinder's end stops is added (the passive strut as the engine integrates it)."""
    sp = pack_strut(hps)
    x, v = np.broadcast_arrays(np.asarray(x_l_m, float), np.asarray(v_l_mps, float))
    out = np.empty(x.shape)
    flat_x, flat_v, flat_o = x.ravel(), v.ravel(), out.reshape(-1)
    for i in range(flat_x.size):
        flat_o[i] = strut_force_dynamic(flat_x[i], flat_v[i], sp)
        if end_stops:
            flat_o[i] += end_stop_force(flat_x[i], sp)
    return out


def strut_force_linear(
    hps: HpsParams, x_l_m: np.ndarray, v_l_mps: np.ndarray, *, velocity_rms_mps: float | None = None
) -> np.ndarray:
    """Linearised strut force [N]: ``k*xL + c_eq*v`` with ``k = r*(ms*g)**2/(pa0*Va0)`` and
    the statistically equivalent damper ``c_eq`` (``HpsParams.linear_damping_Nspm``)."""
    x, v = np.broadcast_arrays(np.asarray(x_l_m, float), np.asarray(v_l_mps, float))
    return hps.stiffness_npm * x + hps.linear_damping_Nspm(velocity_rms_mps) * v
