"""Compiled kernel of :class:`fieldkit.control.fuzzy_controller.FuzzyController`.

Kept apart from the controller class so that :mod:`fieldkit.control.kernels` can import it
without importing the controller base class (which itself imports ``kernels``).

Parameter layout (offsets ``P_*``): universe mode (0 fixed, 1 classic, 2 FNN), allocation
(0 corner, 1 body), ``E``, ``C``, classic ``tau1, eps1, tau2, eps2``, damper compensation
``gamma``, observer state length, channel count, the own force limit [N], per channel
(acc scale, vel scale, force scale), per corner ``c_eq`` [N s/m], the 4 x 3 force split,
49 x 3 consequents, 126 FNN parameters, the index of the full-state gain (0: none), then
the packed observer and, when there is one, the (4, n) full-state gain row-major [N per
state unit]. The observer's slice of
the state is ``s[0:n_obs]``, then one tick counter ``s[n_obs]``, then the FNN's scratch
(:data:`~fieldkit.control.fnn.FNN_WORK` floats, no meaning between ticks): the step
allocates nothing.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from fieldkit.control.fnn import FNN_WORK, fnn_eval
from fieldkit.control.fnn import N_PARAMS as FNN_N_PARAMS
from fieldkit.control.fuzzy import N_RULES, classic_alpha, ts_infer
from fieldkit.control.observer_kernel import (
    OBS_BODY_RATE,
    OBS_DEFL_RATE,
    OBS_VS,
    observer_set_input,
    observer_step,
    subtract_state_feedback,
)
from fieldkit.core.signals import (
    D_ALPHA1,
    D_ALPHA2,
    D_BETA,
    D_MODE,
    Y_BODY_ACC,
    Y_CORNER_ACC,
    Y_PITCH_ACC,
    Y_ROLL_ACC,
)

D_X1 = 4
"""Diagnostics slot: normalised acceleration input of the channel logged this tick."""
D_X2 = 5
"""Diagnostics slot: normalised velocity input of that channel."""
D_CHANNEL = 6
"""Diagnostics slot: which channel (0..2 heave/pitch/roll, or 0..3 corners FL..RR)."""
P_UNIVERSE = 0
P_ALLOC = 1
P_E = 2
P_C = 3
P_ALPHA = 4  # tau1, eps1, tau2, eps2
P_GAMMA = 8
P_OBS_LEN = 9
P_NCH = 10
P_F_MAX = 11  # own saturation of each corner command [N] (1e300: none)
P_SCALE = 12  # 4 channels x (acc scale, vel scale, force scale)
P_CEQ = 24  # 4 corners, linear-equivalent strut damping [N s/m]
P_SPLIT = 28  # 4 x 3 body-to-corner force split, row-major
P_CONS = 40  # 49 x 3 consequents
P_FNN = P_CONS + 3 * N_RULES  # 126 FNN parameters
P_STATE_K = P_FNN + FNN_N_PARAMS  # index of the (4, n) state gain after the observer (0: none)
P_OBS = P_STATE_K + 1  # observer parameter vector (then the state gain, when there is one)
"""Offsets into the packed parameter vector of
:class:`fieldkit.control.fuzzy_controller.FuzzyController`."""


def force_split(a_m: float, b_m: float, track_m: float) -> np.ndarray:
    """Least-norm map from body generalised forces to the four corner forces.

    Parameters
    ----------
    a_m, b_m
        Distances from the centre of mass to the front and rear axle [m].
    track_m
        Track width [m].

    Returns
    -------
    numpy.ndarray
        ``S`` of shape (4, 3) with ``f = S @ [F_heave [N], M_pitch [N m], M_roll [N m]]``.
        By virtual work with the corner displacements of Eq. (5) (front ``-a phi``, rear
        ``+b phi``, left ``+l/2 theta``), ``B = [[1,1,1,1], [-a,-a,b,b],
        [l/2,-l/2,l/2,-l/2]]`` and ``S = B^T (B B^T)^-1`` (so ``B S = I``).
    """
    h = track_m / 2.0
    bmat = np.array(
        [[1.0, 1.0, 1.0, 1.0], [-a_m, -a_m, b_m, b_m], [h, -h, h, -h]],
    )
    return np.asarray(bmat.T @ np.linalg.inv(bmat @ bmat.T))


@njit(cache=True)
def _channel(
    p: np.ndarray, ch: int, acc: float, vel: float, work: np.ndarray
) -> tuple[float, float, float, float, float, float]:
    """One fuzzy channel: physical inputs -> (output [N or N m], alpha1, alpha2, beta,
    x1_n, x2_n), the last two the normalised inputs (universe units). ``work`` is the
    FNN's scratch."""
    e = p[P_E]
    c = p[P_C]
    o = P_SCALE + 3 * ch
    x1 = e * acc / p[o]
    x2 = e * vel / p[o + 1]
    x1 = min(max(x1, -e), e)
    x2 = min(max(x2, -e), e)
    mode = int(p[P_UNIVERSE])
    if mode == 0:
        a1 = 1.0
        a2 = 1.0
    elif mode == 1:
        a1 = classic_alpha(x1, e, p[P_ALPHA], p[P_ALPHA + 1])
        a2 = classic_alpha(x2, e, p[P_ALPHA + 2], p[P_ALPHA + 3])
    else:
        a1, a2 = fnn_eval(p, P_FNN, x1, x2, work)
    beta = np.sqrt(a1 * a2)
    cons = p[P_CONS : P_CONS + 3 * N_RULES].reshape((N_RULES, 3))
    y = ts_infer(x1, x2, a1, a2, beta, cons, e, c)
    return p[o + 2] * y / c, a1, a2, beta, x1, x2


@njit(cache=True)
def fuzzy_step(
    p: np.ndarray, s: np.ndarray, y: np.ndarray, dt: float, u: np.ndarray, d: np.ndarray
) -> None:
    """One control tick of :class:`fieldkit.control.fuzzy_controller.FuzzyController`
    (kernel contract of :mod:`fieldkit.control.kernels`)."""
    obs = p[P_OBS:]
    observer_step(obs, s, 0, y)
    alloc = int(p[P_ALLOC])
    n_obs = int(p[P_OBS_LEN])
    nch = int(p[P_NCH])
    # slots 4..6 of d: the normalised inputs of one channel per tick, in rotation (channel
    # in slot 6), so a logged run yields FNN training samples from every channel
    log_ch = int(s[n_obs]) % nch
    work = s[n_obs + 1 : n_obs + 1 + FNN_WORK]
    x1_log = 0.0
    x2_log = 0.0
    a1 = a2 = beta = 0.0
    if alloc == 1:
        f_h, a1, a2, beta, x1, x2 = _channel(p, 0, y[Y_BODY_ACC], s[OBS_BODY_RATE], work)
        if log_ch == 0:
            x1_log, x2_log = x1, x2
        m_p, _, _, _, x1, x2 = _channel(p, 1, y[Y_PITCH_ACC], s[OBS_BODY_RATE + 1], work)
        if log_ch == 1:
            x1_log, x2_log = x1, x2
        m_r, _, _, _, x1, x2 = _channel(p, 2, y[Y_ROLL_ACC], s[OBS_BODY_RATE + 2], work)
        if log_ch == 2:
            x1_log, x2_log = x1, x2
        for i in range(4):
            o = P_SPLIT + 3 * i
            u[i] = p[o] * f_h + p[o + 1] * m_p + p[o + 2] * m_r
    else:
        for i in range(4):
            f, b1, b2, bb, x1, x2 = _channel(p, i, y[Y_CORNER_ACC + i], s[OBS_VS + i], work)
            u[i] = f
            if i == 0:
                a1, a2, beta = b1, b2, bb
            if i == log_ch:
                x1_log, x2_log = x1, x2
    k_at = int(p[P_STATE_K])
    if k_at > 0:  # the rule-independent full-state term of the consequents
        subtract_state_feedback(p, k_at, int(obs[0]), s, 0, u)
    gamma = p[P_GAMMA]
    if gamma != 0.0:
        for i in range(4):
            u[i] += gamma * p[P_CEQ + i] * s[OBS_DEFL_RATE + i]
    f_max = p[P_F_MAX]
    for i in range(4):
        u[i] = min(max(u[i], -f_max), f_max)
    observer_set_input(s, 0, u)
    d[D_ALPHA1] = a1
    d[D_ALPHA2] = a2
    d[D_BETA] = beta
    d[D_MODE] = 1.0
    d[D_X1] = x1_log
    d[D_X2] = x2_log
    d[D_CHANNEL] = float(log_ch)
    s[n_obs] = float(log_ch + 1)
