"""Compiled kernels of the linear peers (skyhook, LQR); see :mod:`fieldkit.control.linear`.

Kept apart from the controller classes so that :mod:`fieldkit.control.kernels` can import
the step functions without importing the classes (which import ``kernels`` themselves).
Each step runs the observer first (:func:`fieldkit.control.observer_kernel.observer_step`,
its slice at ``s[0:]``), then the control law, then records the command it applied.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from fieldkit.control import observer_kernel as ok

# --- packed layouts -----------------------------------------------------------------
SK_C_SKY, SK_C_PITCH, SK_C_ROLL, SK_C_CANCEL, SK_F_MAX = 0, 1, 2, 3, 4
SK_W = 5  # (4, 3) allocation, row-major
SK_OBS = 17  # observer parameter vector from here on
LQ_F_MAX, LQ_N = 0, 1
LQ_K = 2  # (4, n) gain, row-major; observer after it


@njit(cache=True)
def _saturate(u: np.ndarray, f_max: float) -> None:
    for i in range(4):
        if u[i] > f_max:
            u[i] = f_max
        elif u[i] < -f_max:
            u[i] = -f_max


@njit(cache=True)
def skyhook_step(p: np.ndarray, s: np.ndarray, y: np.ndarray, u: np.ndarray, d: np.ndarray) -> None:
    """One tick of the body-mode skyhook (layout ``SK_*``; observer slice at s[0:])."""
    po = p[SK_OBS:]
    ok.observer_step(po, s, 0, y)
    g0 = -p[SK_C_SKY] * s[ok.OBS_BODY_RATE]
    g1 = -p[SK_C_PITCH] * s[ok.OBS_BODY_RATE + 1]
    g2 = -p[SK_C_ROLL] * s[ok.OBS_BODY_RATE + 2]
    for i in range(4):
        w = SK_W + 3 * i
        u[i] = p[w] * g0 + p[w + 1] * g1 + p[w + 2] * g2
        u[i] += p[SK_C_CANCEL] * s[ok.OBS_DEFL_RATE + i]
    _saturate(u, p[SK_F_MAX])
    ok.observer_set_input(s, 0, u)
    d[3] = 1.0


@njit(cache=True)
def lqr_step(p: np.ndarray, s: np.ndarray, y: np.ndarray, u: np.ndarray, d: np.ndarray) -> None:
    """One tick of the observer-based LQR (layout ``LQ_*``; observer slice at s[0:])."""
    n = int(p[LQ_N])
    po = p[LQ_K + 4 * n :]
    ok.observer_step(po, s, 0, y)
    for i in range(4):
        u[i] = 0.0
    ok.subtract_state_feedback(p, LQ_K, n, s, 0, u)
    _saturate(u, p[LQ_F_MAX])
    ok.observer_set_input(s, 0, u)
    d[3] = 1.0
