"""Kalman state observer of the sprayer body and wheels (paper §2.2.1, Fig. 5).

The design model is the plant's linear 7-DOF model (:func:`fieldkit.plant.linear.linearise`)
augmented with the four wheel road heights (18 states), the road following the corrected
Eq. (8) with white noise, the active force a known input and the strut's linearisation
error white force noise; the measurements are the sensor groups of
:attr:`KalmanTuning.sensors`. It runs offline on recorded data (:meth:`KalmanObserver.run`)
or in the loop (:func:`observer_pack` for the compiled
:func:`fieldkit.control.observer_kernel.observer_step`). The model and its readings:
``docs/control.md`` ("The Kalman observer")."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import scipy.linalg

from fieldkit.control import observer_kernel as ok
from fieldkit.control.observer_result import ObserverResult
from fieldkit.core import signals as sig
from fieldkit.core.errors import AnalysisError, ControllerError, ParameterError, unknown_name
from fieldkit.plant.params import PlantParams
from fieldkit.plant.road.iso import (
    CONVENTIONS,
    ISO8608_CLASSES,
    N_CUT_PER_M,
    N_REF_PER_M,
    psd_factor,
)

_N_PLANT = 14
"""Number of states of the plant's linear model."""
_N_ROAD = 4
"""Number of road-height states appended by the observer."""

ROAD_GD_M3: dict[str, float] = {c.letter: c.gd_n0_m3 for c in ISO8608_CLASSES.values()}
"""ISO 8608 class means Gd(n_ref) at n_ref = 0.1 cycles/m [m^3], by class letter."""

ROAD_CONVENTION_GAIN: dict[str, float] = {c: 0.5 * psd_factor(c) for c in CONVENTIONS}
"""Two-sided intensity of the unit white noise ``w`` of Eq. (8) per road convention: half
the convention's factor on the ISO 8608 PSD (1/2 iso, 1 paper)."""

SENSORS = ("corner_acc", "gyro", "body_acc", "angular_acc", "defl", "unsprung_acc")
"""Sensor groups the observer can use."""


@dataclass(frozen=True)
class KalmanTuning:
    """Noise model (Q, R) of the Kalman observer.

    Attributes
    ----------
    road_class
        ISO 8608 class letter of the design road ("A".."H"); sets the road intensity.
    road_convention
        ``"iso"`` (ISO-correct PSD) or ``"paper"`` (the doubled PSD of the paper's tables).
    speed_mps
        Design ground speed [m/s] (20 km/h by default, the paper's Fig. 5 and Table 4).
    n_c_per_m
        Low cut-off spatial frequency of Eq. (8) [cycles/m] (the paper's "n0" = 0.011).
    n_ref_per_m
        ISO 8608 reference spatial frequency [cycles/m].
    force_noise_n
        Standard deviation per control tick of the unmodelled strut force on each corner
        [N]: linearisation error of the strut and commanded-vs-delivered active force. It
        enters as a white force of intensity ``force_noise_n**2 * dt`` [N^2 s]. The default
        2 kN is of the order of the RMS difference between the Eq. (1) strut force and its
        linearisation on the passive paper preset, class D at 20 km/h.
    acc_noise_mps2
        Accelerometer noise standard deviation [m/s^2] (Table 5's +-5 g sensors; 0.05 m/s^2
        is ~0.1 % of the range).
    gyro_noise_radps
        Gyro noise standard deviation [rad/s] (N100 MINI class IMU).
    angular_acc_noise_radps2
        Noise of the derived angular accelerations [rad/s^2].
    defl_noise_m
        Displacement sensor noise standard deviation [m] (0.1 % of the 0-1000 mm range).
    sensors
        Sensor groups used, from :data:`SENSORS`.
    p0_scale
        Initial (a-posteriori) covariance of the time-varying filter, as a multiple of the
        steady-state a-posteriori covariance; 1 starts converged and then equals the
        steady-state filter exactly. Note that the roll-tilt and heave modes of the whole
        vehicle on its road are only weakly observable from accelerometers and gyros, so
        the covariance of those modes converges over minutes, not seconds.
    """

    road_class: str = "D"
    road_convention: str = "iso"
    speed_mps: float = 20.0 / 3.6
    n_c_per_m: float = N_CUT_PER_M
    n_ref_per_m: float = N_REF_PER_M
    force_noise_n: float = 2000.0
    acc_noise_mps2: float = 0.05
    gyro_noise_radps: float = 0.002
    angular_acc_noise_radps2: float = 0.05
    defl_noise_m: float = 1e-3
    sensors: tuple[str, ...] = ("corner_acc", "gyro")
    p0_scale: float = 10.0

    def __post_init__(self) -> None:
        if self.road_class.upper() not in ROAD_GD_M3:
            raise unknown_name("road class", self.road_class, list(ROAD_GD_M3))
        if self.road_convention not in ROAD_CONVENTION_GAIN:
            raise unknown_name("road convention", self.road_convention, list(ROAD_CONVENTION_GAIN))
        bad = [s for s in self.sensors if s not in SENSORS]
        if bad or not self.sensors:
            raise ParameterError(
                f"KalmanTuning.sensors {self.sensors!r}: unknown or empty sensor groups "
                f"{bad}; choose from {', '.join(SENSORS)}"
            )
        positive = {
            "speed_mps": self.speed_mps,
            "n_c_per_m": self.n_c_per_m,
            "n_ref_per_m": self.n_ref_per_m,
            "acc_noise_mps2": self.acc_noise_mps2,
            "gyro_noise_radps": self.gyro_noise_radps,
            "angular_acc_noise_radps2": self.angular_acc_noise_radps2,
            "defl_noise_m": self.defl_noise_m,
            "p0_scale": self.p0_scale,
        }
        for key, val in positive.items():
            if not (np.isfinite(val) and val > 0.0):
                raise ParameterError(f"KalmanTuning.{key} = {val!r}: must be finite and > 0")
        if not (np.isfinite(self.force_noise_n) and self.force_noise_n >= 0.0):
            raise ParameterError(
                f"KalmanTuning.force_noise_n = {self.force_noise_n!r}: must be finite and >= 0"
            )

    @property
    def road_gain(self) -> float:
        """Gain 2 pi n_ref sqrt(Gd(n_ref) v) of the white noise in Eq. (8) [m/s per unit w]."""
        gd = ROAD_GD_M3[self.road_class.upper()]
        return float(2.0 * np.pi * self.n_ref_per_m * np.sqrt(gd * self.speed_mps))

    @property
    def road_pole(self) -> float:
        """Road pole 2 pi n_c v of Eq. (8) [1/s]."""
        return float(2.0 * np.pi * self.n_c_per_m * self.speed_mps)


@dataclass(frozen=True)
class ObserverModel:
    """Continuous-time model the observer is designed on (``docs/control.md``).

    ``xdot = A x + B u + G w``, ``y_sel = C x + D u + v``; ``w`` white with two-sided
    intensity ``Qc`` (diagonal, in ``qc``), ``v`` per-sample with covariance ``R``.

    Attributes
    ----------
    a, b, g
        (n, n), (n, 4) and (n, 8) matrices; columns of ``g``: road noise w_fl..w_rr
        [unit], then force noise on each strut [N].
    qc
        Diagonal of the noise intensity (8,): road [1/Hz], force [N^2 s].
    c, d
        (m, n) and (m, 4) measurement matrices [SI].
    r
        (m,) measurement noise variances per sample [SI^2].
    y_index
        (m,) indices of the measured entries of the vector ``y`` (``signals.Y_*``).
    h
        (19, n) output map in the order of :data:`fieldkit.control.observer_result.OUTPUT_NAMES`.
    state_names
        Names of the n states.
    """

    a: np.ndarray
    b: np.ndarray
    g: np.ndarray
    qc: np.ndarray
    c: np.ndarray
    d: np.ndarray
    r: np.ndarray
    y_index: np.ndarray
    h: np.ndarray
    state_names: tuple[str, ...]

    @property
    def n(self) -> int:
        """Number of states."""
        return int(self.a.shape[0])

    @property
    def m(self) -> int:
        """Number of measurements."""
        return int(self.c.shape[0])


@dataclass(frozen=True)
class DiscreteObserver:
    """Discretised observer: ``x+ = Ad x + Bd u + w_d``, ``y = C x + D u + v``.

    ``qd`` [SI^2] and ``r`` [SI^2] are the discrete noise covariances, ``k`` the steady-state
    Kalman gain, ``p_pred`` the steady-state a-priori covariance (from the DARE) and
    ``p_post`` the a-posteriori one.
    """

    model: ObserverModel
    dt_s: float
    ad: np.ndarray
    bd: np.ndarray
    qd: np.ndarray
    r: np.ndarray
    k: np.ndarray
    p_pred: np.ndarray
    p_post: np.ndarray


def build_model(
    a14: np.ndarray,
    b14: np.ndarray,
    e_q: np.ndarray,
    e_qd: np.ndarray,
    corner_x_m: np.ndarray,
    corner_y_m: np.ndarray,
    tuning: KalmanTuning,
) -> ObserverModel:
    """Build the observer's design model from a plant's linear 7-DOF matrices.

    Parameters
    ----------
    a14, b14
        Continuous plant matrices, (14, 14) and (14, 4), states as in
        ``fieldkit.plant.linear`` and forces FL..RR [N].
    e_q, e_qd
        (14, 4) input matrices of the road heights q [m] and their rates qdot [m/s].
    corner_x_m, corner_y_m
        (4,) lever arms of the corners: z_s,i = z_b + x_i phi + y_i theta
        (Eq. 5: x = [-a, -a, b, b], y = [l/2, -l/2, l/2, -l/2]) [m].
    tuning
        Noise model.
    """
    a14 = np.asarray(a14, dtype=np.float64)
    for name, mat, shape in (
        ("A", a14, (_N_PLANT, _N_PLANT)),
        ("B", b14, (_N_PLANT, 4)),
        ("E_q", e_q, (_N_PLANT, 4)),
        ("E_qdot", e_qd, (_N_PLANT, 4)),
    ):
        if np.shape(mat) != shape:
            raise ControllerError(
                f"observer design: plant matrix {name} has shape {np.shape(mat)}, expected "
                f"{shape}; pass the 7-DOF model of fieldkit.plant.linear.linearise"
            )
    n = _N_PLANT + _N_ROAD
    pole = tuning.road_pole
    gain = tuning.road_gain
    a = np.zeros((n, n))
    a[:_N_PLANT, :_N_PLANT] = a14
    # q enters directly (tyre stiffness) and through qdot = -pole q + gain w (tyre damping).
    a[:_N_PLANT, _N_PLANT:] = e_q - pole * e_qd  # Eq. (8) substituted for qdot
    a[_N_PLANT:, _N_PLANT:] = -pole * np.eye(_N_ROAD)
    b = np.zeros((n, 4))
    b[:_N_PLANT] = b14
    g = np.zeros((n, 8))
    g[:_N_PLANT, :4] = gain * e_qd
    g[_N_PLANT:, :4] = gain * np.eye(_N_ROAD)
    g[:_N_PLANT, 4:] = b14  # unmodelled strut force acts like an active force
    qc = np.concatenate(
        [
            np.full(4, ROAD_CONVENTION_GAIN[tuning.road_convention]),
            np.full(4, 0.0),  # force intensity depends on dt: set in discretise()
        ]
    )

    cx = np.asarray(corner_x_m, dtype=np.float64)
    cy = np.asarray(corner_y_m, dtype=np.float64)
    # rows mapping the state to corner sprung displacement and velocity (Eq. 5)
    zs = np.zeros((4, n))
    zs[:, 0] = 1.0
    zs[:, 1] = cx
    zs[:, 2] = cy
    vs = np.zeros((4, n))
    vs[:, 7] = 1.0
    vs[:, 8] = cx
    vs[:, 9] = cy
    zu = np.zeros((4, n))
    zu[:, 3:7] = np.eye(4)
    vu = np.zeros((4, n))
    vu[:, 10:14] = np.eye(4)
    h = np.vstack([vs, vu, zs - zu, vs - vu, np.eye(n)[7:10]])

    rows_c: list[np.ndarray] = []
    rows_d: list[np.ndarray] = []
    var: list[float] = []
    idx: list[int] = []
    body_acc_c = a[7:10]  # [zb_ddot, phi_ddot, theta_ddot] = a[7:10] x + b[7:10] u
    body_acc_d = b[7:10]
    t = tuning
    for group in t.sensors:
        if group == "corner_acc":
            geo = np.column_stack([np.ones(4), cx, cy])
            rows_c.append(geo @ body_acc_c)
            rows_d.append(geo @ body_acc_d)
            var += [t.acc_noise_mps2**2] * 4
            idx += [sig.Y_CORNER_ACC + i for i in range(4)]
        elif group == "gyro":
            rows_c.append(np.eye(n)[8:10])
            rows_d.append(np.zeros((2, 4)))
            var += [t.gyro_noise_radps**2] * 2
            idx += [sig.Y_PITCH_RATE, sig.Y_ROLL_RATE]
        elif group == "body_acc":
            rows_c.append(body_acc_c[0:1])
            rows_d.append(body_acc_d[0:1])
            var += [t.acc_noise_mps2**2]
            idx += [sig.Y_BODY_ACC]
        elif group == "angular_acc":
            rows_c.append(body_acc_c[1:3])
            rows_d.append(body_acc_d[1:3])
            var += [t.angular_acc_noise_radps2**2] * 2
            idx += [sig.Y_PITCH_ACC, sig.Y_ROLL_ACC]
        elif group == "unsprung_acc":
            # zu'' = a[10:14] x + b[10:14] u + (c_t/m_u) qdot, and qdot carries the white
            # road noise directly: that feed-through is counted as extra sensor noise of
            # variance (c_t/m_u * gain)^2 * intensity / dt (its correlation with the process
            # noise is neglected), added in discretise().
            rows_c.append(a[10:14])
            rows_d.append(b[10:14])
            var += [t.acc_noise_mps2**2] * 4
            idx += [sig.Y_UNSPRUNG_ACC + i for i in range(4)]
        else:  # "defl" (validated in KalmanTuning)
            rows_c.append(zs - zu)
            rows_d.append(np.zeros((4, 4)))
            var += [t.defl_noise_m**2] * 4
            idx += [sig.Y_DEFL + i for i in range(4)]
    names = (
        "z_b",
        "phi",
        "theta",
        *(f"zu_{c}" for c in sig.CORNERS),
        "z_b_dot",
        "phi_dot",
        "theta_dot",
        *(f"zu_{c}_dot" for c in sig.CORNERS),
        *(f"q_{c}" for c in sig.CORNERS),
    )
    return ObserverModel(
        a=a,
        b=b,
        g=g,
        qc=qc,
        c=np.vstack(rows_c),
        d=np.vstack(rows_d),
        r=np.asarray(var),
        y_index=np.asarray(idx, dtype=np.int64),
        h=h,
        state_names=names,
    )


def plant_model(plant: PlantParams, tuning: KalmanTuning) -> ObserverModel:
    """Observer design model of a plant."""
    from fieldkit.plant.linear import corner_matrix, linearise

    lin = linearise(plant)
    t = corner_matrix(plant)
    return build_model(lin.A, lin.B, lin.E[:, :4], lin.E[:, 4:], t[:, 1], t[:, 2], tuning)


def discretise(model: ObserverModel, tuning: KalmanTuning, dt_s: float) -> DiscreteObserver:
    """Discretise the model (zero-order hold, Van Loan) and solve the DARE.

    Parameters
    ----------
    model
        Continuous design model.
    tuning
        Noise model (the force noise intensity is ``force_noise_n**2 * dt_s``).
    dt_s
        Observer period [s].
    """
    if not (np.isfinite(dt_s) and dt_s > 0.0):
        raise ParameterError(f"observer period dt_s = {dt_s!r}: must be finite and > 0")
    qc = model.qc.copy()
    qc[4:] = tuning.force_noise_n**2 * dt_s
    ad, bd, qd = van_loan(model.a, model.b, model.g, qc, dt_s)
    r_var = model.r.copy()
    for j, yi in enumerate(model.y_index):
        if sig.Y_UNSPRUNG_ACC <= yi < sig.Y_UNSPRUNG_ACC + 4:
            feed = model.g[10 + yi - sig.Y_UNSPRUNG_ACC, yi - sig.Y_UNSPRUNG_ACC]
            r_var[j] += feed**2 * qc[yi - sig.Y_UNSPRUNG_ACC] / dt_s
    r = np.diag(r_var)
    p_pred, k, p_post = steady_state_gain(ad, model.c, qd, r, tuning.sensors)
    return DiscreteObserver(model, float(dt_s), ad, bd, qd, r, k, p_pred, p_post)


def van_loan(
    a: np.ndarray, b: np.ndarray, g: np.ndarray, qc: np.ndarray, dt_s: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Zero-order hold ``(Ad, Bd)`` of ``xdot = A x + B u`` and the discrete process noise
    ``Qd = int_0^dt e^{A s} G Qc G' e^{A' s} ds`` (Van Loan) of the white noise ``G w``
    with diagonal two-sided intensity ``qc``, over the period ``dt_s`` [s]."""
    n = a.shape[0]
    nu = b.shape[1]
    mb = np.zeros((n + nu, n + nu))
    mb[:n, :n] = a
    mb[:n, n:] = b
    eb = scipy.linalg.expm(mb * dt_s)
    mq = np.zeros((2 * n, 2 * n))
    mq[:n, :n] = -a
    mq[:n, n:] = g @ np.diag(qc) @ g.T
    mq[n:, n:] = a.T
    eq = scipy.linalg.expm(mq * dt_s)
    qd = eq[n:, n:].T @ eq[:n, n:]
    return eb[:n, :n], eb[:n, n:], 0.5 * (qd + qd.T)


def steady_state_gain(
    ad: np.ndarray, c: np.ndarray, qd: np.ndarray, r: np.ndarray, sensors: tuple[str, ...]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Steady-state a-priori covariance (DARE), Kalman gain ``K = P C' S^-1`` and
    a-posteriori covariance of ``x+ = Ad x + w``, ``y = C x + v``; ``sensors`` names the
    sensor set in the error message."""
    try:
        p_pred = scipy.linalg.solve_discrete_are(ad.T, c.T, qd, r)
    except (np.linalg.LinAlgError, ValueError) as err:
        raise ControllerError(
            f"observer design: the discrete Riccati equation has no stabilising solution "
            f"({err}); check the sensor set {sensors} and the noise levels"
        ) from err
    s = c @ p_pred @ c.T + r
    k = np.linalg.solve(s, c @ p_pred).T  # K = P C' S^-1 (S symmetric)
    p_post = p_pred - k @ c @ p_pred
    return p_pred, k, 0.5 * (p_post + p_post.T)


def observer_pack(plant: PlantParams, tuning: KalmanTuning, dt: float) -> np.ndarray:
    """Packed steady-state observer of ``plant`` for :func:`observer_kernel.observer_step`.

    Parameters
    ----------
    plant
        ``fieldkit.plant.params.PlantParams``.
    tuning
        Noise model.
    dt
        Control period [s].
    """
    disc = discretise(plant_model(plant, tuning), tuning, dt)
    return pack_discrete(disc)


def pack_discrete(disc: DiscreteObserver) -> np.ndarray:
    """Packed parameter vector of a discretised observer."""
    mdl = disc.model
    return ok.pack_matrices(disc.ad, disc.bd, mdl.c, mdl.d, disc.k, mdl.h, mdl.y_index)


class KalmanObserver:
    """The observer of one plant, usable offline (filterpy) and packable for the loop.

    Parameters
    ----------
    model
        Continuous design model (:func:`build_model` or :func:`plant_model`).
    tuning
        Noise model.
    dt_s
        Sample period of the data it will filter [s].
    """

    def __init__(self, model: ObserverModel, tuning: KalmanTuning, dt_s: float) -> None:
        self.tuning = tuning
        self.disc = discretise(model, tuning, dt_s)

    @classmethod
    def from_plant(cls, plant: PlantParams, tuning: KalmanTuning, dt_s: float) -> KalmanObserver:
        """Observer of a ``PlantParams``."""
        return cls(plant_model(plant, tuning), tuning, dt_s)

    @property
    def gain(self) -> np.ndarray:
        """Steady-state Kalman gain K, (n, m)."""
        return self.disc.k

    def pack(self) -> np.ndarray:
        """Packed parameter vector for the compiled kernel."""
        return pack_discrete(self.disc)

    def describe(self) -> dict[str, Any]:
        """JSON-able description (tuning and dimensions)."""
        return {
            "tuning": asdict(self.tuning),
            "dt_s": self.disc.dt_s,
            "n_states": self.disc.model.n,
            "measurements": [int(i) for i in self.disc.model.y_index],
        }

    def run(
        self,
        y: np.ndarray,
        u: np.ndarray | None = None,
        *,
        truth: np.ndarray | None = None,
        steady_state: bool = False,
        t0_s: float = 0.0,
    ) -> ObserverResult:
        """Filter a record of measurements.

        Parameters
        ----------
        y
            (N, signals.N_Y) measurement vectors at the observer period.
        u
            (N, 4) active force acting while ``y[k]`` was measured, i.e. held over the
            period that ends at sample k [N]; zeros when None (passive).
        truth
            Optional (N, 19) true outputs, kept in the result for Er.
        steady_state
            True: the compiled steady-state filter (what runs in the loop). False: the
            time-varying filter of ``filterpy.kalman.KalmanFilter`` from
            ``P0 = p0_scale * P_post`` (steady-state a-posteriori covariance).
        t0_s
            Time of the first sample [s].
        """
        y = np.asarray(y, dtype=np.float64)
        n_samples = y.shape[0]
        if y.ndim != 2 or y.shape[1] != sig.N_Y:
            raise AnalysisError(
                f"observer input y has shape {y.shape}; expected (N, {sig.N_Y}) in the "
                "layout of fieldkit.core.signals"
            )
        uu = np.zeros((n_samples, 4)) if u is None else np.asarray(u, dtype=np.float64)
        if uu.shape != (n_samples, 4):
            raise AnalysisError(f"observer force input u has shape {uu.shape}; expected (N, 4)")
        if not (np.all(np.isfinite(y[:, self.disc.model.y_index])) and np.all(np.isfinite(uu))):
            raise AnalysisError("observer input holds NaN or inf; fill or drop those samples")
        est = self._run_steady(y, uu) if steady_state else self._run_filterpy(y, uu)
        t_s = t0_s + self.disc.dt_s * np.arange(n_samples)
        meta = {**self.describe(), "filter": "steady-state" if steady_state else "filterpy"}
        return ObserverResult(t_s, est, truth, meta)

    def _run_steady(self, y: np.ndarray, u: np.ndarray) -> np.ndarray:
        p = self.pack()
        s = np.zeros(ok.observer_state_size(p))
        return _run_kernel(p, s, np.ascontiguousarray(y), np.ascontiguousarray(u))

    def _run_filterpy(self, y: np.ndarray, u: np.ndarray) -> np.ndarray:
        from filterpy.kalman import KalmanFilter

        d = self.disc
        mdl = d.model
        kf = KalmanFilter(dim_x=mdl.n, dim_z=mdl.m, dim_u=4)
        kf.F = d.ad
        kf.B = d.bd
        kf.H = mdl.c
        kf.Q = d.qd
        kf.R = d.r
        kf.x = np.zeros((mdl.n, 1))
        # P is the a-posteriori covariance at k = -1; start from a multiple of steady state.
        kf.P = self.tuning.p0_scale * d.p_post
        out = np.empty((y.shape[0], ok.N_OUT))
        zsel = y[:, mdl.y_index]
        for k in range(y.shape[0]):
            kf.predict(u=u[k].reshape(4, 1))
            kf.update((zsel[k] - mdl.d @ u[k]).reshape(-1, 1))
            out[k] = mdl.h @ kf.x[:, 0]
        return out


def _run_kernel(p: np.ndarray, s: np.ndarray, y: np.ndarray, u: np.ndarray) -> np.ndarray:
    out = np.empty((y.shape[0], ok.N_OUT))
    for k in range(y.shape[0]):
        ok.observer_set_input(s, 0, u[k])
        ok.observer_step(p, s, 0, y[k])
        out[k] = s[: ok.N_OUT]
    return out


def sensor_noise(tuning: KalmanTuning, n_samples: int, seed: int | list[int]) -> np.ndarray:
    """Seeded white sensor noise (n_samples, N_Y) at the levels of ``tuning`` [SI].

    Only the channels of the sensor groups get noise (the others are zero); draw it once
    and pass it to the engine (``meas_noise``) or add it to recorded truth.
    """
    rng = np.random.default_rng(seed)
    std = np.zeros(sig.N_Y)
    std[sig.Y_BODY_ACC] = tuning.acc_noise_mps2
    std[sig.Y_CORNER_ACC : sig.Y_CORNER_ACC + 4] = tuning.acc_noise_mps2
    std[sig.Y_PITCH_ACC] = std[sig.Y_ROLL_ACC] = tuning.angular_acc_noise_radps2
    std[sig.Y_PITCH_RATE] = std[sig.Y_ROLL_RATE] = tuning.gyro_noise_radps
    std[sig.Y_DEFL : sig.Y_DEFL + 4] = tuning.defl_noise_m
    return rng.standard_normal((n_samples, sig.N_Y)) * std


def truth_from_states(x: np.ndarray, q_m: np.ndarray, model: ObserverModel) -> np.ndarray:
    """True observer outputs (N, 19) of simulated plant states (N, 14) and road (N, 4)."""
    return np.asarray(np.hstack([x, q_m]) @ model.h.T)
