"""Compiled controller kernels, dispatched by an integer kind inside the simulation loop.

The plant engine (``fieldkit.sim.engine``) calls :func:`control_step` once per control
tick from inside its compiled loop, so a whole closed-loop run stays in machine code.

Contract (all arrays float64, all mutated in place where said):

``control_step(kind, p, s, y, dt, u, d)``

* ``kind``: int, one of the ``KIND_*`` constants below.
* ``p``: parameter vector of the controller (read-only), layout owned by the controller's
  Python class, which packs it (``Controller.pack()``).
* ``s``: state vector (observer states, filters, memories); the engine passes the same
  array at every tick and zeroes nothing, so the controller owns its initial value
  (``Controller.initial_state()``).
* ``y``: measurement vector, layout in :mod:`fieldkit.core.signals` (``Y_*``).
* ``dt``: control period [s].
* ``u``: output, four commanded active forces FL..RR [N], positive pushes the body up.
  The actuator model of the plant turns them into valve voltages and delivered force.
* ``d``: output, diagnostics (``D_*`` in :mod:`fieldkit.core.signals`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from fieldkit.control.fuzzy_kernel import fuzzy_step
from fieldkit.control.linear_kernel import lqr_ekf_step, lqr_step, skyhook_ekf_step, skyhook_step

KIND_PASSIVE = 0
"""No active force."""
KIND_FUZZY = 30
"""T-S fuzzy controller, fixed / classic / FNN variable universe (fuzzy_controller.py)."""
KIND_SKYHOOK = 10
"""Body-mode skyhook on the Kalman observer (fieldkit.control.linear.Skyhook)."""
KIND_LQR = 11
"""Observer-based LQR (fieldkit.control.linear.Lqr)."""
KIND_SKYHOOK_EKF = 12
"""Skyhook on the extended Kalman observer (Skyhook with ``observer="nonlinear"``)."""
KIND_LQR_EKF = 13
"""LQR on the extended Kalman observer (Lqr with ``observer="nonlinear"``)."""


@njit(cache=True)
def control_step(
    kind: int,
    p: np.ndarray,
    s: np.ndarray,
    y: np.ndarray,
    dt: float,
    u: np.ndarray,
    d: np.ndarray,
) -> None:
    """Advance the controller of ``kind`` by one tick; see the module docstring."""
    if kind == KIND_PASSIVE:
        for i in range(4):
            u[i] = 0.0
        d[3] = 0.0
    elif kind == KIND_FUZZY:
        fuzzy_step(p, s, y, dt, u, d)
    elif kind == KIND_SKYHOOK:
        skyhook_step(p, s, y, u, d)
    elif kind == KIND_LQR:
        lqr_step(p, s, y, u, d)
    elif kind == KIND_SKYHOOK_EKF:
        skyhook_ekf_step(p, s, y, u, d)
    elif kind == KIND_LQR_EKF:
        lqr_ekf_step(p, s, y, u, d)
    else:  # pragma: no cover - unknown kinds are rejected in Python before the loop
        for i in range(4):
            u[i] = 0.0
