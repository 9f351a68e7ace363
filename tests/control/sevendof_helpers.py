"""A hand-built linear 7-DOF sprayer model (Eqs. 2-5, strut linearised), independent of
``fieldkit.plant.linear``: the observer and linear-controller tests' second implementation
of the design model (checked against the plant's ``linearise`` in ``test_observer_support``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SevenDof:
    """Continuous linear 7-DOF model: xdot = A x + B u + Eq q + Eqd qdot."""

    a: np.ndarray
    b: np.ndarray
    e_q: np.ndarray
    e_qd: np.ndarray
    cx: np.ndarray
    cy: np.ndarray


def sevendof(
    m_b: float = 6400.0,
    jp: float = 15500.0,
    jr: float = 26000.0,
    m_u: float = 300.0,
    k_s: float = 84.9e3,
    c_s: float = 45e3,
    k_t: float = 7e5,
    c_t: float = 2400.0,
    a_m: float = 2.3,
    b_m: float = 2.3,
    l_m: float = 1.9,
) -> SevenDof:
    """Build the model [SI units]; the defaults are round test values near the paper preset's
    (``test_observer_support`` checks the model with the preset's own values)."""
    cx = np.array([-a_m, -a_m, b_m, b_m])  # Eq. (5)
    cy = np.array([l_m, -l_m, l_m, -l_m]) / 2.0
    # corner sprung displacement z_s = T [z_b, phi, theta]
    t = np.column_stack([np.ones(4), cx, cy])
    minv = np.diag([1.0 / m_b, 1.0 / jp, 1.0 / jr])
    a = np.zeros((14, 14))
    a[:7, 7:] = np.eye(7)
    # strut forces on the body F = -k_s (T q_b - z_u) - c_s (T qd_b - zd_u)
    kb = -k_s * t.T @ t
    cb = -c_s * t.T @ t
    a[7:10, 0:3] = minv @ kb
    a[7:10, 3:7] = minv @ (k_s * t.T)
    a[7:10, 7:10] = minv @ cb
    a[7:10, 10:14] = minv @ (c_s * t.T)
    # wheels: m_u zu_dd = +k_s (T q_b - z_u) + c_s (...) - k_t (z_u - q) - c_t (zd_u - qd)
    a[10:14, 0:3] = k_s * t / m_u
    a[10:14, 3:7] = -(k_s + k_t) * np.eye(4) / m_u
    a[10:14, 7:10] = c_s * t / m_u
    a[10:14, 10:14] = -(c_s + c_t) * np.eye(4) / m_u
    b = np.zeros((14, 4))
    b[7:10] = minv @ t.T
    b[10:14] = -np.eye(4) / m_u
    e_q = np.zeros((14, 4))
    e_q[10:14] = k_t * np.eye(4) / m_u
    e_qd = np.zeros((14, 4))
    e_qd[10:14] = c_t * np.eye(4) / m_u
    return SevenDof(a, b, e_q, e_qd, cx, cy)
