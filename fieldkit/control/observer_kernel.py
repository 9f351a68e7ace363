"""Compiled step of the steady-state Kalman observer, for use inside closed-loop runs.

The observer is designed in Python (:mod:`fieldkit.control.observer`) and packed into one
float64 parameter vector ``p`` by :func:`pack_matrices` (or
:func:`fieldkit.control.observer.observer_pack`). Inside a controller kernel it is advanced
once per control tick by :func:`observer_step`, which keeps its estimate in a slice of the
controller's state vector ``s`` starting at ``s_offset``.

Layout of the observer's slice ``s[s_offset : s_offset + observer_state_size(p)]``
(fixed-size outputs first, so a controller can read them by the constants below whatever
the size of the observer's model):

========================  =====  ==========================================================
constant                  size   content
========================  =====  ==========================================================
``OBS_VS``                4      corner sprung velocities FL..RR (strut tops) [m/s]
``OBS_VU``                4      unsprung (wheel) velocities FL..RR [m/s]
``OBS_DEFL``              4      strut deflections z_s - z_u FL..RR [m]
``OBS_DEFL_RATE``         4      strut deflection rates FL..RR [m/s]
``OBS_BODY_RATE``         3      body heave velocity [m/s], pitch rate, roll rate [rad/s]
``OBS_U``                 4      active force applied since the last tick FL..RR [N]
``OBS_X``                 n      full state estimate of the observer's model
(scratch)                 n + m  next estimate and selected measurements (no meaning between ticks)
========================  =====  ==========================================================

Use inside a controller kernel::

    observer_step(p_obs, s, off, y)          # estimate at this tick
    v = s[off + OBS_VS + i]                  # read what the controller needs
    ...compute u...
    observer_set_input(s, off, u)            # tell the observer the force now applied

If a controller never calls :func:`observer_set_input` the observer assumes zero active
force, which is correct only for the passive plant.

The step is the steady-state Kalman recursion with the force ``u_prev`` held over the
last control period (the engine builds ``y`` before the controller computes its new force),
evaluated in its fused form ``x = F x + G u_prev + K y_sel`` and the outputs ``H x`` from
the non-zero entries of ``H`` only (``docs/control.md``, "The Kalman observer").

Layout of ``p``::

    p[0] = n (model states), p[1] = m (measurements), p[2..2+m) = indices into y
    then Ad (n*n), Bd (n*4), C (m*n), D (m*4), K (n*m), H (N_OUT*n), all row-major
    (the model as designed, for readers and tests),
    then F (n*n), G (n*4) (the fused recursion the kernel runs),
    then nnz, and nnz triplets (row, column, value) of H.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from fieldkit.core.errors import ControllerError

OBS_VS = 0
"""Offset of the four corner sprung velocities FL..RR [m/s]."""
OBS_VU = 4
"""Offset of the four unsprung velocities FL..RR [m/s]."""
OBS_DEFL = 8
"""Offset of the four strut deflections z_s - z_u FL..RR [m]."""
OBS_DEFL_RATE = 12
"""Offset of the four strut deflection rates FL..RR [m/s]."""
OBS_BODY_RATE = 16
"""Offset of heave velocity [m/s], pitch rate [rad/s], roll rate [rad/s]."""
OBS_U = 19
"""Offset of the four active forces FL..RR [N] applied since the last tick."""
OBS_X = 23
"""Offset of the full state estimate (length ``n = int(p[0])``)."""
N_OUT = 19
"""Number of output rows of ``H`` (OBS_VS .. OBS_BODY_RATE, in that order)."""
_N_U = 4
"""Number of force inputs (one active force per corner)."""
HEADER = 2
"""Number of header entries before the measurement index list."""


def pack_matrices(
    ad: np.ndarray,
    bd: np.ndarray,
    c: np.ndarray,
    d: np.ndarray,
    k: np.ndarray,
    h: np.ndarray,
    y_index: np.ndarray,
) -> np.ndarray:
    """Pack a discrete steady-state observer into the kernel's parameter vector.

    Parameters
    ----------
    ad, bd
        Discrete model ``x+ = Ad x + Bd u``; shapes (n, n), (n, 4).
    c, d
        Measurement model ``y_sel = C x + D u``; shapes (m, n), (m, 4).
    k
        Steady-state Kalman gain, shape (n, m).
    h
        Output map, shape (N_OUT, n): rows in the order of the ``OBS_*`` outputs.
    y_index
        The m indices into the measurement vector ``y`` (``fieldkit.core.signals.Y_*``).

    Returns
    -------
    numpy.ndarray
        The parameter vector ``p`` (float64).
    """
    n = ad.shape[0]
    m = c.shape[0]
    shapes = {
        "Ad": (ad.shape, (n, n)),
        "Bd": (bd.shape, (n, _N_U)),
        "C": (c.shape, (m, n)),
        "D": (d.shape, (m, _N_U)),
        "K": (k.shape, (n, m)),
        "H": (h.shape, (N_OUT, n)),
        "y_index": (np.shape(y_index), (m,)),
    }
    for name, (got, want) in shapes.items():
        if got != want:
            raise ControllerError(
                f"observer matrix {name} has shape {got}, expected {want}; "
                "build the observer with fieldkit.control.observer.observer_pack"
            )
    ikc = np.eye(n) - k @ c
    f = ikc @ ad
    g = ikc @ bd - k @ d
    rows, cols = np.nonzero(h)
    trip = np.column_stack([rows, cols, h[rows, cols]]).ravel()
    parts = [
        np.array([float(n), float(m)]),
        np.asarray(y_index, dtype=np.float64),
        ad.ravel(),
        bd.ravel(),
        c.ravel(),
        d.ravel(),
        k.ravel(),
        h.ravel(),
        f.ravel(),
        g.ravel(),
        np.array([float(len(rows))]),
        trip,
    ]
    return np.ascontiguousarray(np.concatenate(parts), dtype=np.float64)


def unpack_matrices(p: np.ndarray) -> tuple[np.ndarray, ...]:
    """The designed model of a packed observer: ``(Ad, Bd, C, D, K, H, y_index)``.

    Reads the leading part of the layout, so it also reads vectors that end after ``H``
    (without the fused recursion).
    """
    p = np.asarray(p, dtype=np.float64)
    try:
        n = int(p[0])
        m = int(p[1])
    except (IndexError, ValueError) as err:
        raise ControllerError(f"packed observer is too short ({p.size} values)") from err
    o = HEADER + m
    shapes = ((n, n), (n, _N_U), (m, n), (m, _N_U), (n, m), (N_OUT, n))
    need = o + sum(a * b for a, b in shapes)
    if n < 1 or m < 1 or p.size < need:
        raise ControllerError(
            f"packed observer holds {p.size} values, its header (n={n}, m={m}) needs at "
            f"least {need}; rebuild it with fieldkit.control.observer.observer_pack"
        )
    mats = []
    for shape in shapes:
        size = shape[0] * shape[1]
        mats.append(p[o : o + size].reshape(shape).copy())
        o += size
    return (*mats, p[HEADER : HEADER + m].astype(np.int64))


def repack(p: np.ndarray) -> np.ndarray:
    """A packed observer in the current layout (a no-op on a current one, bit for bit)."""
    ad, bd, c, d, k, h, y_index = unpack_matrices(p)
    return pack_matrices(ad, bd, c, d, k, h, y_index)


def observer_state_size(p: np.ndarray) -> int:
    """Length of the observer's slice of the controller state for packed ``p``."""
    n = int(p[0])
    m = int(p[1])
    return OBS_X + 2 * n + m


@njit(cache=True)
def observer_set_input(s: np.ndarray, s_offset: int, u: np.ndarray) -> None:
    """Record the active forces ``u`` [N] (FL..RR) that will act until the next tick."""
    for i in range(_N_U):
        s[s_offset + OBS_U + i] = u[i]


@njit(cache=True)
def subtract_state_feedback(
    p: np.ndarray, at: int, n: int, s: np.ndarray, s_offset: int, u: np.ndarray
) -> None:
    """``u -= K x_hat`` for the four corners: ``K`` (4, n) row-major in ``p`` from index
    ``at`` [N per state unit], ``x_hat`` the observer's estimate in the slice at
    ``s_offset`` (the LQR peer's law, and the full-state term of the fuzzy consequents)."""
    x0 = s_offset + OBS_X
    for i in range(_N_U):
        acc = 0.0
        row = at + i * n
        for j in range(n):
            acc += p[row + j] * s[x0 + j]
        u[i] -= acc


# No value-changing fastmath: a fresh compile and numba's cache must give the same bits.
@njit(cache=True, fastmath=False)
def observer_step(p: np.ndarray, s: np.ndarray, s_offset: int, y: np.ndarray) -> None:
    """Advance the steady-state observer by one tick (see the module docstring).

    Parameters
    ----------
    p
        Packed observer (:func:`pack_matrices`).
    s
        Controller state; the observer's slice starts at ``s_offset`` and is updated in place.
    y
        Measurement vector (layout ``fieldkit.core.signals``).
    """
    n = int(p[0])
    m = int(p[1])
    o_f = HEADER + m + n * n + n * _N_U + m * n + m * _N_U + n * m + N_OUT * n
    o_g = o_f + n * n
    o_k = HEADER + m + n * n + n * _N_U + m * n + m * _N_U
    o_h = o_g + n * _N_U
    x0 = s_offset + OBS_X
    xp0 = x0 + n
    e0 = xp0 + n
    u0 = s_offset + OBS_U
    # selected measurements into the scratch slot of the innovation
    for i in range(m):
        s[e0 + i] = y[int(p[HEADER + i])]
    # x_new = F x + G u_prev + K y_sel, into the a-priori scratch first (x is still read)
    for i in range(n):
        acc = 0.0
        row = o_f + i * n
        for j in range(n):
            acc += p[row + j] * s[x0 + j]
        row = o_g + i * _N_U
        for j in range(_N_U):
            acc += p[row + j] * s[u0 + j]
        row = o_k + i * m
        for j in range(m):
            acc += p[row + j] * s[e0 + j]
        s[xp0 + i] = acc
    for i in range(n):
        s[x0 + i] = s[xp0 + i]
    # outputs H x from the non-zero entries of H
    for i in range(N_OUT):
        s[s_offset + i] = 0.0
    nnz = int(p[o_h])
    for q in range(nnz):
        t = o_h + 1 + 3 * q
        s[s_offset + int(p[t])] += p[t + 2] * s[x0 + int(p[t + 1])]
