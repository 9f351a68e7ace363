"""The 9-DOF body IMU at the centre of mass (Table 5: Wheeltec N100 MINI).

Frames follow ROS REP-103: the body frame is x forward, y left, z up (FLU); the world
frame is east-north-up (ENU). In these frames fieldkit's pitch (positive dips the nose,
:mod:`fieldkit.core.signals`) is a positive rotation about body y and its roll (positive
lifts the left side) a positive rotation about body x, so the gyro's y and x axes read
pitch and roll rate directly.

The IMU reports, like ``sensor_msgs/msg/Imu``: specific force [m/s^2] (reads +9.81 on z at
rest, level), angular velocity [rad/s], orientation as a unit quaternion ``(x, y, z, w)``
of body in world, and (``sensor_msgs/msg/MagneticField``) the magnetic field [T].

The N100 MINI's noise, bias and filter figures are not in the paper; :data:`N100_MINI`
holds assumptions typical of a consumer-grade MEMS AHRS module of its class (each is
marked "assumed" below).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import signal

from fieldkit.core.errors import ParameterError
from fieldkit.sensors.analog import G_MPS2

DEG = np.pi / 180.0


@dataclass(frozen=True)
class ImuAxisSpec:
    """One triad of an IMU (accelerometer, gyro or magnetometer)."""

    full_scale: float
    """Measuring range is +-full_scale [unit]; outputs saturate there."""
    noise_density: float
    """White noise amplitude spectral density, one-sided [unit/sqrt(Hz)]."""
    bias_sigma: float
    """Per-run (turn-on) bias, standard deviation per axis [unit]."""
    bits: int = 16
    """Resolution of the digital output over +-full_scale [bits]."""

    @property
    def lsb(self) -> float:
        """Quantisation step [unit]."""
        return float(2.0 * self.full_scale / 2**self.bits)

    def quantise(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """Saturate at +-full_scale and round to the output resolution."""
        top = self.full_scale - self.lsb
        return np.clip(np.rint(x / self.lsb) * self.lsb, -self.full_scale, top)


@dataclass(frozen=True)
class ImuSpec:
    """Specification of a 9-DOF IMU / AHRS module."""

    accel: ImuAxisSpec
    """Accelerometer triad [m/s^2]."""
    gyro: ImuAxisSpec
    """Gyro triad [rad/s]."""
    mag: ImuAxisSpec
    """Magnetometer triad [T]."""
    tilt_noise_rad: float
    """Orientation output noise about x and y, RMS [rad]."""
    yaw_noise_rad: float
    """Orientation output noise about z, RMS [rad]."""
    tilt_bias_sigma_rad: float
    """Per-run orientation offset about x and y (mounting + AHRS), std [rad]."""
    yaw_bias_sigma_rad: float
    """Per-run heading offset, std [rad]."""
    bandwidth_hz: float = 50.0
    """Internal digital low-pass of accel, gyro and mag (2nd-order Butterworth) [Hz]."""
    output_rate_hz: float = 200.0
    """Output rate [Hz] (the recording contract of ``recordings/README.md``: 200 Hz)."""
    earth_field_enu_t: tuple[float, float, float] = (0.0, 2.8e-5, -4.5e-5)
    """Local geomagnetic field in ENU [T] (assumed mid-latitude, 53 uT, dip ~58 deg)."""
    model: str = "Wheeltec N100 MINI"

    def decimation(self, fs_hz: float) -> int:
        """Integer ratio of the simulation rate to the output rate."""
        ratio = fs_hz / self.output_rate_hz
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ParameterError(
                f"IMU output rate {self.output_rate_hz} Hz must divide the simulation rate "
                f"{fs_hz} Hz"
            )
        return round(ratio)


N100_MINI = ImuSpec(
    # assumed: +-8 g range, 150 ug/sqrt(Hz), 10 mg turn-on bias, 16 bit
    accel=ImuAxisSpec(8 * G_MPS2, 150e-6 * G_MPS2, 10e-3 * G_MPS2),
    # assumed: +-500 deg/s range (vehicle motion is slow), 0.007 (deg/s)/sqrt(Hz), 0.1 deg/s
    gyro=ImuAxisSpec(500 * DEG, 0.007 * DEG, 0.1 * DEG),
    # assumed: +-800 uT range, 40 nT/sqrt(Hz), 1 uT residual hard-iron bias
    mag=ImuAxisSpec(8e-4, 4e-8, 1e-6),
    tilt_noise_rad=0.05 * DEG,  # assumed AHRS roll/pitch noise
    yaw_noise_rad=0.3 * DEG,  # assumed AHRS heading noise
    tilt_bias_sigma_rad=0.1 * DEG,  # assumed mounting + AHRS roll/pitch offset
    yaw_bias_sigma_rad=1.0 * DEG,  # assumed heading offset
)
"""The body IMU of Table 5, with assumed datasheet-like figures (see the comments)."""


def quat_multiply(p: NDArray[np.float64], q: NDArray[np.float64]) -> NDArray[np.float64]:
    """Hamilton product of quaternions stored ``(x, y, z, w)`` (rows broadcast)."""
    px, py, pz, pw = np.moveaxis(p, -1, 0)
    qx, qy, qz, qw = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
            pw * qw - px * qx - py * qy - pz * qz,
        ],
        axis=-1,
    )


def quat_from_rpy(roll: ArrayLike, pitch: ArrayLike, yaw: ArrayLike) -> NDArray[np.float64]:
    """Quaternion ``(x, y, z, w)`` of ``R = Rz(yaw) Ry(pitch) Rx(roll)`` (angles [rad])."""
    r, p, y = (np.asarray(a, dtype=np.float64) * 0.5 for a in (roll, pitch, yaw))
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.stack(
        [
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy,
        ],
        axis=-1,
    )


def rpy_from_quat(q: ArrayLike) -> NDArray[np.float64]:
    """Roll, pitch, yaw [rad] of quaternions ``(x, y, z, w)``; inverse of :func:`quat_from_rpy`."""
    x, y, z, w = np.moveaxis(np.asarray(q, dtype=np.float64), -1, 0)
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=-1)


def rotate_to_body(q: NDArray[np.float64], v_world: NDArray[np.float64]) -> NDArray[np.float64]:
    """Express world vectors in the body frame: ``R(q)^T v`` (rows broadcast)."""
    x, y, z, w = np.moveaxis(q, -1, 0)
    # rows of R^T are the columns of R
    r00, r01, r02 = 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)
    r10, r11, r12 = 2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)
    r20, r21, r22 = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)
    vx, vy, vz = np.moveaxis(v_world, -1, 0)
    return np.stack(
        [
            r00 * vx + r10 * vy + r20 * vz,
            r01 * vx + r11 * vy + r21 * vz,
            r02 * vx + r12 * vy + r22 * vz,
        ],
        axis=-1,
    )


@dataclass
class ImuReadings:
    """What the IMU outputs, at its output rate."""

    index: NDArray[np.int64]
    """Index of each output sample in the simulation's time grid."""
    linear_acceleration: NDArray[np.float64]
    """Specific force in the body frame [m/s^2], shape (n, 3)."""
    angular_velocity: NDArray[np.float64]
    """Body rates [rad/s], shape (n, 3)."""
    orientation: NDArray[np.float64]
    """Body-to-world unit quaternions ``(x, y, z, w)``, shape (n, 4)."""
    magnetic_field: NDArray[np.float64]
    """Magnetic field in the body frame [T], shape (n, 3)."""
    bias: dict[str, NDArray[np.float64]] = field(default_factory=dict)
    """The biases drawn for this run (for tests and diagnosis; ingest never sees them)."""


def simulate_imu(
    spec: ImuSpec,
    fs_hz: float,
    specific_force_b: NDArray[np.float64],
    omega_b: NDArray[np.float64],
    q_true: NDArray[np.float64],
    rng: np.random.Generator,
) -> ImuReadings:
    """Simulate the IMU outputs from the true body motion sampled at ``fs_hz``.

    Accel, gyro and mag get a per-run bias, white noise of the stated density, the internal
    2nd-order low-pass, decimation to the output rate, saturation and quantisation. The
    orientation gets a per-run offset rotation and white angle noise (the AHRS output).

    Parameters
    ----------
    spec
        The IMU.
    fs_hz
        Rate of the inputs [Hz]; a multiple of ``spec.output_rate_hz``.
    specific_force_b, omega_b
        True specific force [m/s^2] and body rates [rad/s] in the body frame, (n, 3).
    q_true
        True body-to-world quaternions ``(x, y, z, w)``, (n, 4).
    rng
        Seeded random generator.
    """
    step = spec.decimation(fs_hz)
    n = specific_force_b.shape[0]
    b, a = signal.butter(2, spec.bandwidth_hz, fs=fs_hz)
    zi0 = signal.lfilter_zi(b, a)
    mag_true = rotate_to_body(q_true, np.asarray(spec.earth_field_enu_t)[None, :])
    out: dict[str, NDArray[np.float64]] = {}
    biases: dict[str, NDArray[np.float64]] = {}
    for name, axis, true in (
        ("accel", spec.accel, specific_force_b),
        ("gyro", spec.gyro, omega_b),
        ("mag", spec.mag, mag_true),
    ):
        bias = rng.normal(0.0, axis.bias_sigma, size=3)
        sigma = axis.noise_density * np.sqrt(fs_hz / 2.0)
        x = true + bias + rng.normal(0.0, sigma, size=(n, 3))
        if n:
            x, _ = signal.lfilter(b, a, x, axis=0, zi=zi0[:, None] * x[0][None, :])
        out[name] = axis.quantise(x[::step])
        biases[name] = bias
    tilt = rng.normal(0.0, spec.tilt_bias_sigma_rad, size=2)
    yaw = rng.normal(0.0, spec.yaw_bias_sigma_rad)
    biases["orientation_rpy"] = np.array([tilt[0], tilt[1], yaw])
    m = len(range(0, n, step))
    noise = rng.normal(0.0, 1.0, size=(m, 3)) * np.array(
        [spec.tilt_noise_rad, spec.tilt_noise_rad, spec.yaw_noise_rad]
    )
    err = noise + biases["orientation_rpy"]
    q_err = quat_from_rpy(err[:, 0], err[:, 1], err[:, 2])
    q = quat_multiply(q_true[::step], q_err)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q = q.astype(np.float32).astype(np.float64)  # the module sends float32 quaternions
    return ImuReadings(
        index=np.arange(0, n, step, dtype=np.int64),
        linear_acceleration=out["accel"],
        angular_velocity=out["gyro"],
        orientation=q,
        magnetic_field=out["mag"],
        bias=biases,
    )
