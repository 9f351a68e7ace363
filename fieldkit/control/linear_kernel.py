"""Compiled kernels of the linear peers (skyhook, LQR); see :mod:`fieldkit.control.linear`.

Kept apart from the controller classes so that :mod:`fieldkit.control.kernels` can import
the step functions without importing the classes (which import ``kernels`` themselves).
Each step runs the observer first (its slice at ``s[0:]``), then the control law, then
records the command it applied. The observer is the steady-state linear Kalman filter
(:func:`fieldkit.control.observer_kernel.observer_step`; ``skyhook_step``, ``lqr_step``) or
the extended one of the nonlinear observer
(:func:`fieldkit.control.observer_nonlinear_kernel.inloop_step`; ``skyhook_ekf_step``,
``lqr_ekf_step``); both keep their outputs in the same layout (``OBS_*``), so one law serves
both. Each step logs the observer's body rates in the diagnostics (``D_EST_*``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from fieldkit.control import observer_kernel as ok
from fieldkit.control import observer_nonlinear_kernel as onk

# --- packed layouts -----------------------------------------------------------------
SK_C_SKY, SK_C_PITCH, SK_C_ROLL, SK_C_CANCEL, SK_F_MAX = 0, 1, 2, 3, 4
SK_W = 5  # (4, 3) allocation, row-major
SK_OBS = 17  # observer parameter vector from here on
LQ_F_MAX, LQ_N = 0, 1
LQ_K = 2  # (4, n) gain, row-major; observer after it

# --- diagnostics slots of the peers (the free slots 4..7 of fieldkit.core.signals) ---
D_EST_HEAVE_RATE = 4
"""The observer's body heave velocity at the tick [m/s]."""
D_EST_PITCH_RATE = 5
"""The observer's pitch rate [rad/s]."""
D_EST_ROLL_RATE = 6
"""The observer's roll rate [rad/s]."""


@njit(cache=True)
def _saturate(u: np.ndarray, f_max: float) -> None:
    for i in range(4):
        if u[i] > f_max:
            u[i] = f_max
        elif u[i] < -f_max:
            u[i] = -f_max


@njit(cache=True)
def _log_estimate(s: np.ndarray, d: np.ndarray) -> None:
    d[3] = 1.0
    d[D_EST_HEAVE_RATE] = s[ok.OBS_BODY_RATE]
    d[D_EST_PITCH_RATE] = s[ok.OBS_BODY_RATE + 1]
    d[D_EST_ROLL_RATE] = s[ok.OBS_BODY_RATE + 2]


@njit(cache=True)
def _skyhook_law(p: np.ndarray, s: np.ndarray, u: np.ndarray) -> None:
    """Body-mode skyhook on the observer outputs in ``s[0:]`` (layout ``SK_*``)."""
    g0 = -p[SK_C_SKY] * s[ok.OBS_BODY_RATE]
    g1 = -p[SK_C_PITCH] * s[ok.OBS_BODY_RATE + 1]
    g2 = -p[SK_C_ROLL] * s[ok.OBS_BODY_RATE + 2]
    for i in range(4):
        w = SK_W + 3 * i
        u[i] = p[w] * g0 + p[w + 1] * g1 + p[w + 2] * g2
        u[i] += p[SK_C_CANCEL] * s[ok.OBS_DEFL_RATE + i]
    _saturate(u, p[SK_F_MAX])


@njit(cache=True)
def _lqr_law(p: np.ndarray, s: np.ndarray, u: np.ndarray) -> None:
    """``u = -K x_hat`` on the first ``LQ_N`` states of the observer's estimate."""
    n = int(p[LQ_N])
    for i in range(4):
        u[i] = 0.0
    ok.subtract_state_feedback(p, LQ_K, n, s, 0, u)
    _saturate(u, p[LQ_F_MAX])


@njit(cache=True)
def skyhook_step(p: np.ndarray, s: np.ndarray, y: np.ndarray, u: np.ndarray, d: np.ndarray) -> None:
    """One tick of the body-mode skyhook (layout ``SK_*``; observer slice at s[0:])."""
    po = p[SK_OBS:]
    ok.observer_step(po, s, 0, y)
    _skyhook_law(p, s, u)
    ok.observer_set_input(s, 0, u)
    _log_estimate(s, d)


@njit(cache=True)
def lqr_step(p: np.ndarray, s: np.ndarray, y: np.ndarray, u: np.ndarray, d: np.ndarray) -> None:
    """One tick of the observer-based LQR (layout ``LQ_*``; observer slice at s[0:])."""
    n = int(p[LQ_N])
    po = p[LQ_K + 4 * n :]
    ok.observer_step(po, s, 0, y)
    _lqr_law(p, s, u)
    ok.observer_set_input(s, 0, u)
    _log_estimate(s, d)


@njit(cache=True)
def skyhook_ekf_step(
    p: np.ndarray, s: np.ndarray, y: np.ndarray, u: np.ndarray, d: np.ndarray
) -> None:
    """One tick of the skyhook on the extended Kalman observer (layout ``SK_*``, the
    packed in-loop filter from ``SK_OBS``; its slice at s[0:])."""
    po = p[SK_OBS:]
    onk.inloop_step(po, s, 0, y)
    _skyhook_law(p, s, u)
    onk.inloop_set_input(po, s, 0, u)
    _log_estimate(s, d)


@njit(cache=True)
def lqr_ekf_step(p: np.ndarray, s: np.ndarray, y: np.ndarray, u: np.ndarray, d: np.ndarray) -> None:
    """One tick of the LQR on the extended Kalman observer (layout ``LQ_*``, the packed
    in-loop filter after the gain; its slice at s[0:])."""
    n = int(p[LQ_N])
    po = p[LQ_K + 4 * n :]
    onk.inloop_step(po, s, 0, y)
    _lqr_law(p, s, u)
    onk.inloop_set_input(po, s, 0, u)
    _log_estimate(s, d)
