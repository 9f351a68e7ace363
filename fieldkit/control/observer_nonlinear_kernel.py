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

from fieldkit.plant.actuator import AP_AREA, AP_LAM, port_flow
from fieldkit.plant.strut import (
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
N_CFG = 7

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
    nz_col = iwork[:n]
    # --- predict the mean: x = Ad_s x + Bd_s (u + r(x)) + dt_s v_p per sub-step
    for it in range(n_sub):
        strut_residual(x, s_spool, geo_d, geo_v, xp_idx, f0, cfg, sp, ap, rr, jac, vp, it > 0)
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
        np.dot(ad_s, x, xn)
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
    for i in range(ns):
        force[i] = u[i] + rr[i]
    for jm in range(m):
        pred = y0[jm]
        for j in range(n):
            pred += c_m[jm, j] * x[j]
        for q in range(ns):
            pred += d_m[jm, q] * force[q]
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
        for j in range(n):
            acc = c_m[jm, j]
            for q in range(ns):
                acc += d_m[jm, q] * jac[q, j]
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


def work_size(n: int, m: int, ns: int) -> int:
    """Length of the scratch vector :func:`ekf_step` needs."""
    return 3 * n * n + m * n + 2 * n + m + 3 * ns + ns * n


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
