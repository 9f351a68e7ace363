"""The paper's signals derived from calibrated channels.

Frames and signs follow :mod:`fieldkit.core.signals` and ROS REP 103 (body x forward, y
left, z up; positive pitch dips the nose, positive roll lifts the left side, as Eq. (5)):
:func:`vertical_acceleration` [m/s^2] (gravity and tilt removed with the orientation),
:func:`pitch_roll` [rad], :func:`derivative` (Savitzky-Golay, :data:`SG_POLYORDER` over
:data:`SG_WINDOW_S`; its gain is :func:`derivative_response`) and :func:`distance` [m].
The derivations and the differentiator's band: ``docs/ingest.md``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import integrate, signal

from fieldkit.core.errors import IngestError
from fieldkit.sensors.analog import G_MPS2

SG_WINDOW_S = 0.055
"""Length of the Savitzky-Golay differentiating window [s] (11 samples at 200 Hz)."""
SG_POLYORDER = 4
"""Polynomial order of the Savitzky-Golay differentiator."""


def quaternion_rotate(q_xyzw: ArrayLike, v: ArrayLike) -> NDArray[np.float64]:
    """Rotate body-frame vectors into the world frame by unit quaternions.

    Parameters
    ----------
    q_xyzw
        Orientation of the body in the world, ``(n, 4)`` as ``x, y, z, w`` (the
        ``geometry_msgs/Quaternion`` order). Normalised here.
    v
        Vectors in the body frame, ``(n, 3)``.
    """
    q = np.asarray(q_xyzw, dtype=np.float64)
    vec = np.asarray(v, dtype=np.float64)
    norm = np.linalg.norm(q, axis=1, keepdims=True)
    if np.any(norm == 0) or not np.all(np.isfinite(norm)):
        raise IngestError("orientation quaternion of zero or non-finite norm")
    q = q / norm
    u, w = q[:, :3], q[:, 3:4]
    # v' = v + 2 w (u x v) + 2 u x (u x v)
    uv = np.cross(u, vec)
    return np.asarray(vec + 2.0 * w * uv + 2.0 * np.cross(u, uv), dtype=np.float64)


def vertical_acceleration(
    specific_force_body: ArrayLike, q_xyzw: ArrayLike, g_mps2: float = G_MPS2
) -> NDArray[np.float64]:
    """Vertical acceleration of the body in the world frame, gravity removed [m/s^2].

    Parameters
    ----------
    specific_force_body
        The IMU's linear acceleration ``(n, 3)`` [m/s^2] as ``sensor_msgs/Imu`` reports it
        (gravity included: +g on z at rest, level).
    q_xyzw
        Orientation ``(n, 4)``, body to world.
    g_mps2
        Local gravity [m/s^2].
    """
    world = quaternion_rotate(q_xyzw, specific_force_body)
    return np.asarray(world[:, 2] - g_mps2, dtype=np.float64)


def pitch_roll(q_xyzw: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Pitch (about body y) and roll (about body x) of the body [rad], ZYX Euler angles.

    Returns ``(pitch, roll)``; positive pitch dips the nose, positive roll lifts the left
    side (the signs of :mod:`fieldkit.core.signals`).
    """
    q = np.asarray(q_xyzw, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    return pitch, roll


def window_samples(
    fs_hz: float, window_s: float = SG_WINDOW_S, polyorder: int = SG_POLYORDER
) -> int:
    """Odd window length in samples for ``window_s`` at ``fs_hz`` (longer than polyorder)."""
    n = max(round(window_s * fs_hz), polyorder + 1)
    return n + 1 if n % 2 == 0 else n


def derivative(
    x: ArrayLike, fs_hz: float, *, window_s: float = SG_WINDOW_S, polyorder: int = SG_POLYORDER
) -> NDArray[np.float64]:
    """Filtered time derivative of a uniformly sampled signal (along axis 0) [unit/s].

    Savitzky-Golay differentiator; at the ends the polynomial is fitted to the edge window
    (``mode="interp"``), so there is no padding artefact. NaN and inf samples stay NaN in
    the result and do not spread: the filter runs over them bridged by linear interpolation
    from their neighbours; a column without any finite value comes out all NaN.
    """
    arr = np.asarray(x, dtype=np.float64)
    n = window_samples(fs_hz, window_s, polyorder)
    if arr.shape[0] < n:
        raise IngestError(
            f"cannot differentiate {arr.shape[0]} samples: the {window_s} s window needs {n}"
        )
    finite = np.isfinite(arr)
    if not finite.all():
        return _derivative_nonfinite(arr, finite, fs_hz, n, polyorder)
    out = signal.savgol_filter(arr, n, polyorder, deriv=1, delta=1.0 / fs_hz, axis=0, mode="interp")
    return np.asarray(out, dtype=np.float64)


def _derivative_nonfinite(
    arr: NDArray[np.float64], finite: NDArray[np.bool_], fs_hz: float, n: int, polyorder: int
) -> NDArray[np.float64]:
    cols = arr.reshape(arr.shape[0], -1)
    ok = finite.reshape(arr.shape[0], -1)
    out = np.full(cols.shape, np.nan)
    idx = np.arange(arr.shape[0], dtype=np.float64)
    for j in range(cols.shape[1]):
        good = ok[:, j]
        if not good.any():
            continue
        bridged = np.interp(idx, idx[good], cols[good, j])
        d = signal.savgol_filter(bridged, n, polyorder, deriv=1, delta=1.0 / fs_hz, mode="interp")
        out[:, j] = np.where(good, d, np.nan)
    return out.reshape(arr.shape)


def derivative_response(
    f_hz: ArrayLike, fs_hz: float, *, window_s: float = SG_WINDOW_S, polyorder: int = SG_POLYORDER
) -> NDArray[np.float64]:
    """Gain of :func:`derivative` relative to the ideal differentiator ``2*pi*f`` [-]."""
    f = np.asarray(f_hz, dtype=np.float64)
    n = window_samples(fs_hz, window_s, polyorder)
    coeffs = signal.savgol_coeffs(n, polyorder, deriv=1, delta=1.0 / fs_hz, use="dot")
    k = np.arange(n) - (n - 1) / 2
    # zero-phase response of the centred (antisymmetric) kernel: H = sum c_k e^{j w k}
    h = (np.exp(1j * 2.0 * np.pi * np.outer(f.ravel(), k) / fs_hz) @ coeffs).reshape(f.shape)
    return np.asarray(np.abs(h) / (2.0 * np.pi * f), dtype=np.float64)


def distance(speed_mps: ArrayLike, fs_hz: float) -> NDArray[np.float64]:
    """Distance travelled from the run's start [m], trapezoidal integral of speed."""
    v = np.asarray(speed_mps, dtype=np.float64)
    return np.asarray(integrate.cumulative_trapezoid(v, dx=1.0 / fs_hz, initial=0.0))
