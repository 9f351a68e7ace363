"""Compiled extended Kalman filter step of the nonlinear observer (``observer_nonlinear``).

The process model splits the plant into its linear part, discretised exactly (zero-order
hold: ``Ad``, ``Bd``), and the strut's nonlinear residual force ``r(x)`` [N] on each strut:
the Eq. (1) strut with the valve's charged oil ``x_p`` (:mod:`fieldkit.plant.strut`,
:mod:`fieldkit.plant.actuator`) minus the linear strut the linear part already carries,
``k (x_p - defl) - c defl_rate``. The residual acts like an active force, held over the
period::

    x[k] = Ad x[k-1] + Bd (u[k] + r(x[k-1])) + e_xp dt v_p(x[k-1], s[k])
    y[k] = C x[k] + D (u[k] + r(x[k])) + y0 + v

with ``v_p`` the oil flow of the valve at spool opening ``s`` over the piston area [m/s].
With the linear strut (``r = 0``) the step is the linear Kalman filter exactly. The
measurement update is the batch EKF update done one scalar measurement at a time (``R`` is
diagonal), which costs ``2 m n^2`` instead of an ``m x m`` inverse. The derivation and the
measured cost: ``docs/control.md`` ("The nonlinear observer").
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from fieldkit.control.observer_kernel import N_OUT, OBS_DEFL, OBS_DEFL_RATE, OBS_U, OBS_X
from fieldkit.plant.actuator import AP_AREA, AP_LAM, AP_TAU, N_AP, driver_command, port_flow
from fieldkit.plant.field import seal_friction
from fieldkit.plant.strut import (
    N_SP,
    SP_C2_COMP,
    SP_C2_EXT,
    SP_CHARGE_FORCE,
    SP_GAS_ENERGY,
    SP_INDEX,
    SP_MAX_COMPRESSION,
    SP_STOP_K,
    SP_TRAVEL,
    damper_force,
    end_stop_force,
    gas_force_dynamic,
)

# layout of the per-filter scalar settings vector ``cfg``
CFG_K_LIN = 0
"""Linear strut stiffness of the linear part [N/m]."""
CFG_C_LIN = 1
"""Linear strut damping of the linear part [N s/m]."""
CFG_NONLINEAR = 2
"""1: Eq. (1) residual on; 0: linear strut (the linear Kalman filter)."""
CFG_VALVE = 3
"""1: the valve's oil flow drives the ``x_p`` states; 0: no valve."""
CFG_DT = 4
"""Filter period [s]."""
CFG_N_SUB = 5
"""Sub-steps of the mean prediction per period [-]."""
CFG_COV = 6
"""Covariance mode, one of :data:`COV_MODES`."""
CFG_COULOMB = 7
"""Coulomb part of the seal friction [N] (:func:`fieldkit.plant.field.seal_friction`)."""
CFG_VISCOUS = 8
"""Viscous part of the seal friction [N s/m]."""
CFG_VS = 9
"""Velocity scale of the smoothed Coulomb friction [m/s]."""
CFG_P_ROW = 10
"""First of the four chamber-pressure measurement rows (-1: none); the seal friction acts
between rod and cylinder, so those rows do not see it."""
N_CFG = 11

COV_EKF = 0
"""``P = F P F' + Qd`` with ``F = Ad + Bd dr/dx`` at the start of the period."""
COV_PRODUCT = 1
"""``F`` the exact Jacobian of the sub-stepped prediction (product over the sub-steps)."""
COV_LINEAR = 2
"""``F = Ad``: the covariance of the linear part, the measurement Jacobian exact."""
COV_STEADY = 3
"""No covariance: the steady-state gain of the linear part on the nonlinear innovation."""
COV_MODES = {"ekf": COV_EKF, "product": COV_PRODUCT, "linear": COV_LINEAR, "steady": COV_STEADY}
"""Covariance modes by name."""


@njit(cache=True, error_model="numpy")
def gas_stiffness(x_l: float, sp: np.ndarray) -> float:
    """``d/dxL`` of the Eq. (1) gas force [N/m] at compression ``x_l`` [m] (zero past the
    bump stop, where :func:`fieldkit.plant.strut.gas_ratio` holds)."""
    if x_l > sp[SP_MAX_COMPRESSION]:
        return 0.0
    e, f0, r = sp[SP_GAS_ENERGY], sp[SP_CHARGE_FORCE], sp[SP_INDEX]
    den = e - f0 * x_l
    return float(r * f0 * f0 * (e / den) ** r / den)


@njit(cache=True, error_model="numpy")
def strut_residual(
    x: np.ndarray,
    s_spool: np.ndarray,
    geo_d: np.ndarray,
    geo_v: np.ndarray,
    xp_idx: np.ndarray,
    f0: np.ndarray,
    cfg: np.ndarray,
    sp: np.ndarray,
    ap: np.ndarray,
    r_out: np.ndarray,
    jac: np.ndarray,
    vp_out: np.ndarray,
    flow_known: bool = False,
) -> None:
    """Residual force ``r`` [N] (ns,), its Jacobian ``dr/dx`` (ns, n) and the oil rate
    ``v_p`` [m/s] (ns,) at state ``x``; ``s_spool`` the valve openings [-1, 1]. With
    ``flow_known`` the oil rates already in ``vp_out`` are used (the flow of the period's
    start, held over its sub-steps and update: the spool is held too)."""
    ns = r_out.shape[0]
    n = x.shape[0]
    k = cfg[CFG_K_LIN]
    c = cfg[CFG_C_LIN]
    for i in range(ns):
        for j in range(n):
            jac[i, j] = 0.0
        r_out[i] = 0.0
        if cfg[CFG_NONLINEAR] == 0.0:
            vp_out[i] = 0.0
            continue
        defl = 0.0
        drate = 0.0
        for j in range(n):
            defl += geo_d[i, j] * x[j]
            drate += geo_v[i, j] * x[j]
        ix = xp_idx[i]
        xp = x[ix] if ix >= 0 else 0.0
        if flow_known:
            vp = vp_out[i]
        elif cfg[CFG_VALVE] != 0.0 and s_spool[i] != 0.0:
            vp = port_flow(s_spool[i], xp - defl, -drate, f0[i], sp, ap) / ap[AP_AREA]
        else:
            vp = 0.0
        vp_out[i] = vp
        x_tot = xp - defl
        v_l = -drate + ap[AP_LAM] * vp
        f_nl = gas_force_dynamic(x_tot, sp) + damper_force(v_l, sp) + end_stop_force(-defl, sp)
        f_lin = k * x_tot - c * drate
        r_out[i] = f_nl - f_lin
        dgas = gas_stiffness(x_tot, sp)
        c2 = sp[SP_C2_COMP] if v_l >= 0.0 else sp[SP_C2_EXT]
        ddamp = 2.0 * c2 * abs(v_l)
        des = sp[SP_STOP_K] if abs(defl) > sp[SP_TRAVEL] else 0.0
        g_d = -dgas - des + k  # dr/d(defl)
        g_v = -ddamp + c  # dr/d(defl rate)
        for j in range(n):
            jac[i, j] = g_d * geo_d[i, j] + g_v * geo_v[i, j]
        if ix >= 0:
            jac[i, ix] += dgas - k  # dr/d(x_p)


@njit(cache=True, error_model="numpy")
def friction_residual(
    x: np.ndarray, geo_v: np.ndarray, cfg: np.ndarray, fr_out: np.ndarray, jac: np.ndarray
) -> None:
    """Seal friction force [N] (ns,) on each strut at state ``x`` and its Jacobian (ns, n):
    ``Fc tanh(v/v_s) + c v`` at the compression velocity ``v = -defl_rate`` (the field
    vehicle's, :func:`fieldkit.plant.field.seal_friction`); zero on the linear strut."""
    ns = fr_out.shape[0]
    n = x.shape[0]
    fc, cv, vs = cfg[CFG_COULOMB], cfg[CFG_VISCOUS], cfg[CFG_VS]
    on = cfg[CFG_NONLINEAR] != 0.0 and (fc != 0.0 or cv != 0.0)
    for i in range(ns):
        for j in range(n):
            jac[i, j] = 0.0
        fr_out[i] = 0.0
        if not on:
            continue
        drate = 0.0
        for j in range(n):
            drate += geo_v[i, j] * x[j]
        fr_out[i] = seal_friction(-drate, fc, cv, vs)
        th = math.tanh(-drate / vs)
        g_v = -(fc / vs * (1.0 - th * th) + cv)  # dF/d(defl rate)
        for j in range(n):
            jac[i, j] = g_v * geo_v[i, j]


@njit(cache=True, error_model="numpy", fastmath=False)
def ekf_step(
    x: np.ndarray,
    p: np.ndarray,
    y_sel: np.ndarray,
    u: np.ndarray,
    s_spool: np.ndarray,
    ad: np.ndarray,
    bd: np.ndarray,
    ad_s: np.ndarray,
    bd_s: np.ndarray,
    qd: np.ndarray,
    c_m: np.ndarray,
    d_m: np.ndarray,
    y0: np.ndarray,
    r_var: np.ndarray,
    k_ss: np.ndarray,
    geo_d: np.ndarray,
    geo_v: np.ndarray,
    xp_idx: np.ndarray,
    f0: np.ndarray,
    cfg: np.ndarray,
    sp: np.ndarray,
    ap: np.ndarray,
    work: np.ndarray,
    iwork: np.ndarray,
) -> None:
    """One predict + update of the EKF, in place on the estimate ``x`` (n,) and its
    covariance ``p`` (n, n); ``y_sel`` the m measurements, ``u`` the known forces [N] and
    ``s_spool`` the valve openings held over the period that ends now. The mean is
    predicted in ``cfg[CFG_N_SUB]`` sub-steps (``ad_s``, ``bd_s``: the linear part over one
    sub-step); the covariance as ``cfg[CFG_COV]`` says (:data:`COV_MODES`); ``k_ss`` is the
    steady-state gain (n, m) of ``COV_STEADY``. ``work``: :func:`work_size` floats,
    ``iwork``: at least ``n`` int64 scratch."""
    n = x.shape[0]
    m = y_sel.shape[0]
    ns = u.shape[0]
    n_sub = int(cfg[CFG_N_SUB])
    mode = int(cfg[CFG_COV])
    dt_sub = cfg[CFG_DT] / n_sub
    o = 0
    fmat = work[o : o + n * n].reshape((n, n))
    o += n * n
    tmp = work[o : o + n * n].reshape((n, n))
    o += n * n
    hmat = work[o : o + m * n].reshape((m, n))
    o += m * n
    xn = work[o : o + n]
    o += n
    ph = work[o : o + n]
    o += n
    innov = work[o : o + m]
    o += m
    rr = work[o : o + ns]
    o += ns
    vp = work[o : o + ns]
    o += ns
    force = work[o : o + ns]
    o += ns
    jac = work[o : o + ns * n].reshape((ns, n))
    o += ns * n
    ftr = work[o : o + n * n].reshape((n, n))
    o += n * n
    fr = work[o : o + ns]
    o += ns
    frj = work[o : o + ns * n].reshape((ns, n))
    p_row = int(cfg[CFG_P_ROW])
    nz_col = iwork[:n]
    # --- predict the mean: x = Ad_s x + Bd_s (u + r(x)) + dt_s v_p per sub-step
    for it in range(n_sub):
        strut_residual(x, s_spool, geo_d, geo_v, xp_idx, f0, cfg, sp, ap, rr, jac, vp, it > 0)
        friction_residual(x, geo_v, cfg, fr, frj)
        for i in range(ns):
            rr[i] += fr[i]
            for j in range(n):
                jac[i, j] += frj[i, j]
        if it == 0 and mode == COV_EKF:
            # F = Ad + Bd dr/dx at the start of the period
            for i in range(n):
                for j in range(n):
                    acc = ad[i, j]
                    for q in range(ns):
                        acc += bd[i, q] * jac[q, j]
                    fmat[i, j] = acc
        if mode == COV_PRODUCT:
            # F <- (Ad_s + Bd_s dr/dx) F, the Jacobian of the sub-stepped map
            if it == 0:
                for i in range(n):
                    for j in range(n):
                        acc = ad_s[i, j]
                        for q in range(ns):
                            acc += bd_s[i, q] * jac[q, j]
                        fmat[i, j] = acc
            else:
                for i in range(n):
                    for j in range(n):
                        tmp[i, j] = 0.0
                    for q in range(n):
                        a_iq = ad_s[i, q]
                        for q2 in range(ns):
                            a_iq += bd_s[i, q2] * jac[q2, q]
                        if a_iq != 0.0:
                            for j in range(n):
                                tmp[i, j] += a_iq * fmat[q, j]
                for i in range(n):
                    for j in range(n):
                        fmat[i, j] = tmp[i, j]
        for i in range(ns):
            force[i] = u[i] + rr[i]
        # BLAS wants contiguous operands: a no-op on the contiguous arrays the observers
        # pass, a copy only where a caller hands in a strided view (same values either way)
        np.dot(np.ascontiguousarray(ad_s), np.ascontiguousarray(x), xn)
        for i in range(n):
            acc = xn[i]
            for q in range(ns):
                acc += bd_s[i, q] * force[q]
            xn[i] = acc
        for i in range(ns):
            if xp_idx[i] >= 0:
                xn[xp_idx[i]] += dt_sub * vp[i]
        for i in range(n):
            x[i] = xn[i]
    if mode != COV_STEADY:
        if mode == COV_LINEAR:
            for i in range(n):
                for j in range(n):
                    fmat[i, j] = ad[i, j]
        # P = F P F' + Qd by two BLAS products (numpy.dot: deterministic for one BLAS
        # build, and outside numba's compiled code, so a fresh compile and the cache agree)
        for i in range(n):
            for j in range(n):
                ftr[i, j] = fmat[j, i]
        np.dot(fmat, p, tmp)
        np.dot(tmp, ftr, p)
        for i in range(n):
            for j in range(i, n):
                v = 0.5 * (p[i, j] + p[j, i]) + qd[i, j]
                p[i, j] = v
                p[j, i] = v
    # --- update, linearised once at the prediction (batch EKF), one scalar at a time
    strut_residual(x, s_spool, geo_d, geo_v, xp_idx, f0, cfg, sp, ap, rr, jac, vp, True)
    friction_residual(x, geo_v, cfg, fr, frj)
    for i in range(ns):
        force[i] = u[i] + rr[i]
    for jm in range(m):
        pred = y0[jm]
        for j in range(n):
            pred += c_m[jm, j] * x[j]
        chamber = 0 <= p_row <= jm < p_row + 4  # a pressure row: no seal friction
        for q in range(ns):
            pred += d_m[jm, q] * (force[q] if chamber else force[q] + fr[q])
        innov[jm] = y_sel[jm] - pred
    if mode == COV_STEADY:
        for i in range(n):
            acc = 0.0
            for jm in range(m):
                if math.isfinite(innov[jm]):
                    acc += k_ss[i, jm] * innov[jm]
            x[i] += acc
        return
    for jm in range(m):
        chamber = 0 <= p_row <= jm < p_row + 4
        for j in range(n):
            acc = c_m[jm, j]
            for q in range(ns):
                acc += d_m[jm, q] * (jac[q, j] if chamber else jac[q, j] + frj[q, j])
            hmat[jm, j] = acc
    for j in range(n):
        xn[j] = x[j]  # the linearisation point
    for jm in range(m):
        e = innov[jm]
        if not math.isfinite(e):
            continue  # a reading marked missing (NaN): no update from it
        for j in range(n):
            e -= hmat[jm, j] * (x[j] - xn[j])
        s = r_var[jm]
        cnt = 0
        for j in range(n):
            if hmat[jm, j] != 0.0:
                nz_col[cnt] = j
                cnt += 1
        # ph = P h' as a sum of rows of the symmetric P (contiguous, vectorised)
        for i in range(n):
            ph[i] = 0.0
        for t in range(cnt):
            j = nz_col[t]
            h_j = hmat[jm, j]
            for i in range(n):
                ph[i] += h_j * p[j, i]
        for t in range(cnt):
            j = nz_col[t]
            s += hmat[jm, j] * ph[j]
        inv = 1.0 / s
        for i in range(n):
            x[i] += ph[i] * inv * e
        for i in range(n):
            ki = ph[i] * inv
            for j in range(n):
                p[i, j] -= ki * ph[j]
    for i in range(n):
        for j in range(i + 1, n):
            v = 0.5 * (p[i, j] + p[j, i])
            p[i, j] = v
            p[j, i] = v


@njit(cache=True)
def work_size(n: int, m: int, ns: int) -> int:
    """Length of the scratch vector :func:`ekf_step` needs."""
    return 3 * n * n + m * n + 2 * n + m + 4 * ns + 2 * ns * n


@njit(cache=True, error_model="numpy", fastmath=False)
def ekf_run(
    x: np.ndarray,
    p: np.ndarray,
    y_sel: np.ndarray,
    u: np.ndarray,
    s_spool: np.ndarray,
    ad: np.ndarray,
    bd: np.ndarray,
    ad_s: np.ndarray,
    bd_s: np.ndarray,
    qd: np.ndarray,
    c_m: np.ndarray,
    d_m: np.ndarray,
    y0: np.ndarray,
    r_var: np.ndarray,
    k_ss: np.ndarray,
    geo_d: np.ndarray,
    geo_v: np.ndarray,
    xp_idx: np.ndarray,
    f0: np.ndarray,
    cfg: np.ndarray,
    sp: np.ndarray,
    ap: np.ndarray,
    h_out: np.ndarray,
    out: np.ndarray,
    work: np.ndarray,
) -> int:
    """Filter a whole record: ``y_sel`` (N, m), ``u`` and ``s_spool`` (N, ns); writes the
    outputs ``h_out @ x`` (N, n_out) into ``out``. Returns -1, or the first sample at which
    the estimate stopped being finite."""
    n = x.shape[0]
    iwork = np.zeros(n, dtype=np.int64)
    for k in range(y_sel.shape[0]):
        ekf_step(
            x, p, y_sel[k], u[k], s_spool[k], ad, bd, ad_s, bd_s, qd, c_m, d_m, y0, r_var,
            k_ss, geo_d, geo_v, xp_idx, f0, cfg, sp, ap, work, iwork,
        )  # fmt: skip
        for i in range(h_out.shape[0]):
            acc = 0.0
            for j in range(n):
                acc += h_out[i, j] * x[j]
            out[k, i] = acc
        if not math.isfinite(x[0]):
            return k
    return -1


def empty_work(n: int, m: int, ns: int) -> np.ndarray:
    """Scratch vector for :func:`ekf_step`."""
    return np.zeros(work_size(n, m, ns))


# --- in the loop: the EKF as a controller's observer ----------------------------------
# Packed parameters ``pe`` of the in-loop filter (written by
# :func:`fieldkit.control.observer_nonlinear.pack_inloop`): ``pe[IL_N] = n`` states,
# ``pe[IL_M] = m`` measurements, the settings ``cfg`` (N_CFG) from ``IL_CFG``, then row-major
# y_index (m), y_scale (m), Ad, Bd, Ad_s, Bd_s, Qd, C, D, y0, r, K_ss, geo_d, geo_v,
# xp_idx (4), f0 (4), sp (N_SP), ap (N_AP), H (N_OUT, n). Its slice of the controller state
# ``s[off:]`` starts with the linear observer's fixed layout (outputs ``OBS_VS`` ..
# ``OBS_BODY_RATE``, ``OBS_U``, the estimate at ``OBS_X``), so a control law reads either
# observer by the same constants; then the covariance P (n*n), the spool opening and its
# command (4 + 4) of the filter's own valve model, the scratch of :func:`ekf_step` and the
# per-tick inputs (m + 8).
IL_N = 0
"""Index of the number of states n in the packed in-loop filter."""
IL_M = 1
"""Index of the number of measurements m."""
IL_CFG = 2
"""Start of the settings vector (:data:`N_CFG` values, ``CFG_*``)."""
_IL_NS = 4
"""Struts (force inputs)."""


@njit(cache=True)
def _il_offsets(n: int, m: int) -> tuple[int, ...]:
    """Start of each packed array of the in-loop filter, in the order of the layout, and
    the end of the last (20 values; plain arithmetic, no allocation: called every tick)."""
    y_index = IL_CFG + N_CFG
    y_scale = y_index + m
    ad = y_scale + m
    bd = ad + n * n
    ad_s = bd + n * 4
    bd_s = ad_s + n * n
    qd = bd_s + n * 4
    c_m = qd + n * n
    d_m = c_m + m * n
    y0 = d_m + m * 4
    r_var = y0 + m
    k_ss = r_var + m
    geo_d = k_ss + n * m
    geo_v = geo_d + 4 * n
    xp_idx = geo_v + 4 * n
    f0 = xp_idx + 4
    sp = f0 + 4
    ap = sp + N_SP
    h = ap + N_AP
    end = h + N_OUT * n
    return (y_index, y_scale, ad, bd, ad_s, bd_s, qd, c_m, d_m, y0, r_var, k_ss, geo_d,
            geo_v, xp_idx, f0, sp, ap, h, end)  # fmt: skip


def inloop_packed_size(n: int, m: int) -> int:
    """Length of the packed in-loop filter of n states and m measurements."""
    return int(_il_offsets(n, m)[-1])


def inloop_state_size(n: int, m: int) -> int:
    """Length of the in-loop filter's slice of the controller state."""
    return OBS_X + n + n * n + 8 + work_size(n, m, _IL_NS) + m + 8


@njit(cache=True, error_model="numpy", fastmath=False)
def inloop_step(pe: np.ndarray, s: np.ndarray, off: int, y: np.ndarray) -> None:
    """Advance the in-loop EKF by one control tick on the measurement vector ``y``
    (layout of :mod:`fieldkit.core.signals`) and write its outputs into ``s[off:]``.

    The period that ends now ran under the force recorded by :func:`inloop_set_input` at
    the last tick (ideal actuator: a known force; valve: no force, the spool of the
    filter's own valve model instead). That spool follows the driver's command through its
    first-order lag; the filter takes the lag's exact mean over the period as the opening
    held over it (the injected oil is the flow's integral, and the flow follows the
    opening)."""
    n = int(pe[IL_N])
    m = int(pe[IL_M])
    o = _il_offsets(n, m)
    cfg = pe[IL_CFG : IL_CFG + N_CFG]
    y_index = pe[o[0] : o[0] + m]
    y_scale = pe[o[1] : o[1] + m]
    ad = pe[o[2] : o[3]].reshape((n, n))
    bd = pe[o[3] : o[4]].reshape((n, 4))
    ad_s = pe[o[4] : o[5]].reshape((n, n))
    bd_s = pe[o[5] : o[6]].reshape((n, 4))
    qd = pe[o[6] : o[7]].reshape((n, n))
    c_m = pe[o[7] : o[8]].reshape((m, n))
    d_m = pe[o[8] : o[9]].reshape((m, 4))
    y0 = pe[o[9] : o[10]]
    r_var = pe[o[10] : o[11]]
    k_ss = pe[o[11] : o[12]].reshape((n, m))
    geo_d = pe[o[12] : o[13]].reshape((4, n))
    geo_v = pe[o[13] : o[14]].reshape((4, n))
    xp_idx = np.empty(4, dtype=np.int64)
    for i in range(4):
        xp_idx[i] = int(pe[o[14] + i])
    f0 = pe[o[15] : o[16]]
    sp = pe[o[16] : o[17]]
    ap = pe[o[17] : o[18]]
    h = pe[o[18] : o[19]].reshape((N_OUT, n))
    x0 = off + OBS_X
    p0 = x0 + n
    sp0 = p0 + n * n
    w0 = sp0 + 8
    nw = work_size(n, m, _IL_NS)
    i0 = w0 + nw
    x = s[x0 : x0 + n]
    p = s[p0 : p0 + n * n].reshape((n, n))
    work = s[w0 : w0 + nw]
    y_sel = s[i0 : i0 + m]
    u_in = s[i0 + m : i0 + m + 4]
    spool = s[i0 + m + 4 : i0 + m + 8]
    for j in range(m):
        y_sel[j] = y[int(y_index[j])] / y_scale[j]
    dt = cfg[CFG_DT]
    valve = cfg[CFG_VALVE] != 0.0
    for i in range(4):
        if valve:
            s_start = s[sp0 + i]
            s_cmd = s[sp0 + 4 + i]
            if s_start == s_cmd:
                spool[i] = s_cmd
            else:
                decay = math.exp(-dt / ap[AP_TAU])
                spool[i] = s_cmd + (s_start - s_cmd) * ap[AP_TAU] / dt * (1.0 - decay)
                s[sp0 + i] = s_cmd + (s_start - s_cmd) * decay
            u_in[i] = 0.0
        else:
            spool[i] = 0.0
            u_in[i] = s[off + OBS_U + i]
    iwork = np.empty(n, dtype=np.int64)
    ekf_step(
        x, p, y_sel, u_in, spool, ad, bd, ad_s, bd_s, qd, c_m, d_m, y0, r_var, k_ss,
        geo_d, geo_v, xp_idx, f0, cfg, sp, ap, work, iwork,
    )  # fmt: skip
    for i in range(N_OUT):
        acc = 0.0
        for j in range(n):
            acc += h[i, j] * x[j]
        s[off + i] = acc


@njit(cache=True, error_model="numpy")
def inloop_set_input(pe: np.ndarray, s: np.ndarray, off: int, u: np.ndarray) -> None:
    """Record the commanded forces ``u`` [N] (FL..RR) for the coming period; under the
    valve also the spool command the valve driver makes of them
    (:func:`fieldkit.plant.actuator.driver_command`), evaluated at the filter's estimate
    of the strut deflection, its rate and the charged oil, as the engine's driver does at
    the true state."""
    n = int(pe[IL_N])
    m = int(pe[IL_M])
    for i in range(4):
        s[off + OBS_U + i] = u[i]
    if pe[IL_CFG + CFG_VALVE] == 0.0:
        return
    o = _il_offsets(n, m)
    sp = pe[o[16] : o[17]]
    ap = pe[o[17] : o[18]]
    x0 = off + OBS_X
    sc0 = x0 + n + n * n + 4
    for i in range(4):
        ix = int(pe[o[14] + i])
        x_p = s[x0 + ix] if ix >= 0 else 0.0
        x_l = -s[off + OBS_DEFL + i]
        v_l = -s[off + OBS_DEFL_RATE + i]
        s[sc0 + i] = driver_command(u[i], x_l, v_l, x_p, sp, ap)
