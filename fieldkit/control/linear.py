"""The linear peers of the paper's controller: body-mode skyhook (Karnopp) and LQR.

Both run on the Kalman observer's estimate (:mod:`fieldkit.control.observer`, or with
``observer="nonlinear"`` the extended one of :mod:`fieldkit.control.observer_nonlinear`),
stepped inside their compiled kernels (:mod:`fieldkit.control.linear_kernel`), and command four
active forces FL..RR [N]; each may saturate its own command at ``f_max_n`` per corner. The
skyhook law, the LQ surrogate of J (Eq. 12) and why the skyhook carries a damper
compensation: ``docs/control.md`` ("The linear peers")."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import scipy.linalg

from fieldkit.control import linear_kernel as lk
from fieldkit.control import observer_kernel as ok
from fieldkit.control.base import Controller
from fieldkit.control.kernels import KIND_LQR, KIND_LQR_EKF, KIND_SKYHOOK, KIND_SKYHOOK_EKF
from fieldkit.control.observer import KalmanTuning, ObserverModel, discretise, pack_discrete
from fieldkit.control.observer_nonlinear import (
    NonlinearModel,
    NonlinearTuning,
    build_nonlinear,
    inloop_initial_state,
    inloop_tuning,
    pack_inloop,
)
from fieldkit.core.errors import ControllerError, ParameterError, unknown_name
from fieldkit.plant.params import PlantParams


def allocation_matrix(corner_x_m: np.ndarray, corner_y_m: np.ndarray) -> np.ndarray:
    """Minimum-norm split W (4, 3) of [heave force N, pitch moment N m, roll moment N m]
    onto corner forces: ``f = W g`` gives exactly ``g = T' f`` (Eq. 2) with least ``|f|``."""
    tt = np.vstack([np.ones(4), np.asarray(corner_x_m), np.asarray(corner_y_m)])
    return np.asarray(np.linalg.pinv(tt))


def _f_max_packed(f_max_n: float) -> float:
    # numba compares against a finite bound; 1e300 N means "no saturation of its own"
    return 1e300 if math.isinf(f_max_n) else float(f_max_n)


def _check_f_max(owner: str, f_max_n: float) -> None:
    if not (f_max_n > 0.0) or math.isnan(f_max_n):
        raise ParameterError(f"{owner}.f_max_n = {f_max_n!r}: must be > 0 [N] (inf: no limit)")


OBSERVERS: tuple[str, ...] = ("linear", "nonlinear")
"""Observers a peer runs in the loop: the steady-state linear Kalman filter
(:mod:`fieldkit.control.observer`) or the extended one whose process model carries the
Eq. (1) strut and the valve's oil charging (:mod:`fieldkit.control.observer_nonlinear`)."""


class _ObserverBased(Controller):
    """Shared parts: the observer design and the kernel state.

    The control laws are designed on the linear model (:attr:`model`) whichever observer
    runs; with ``observer="nonlinear"`` the extended Kalman filter of :attr:`ekf_tuning`
    (default :func:`~fieldkit.control.observer_nonlinear.inloop_tuning` of ``tuning`` and
    ``ekf_actuator``) gives the estimate, its first states being the linear model's.
    """

    def __init__(
        self,
        plant: PlantParams,
        tuning: KalmanTuning | None,
        rate_hz: float,
        f_max_n: float,
        observer: str = "linear",
        ekf_actuator: str = "valve",
        ekf_tuning: NonlinearTuning | None = None,
    ) -> None:
        if not (math.isfinite(rate_hz) and rate_hz > 0.0):
            raise ParameterError(f"{type(self).__name__}: rate_hz = {rate_hz!r} must be > 0")
        _check_f_max(type(self).__name__, f_max_n)
        if observer not in OBSERVERS:
            raise unknown_name(f"{type(self).__name__} observer", observer, OBSERVERS)
        from fieldkit.control.observer import plant_model

        self.plant = plant
        self.tuning = tuning if tuning is not None else KalmanTuning()
        self.rate_hz = float(rate_hz)
        self.f_max_n = float(f_max_n)
        self.observer = observer
        self.model: ObserverModel = plant_model(plant, self.tuning)
        self._obs_p = pack_discrete(discretise(self.model, self.tuning, 1.0 / self.rate_hz))
        self.ekf_tuning: NonlinearTuning | None = None
        self.ekf_model: NonlinearModel | None = None
        if observer == "nonlinear":
            self.ekf_tuning = (
                ekf_tuning if ekf_tuning is not None else inloop_tuning(self.tuning, ekf_actuator)
            )
            self.ekf_model = build_nonlinear(plant, self.ekf_tuning, 1.0 / self.rate_hz)
            self._ekf_p = pack_inloop(self.ekf_model)
            self.name = f"{type(self).name}-ekf"

    @property
    def observer_params(self) -> np.ndarray:
        """The packed discrete observer this controller runs (a copy): the linear
        steady-state filter's, or the in-loop extended filter's (``observer="nonlinear"``)."""
        return (self._obs_p if self.ekf_model is None else self._ekf_p).copy()

    def initial_state(self) -> np.ndarray:
        """Observer slice at the start of a run: at static equilibrium, no force."""
        if self.ekf_model is not None:
            return inloop_initial_state(self.ekf_model)
        return np.zeros(ok.observer_state_size(self._obs_p))

    def _describe_common(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "name": self.name,
            "rate_hz": self.rate_hz,
            "f_max_n": self.f_max_n,
            "plant": getattr(self.plant, "name", "custom"),
            "observer": asdict(self.tuning),
            "observer_kind": self.observer,
            "observer_filter": "linear steady-state Kalman",
        }
        if self.ekf_tuning is not None and self.ekf_model is not None:
            tun = self.ekf_tuning
            oil = ", valve oil states" if tun.valve else ""
            out["observer_filter"] = f"extended Kalman ({tun.strut} strut{oil})"
            out["observer_nonlinear"] = {
                **{k: v for k, v in asdict(tun).items() if k != "kalman"},
                "n_states": self.ekf_model.n,
                "measurements": [int(i) for i in self.ekf_model.y_index],
            }
        return out


class Skyhook(_ObserverBased):
    """Body-mode skyhook on the observer's heave, pitch and roll rates.

    Parameters
    ----------
    plant
        ``fieldkit.plant.params.PlantParams`` the observer is designed for.
    c_sky_nspm
        Heave skyhook damping [N s/m].
    c_pitch_nmsprad
        Pitch skyhook damping [N m s/rad].
    c_roll_nmsprad
        Roll skyhook damping [N m s/rad].
    c_cancel_nspm
        Passive-damper compensation per corner [N s/m] (0: pure skyhook).
    f_max_n
        Own saturation of each corner command [N] (inf: only the actuator limits).
    tuning
        Observer noise model (default :class:`KalmanTuning`).
    rate_hz
        Control rate [Hz].
    observer
        ``"linear"`` (the steady-state Kalman filter) or ``"nonlinear"`` (the extended
        one; the controller is then called ``skyhook-ekf``), :data:`OBSERVERS`.
    ekf_actuator
        Actuator the extended filter models (``"valve"``: its oil states, driven by the
        spool its own driver model makes of the command; ``"ideal"``: the command is the
        force); unused by the linear observer and when ``ekf_tuning`` is given.
    ekf_tuning
        The extended filter's tuning (default
        :func:`~fieldkit.control.observer_nonlinear.inloop_tuning`).
    """

    name = "skyhook"

    def __init__(
        self,
        plant: PlantParams,
        c_sky_nspm: float = 60e3,
        c_pitch_nmsprad: float = 300e3,
        c_roll_nmsprad: float = 100e3,
        c_cancel_nspm: float = 0.0,
        *,
        f_max_n: float = math.inf,
        tuning: KalmanTuning | None = None,
        rate_hz: float = 1000.0,
        observer: str = "linear",
        ekf_actuator: str = "valve",
        ekf_tuning: NonlinearTuning | None = None,
    ) -> None:
        gains = {
            "c_sky_nspm": c_sky_nspm,
            "c_pitch_nmsprad": c_pitch_nmsprad,
            "c_roll_nmsprad": c_roll_nmsprad,
            "c_cancel_nspm": c_cancel_nspm,
        }
        for key, val in gains.items():
            if not (math.isfinite(val) and val >= 0.0):
                raise ParameterError(f"Skyhook.{key} = {val!r}: must be finite and >= 0")
        super().__init__(plant, tuning, rate_hz, f_max_n, observer, ekf_actuator, ekf_tuning)
        self.c_sky_nspm = float(c_sky_nspm)
        self.c_pitch_nmsprad = float(c_pitch_nmsprad)
        self.c_roll_nmsprad = float(c_roll_nmsprad)
        self.c_cancel_nspm = float(c_cancel_nspm)
        h = self.model.h
        # corner lever arms recovered from the observer's output map (rows of vs_i)
        self.allocation = allocation_matrix(h[0:4, 8], h[0:4, 9])

    @property
    def kind(self) -> int:
        """Kernel kind code."""
        return KIND_SKYHOOK if self.ekf_model is None else KIND_SKYHOOK_EKF

    def pack(self) -> np.ndarray:
        """Parameter vector (layout ``SK_*`` of :mod:`fieldkit.control.linear_kernel`)."""
        head = np.zeros(lk.SK_OBS)
        head[lk.SK_C_SKY] = self.c_sky_nspm
        head[lk.SK_C_PITCH] = self.c_pitch_nmsprad
        head[lk.SK_C_ROLL] = self.c_roll_nmsprad
        head[lk.SK_C_CANCEL] = self.c_cancel_nspm
        head[lk.SK_F_MAX] = _f_max_packed(self.f_max_n)
        head[lk.SK_W : lk.SK_W + 12] = self.allocation.ravel()
        return np.concatenate([head, self.observer_params])

    def describe(self) -> dict[str, Any]:
        """Parameters, units in the names."""
        return {
            **self._describe_common(),
            "c_sky_nspm": self.c_sky_nspm,
            "c_pitch_nmsprad": self.c_pitch_nmsprad,
            "c_roll_nmsprad": self.c_roll_nmsprad,
            "c_cancel_nspm": self.c_cancel_nspm,
        }


@dataclass(frozen=True)
class LqrWeights:
    """Weights of the LQR cost, the LQ surrogate of J (``docs/control.md``, "The linear peers").

    Attributes
    ----------
    w_acc
        Weights on body [1/(m/s^2)^2], pitch and roll [1/(rad/s^2)^2] acceleration squared;
        equal weights mirror J of Eq. (12).
    q_defl_pm2
        Weight on each strut deflection squared [1/m^2].
    q_tyre_pm2
        Weight on each tyre deflection (zu - q) squared [1/m^2].
    r_force_pn2
        Weight on each active force squared [1/N^2].
    """

    w_acc: tuple[float, float, float] = (1.0, 1.0, 1.0)
    q_defl_pm2: float = 1e2
    q_tyre_pm2: float = 1e2
    r_force_pn2: float = 1e-9

    def __post_init__(self) -> None:
        vals = {
            "w_acc": min(self.w_acc),
            "q_defl_pm2": self.q_defl_pm2,
            "q_tyre_pm2": self.q_tyre_pm2,
        }
        for key, val in vals.items():
            if not (math.isfinite(val) and val >= 0.0):
                raise ParameterError(f"LqrWeights.{key}: must be finite and >= 0, got {val!r}")
        if len(self.w_acc) != 3:
            raise ParameterError(f"LqrWeights.w_acc needs 3 weights, got {len(self.w_acc)}")
        if not (math.isfinite(self.r_force_pn2) and self.r_force_pn2 > 0.0):
            raise ParameterError(
                f"LqrWeights.r_force_pn2 = {self.r_force_pn2!r}: must be > 0 (the warp mode "
                "of four forces moves no body acceleration, so the force weight keeps R "
                "positive definite)"
            )


def lqr_gain(
    a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray, n: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Continuous LQR gain for ``int x'Qx + 2 x'N u + u'R u``: ``K = R^-1 (B'P + N')``.

    Returns
    -------
    (K, P)
        Gain (m, n) and the Riccati solution (n, n).
    """
    nn = np.zeros((a.shape[0], b.shape[1])) if n is None else n
    try:
        p = scipy.linalg.solve_continuous_are(a, b, q, r, s=nn)
    except (np.linalg.LinAlgError, ValueError) as err:
        raise ControllerError(
            f"LQR design: the continuous Riccati equation has no stabilising solution "
            f"({err}); raise the force weight or check the model"
        ) from err
    k = np.linalg.solve(r, b.T @ p + nn.T)
    return k, p


def lqr_cost_matrices(
    model: ObserverModel, weights: LqrWeights
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Q, R, N) of the LQ surrogate of J on the observer's design model."""
    ca = model.a[7:10]  # body, pitch, roll accelerations = ca x + da u
    da = model.b[7:10]
    wa = np.diag(weights.w_acc)
    h = model.h
    defl = h[8:12]  # strut deflections (rows OBS_DEFL..)
    n = model.n
    tyre = np.zeros((4, n))
    tyre[:, 3:7] = np.eye(4)
    tyre[:, n - 4 :] = -np.eye(4)  # zu - q (road heights are the last four states)
    q = ca.T @ wa @ ca + weights.q_defl_pm2 * defl.T @ defl + weights.q_tyre_pm2 * tyre.T @ tyre
    r = da.T @ wa @ da + weights.r_force_pn2 * np.eye(4)
    nn = ca.T @ wa @ da
    return 0.5 * (q + q.T), 0.5 * (r + r.T), nn


class Lqr(_ObserverBased):
    """Observer-based LQR on the road-augmented linear model.

    Parameters
    ----------
    plant
        ``fieldkit.plant.params.PlantParams``.
    weights
        Cost weights (:class:`LqrWeights`).
    f_max_n
        Own saturation of each corner command [N] (inf: only the actuator limits).
    tuning
        Observer noise model.
    rate_hz
        Control rate [Hz].
    observer, ekf_actuator, ekf_tuning
        The observer, as for :class:`Skyhook` (``"nonlinear"``: called ``lqr-ekf``; the
        gain acts on the extended filter's first states, the linear model's).
    """

    name = "lqr"

    def __init__(
        self,
        plant: PlantParams,
        weights: LqrWeights | None = None,
        *,
        f_max_n: float = math.inf,
        tuning: KalmanTuning | None = None,
        rate_hz: float = 1000.0,
        observer: str = "linear",
        ekf_actuator: str = "valve",
        ekf_tuning: NonlinearTuning | None = None,
    ) -> None:
        super().__init__(plant, tuning, rate_hz, f_max_n, observer, ekf_actuator, ekf_tuning)
        self.weights = weights if weights is not None else LqrWeights()
        q, r, nn = lqr_cost_matrices(self.model, self.weights)
        self.gain, self.riccati = lqr_gain(self.model.a, self.model.b, q, r, nn)

    @property
    def kind(self) -> int:
        """Kernel kind code."""
        return KIND_LQR if self.ekf_model is None else KIND_LQR_EKF

    def pack(self) -> np.ndarray:
        """Parameter vector (layout ``LQ_*`` of :mod:`fieldkit.control.linear_kernel`)."""
        head = np.zeros(lk.LQ_K)
        head[lk.LQ_F_MAX] = _f_max_packed(self.f_max_n)
        head[lk.LQ_N] = float(self.model.n)
        return np.concatenate([head, self.gain.ravel(), self.observer_params])

    def describe(self) -> dict[str, Any]:
        """Parameters (weights), units in the names."""
        return {**self._describe_common(), "weights": asdict(self.weights)}


@dataclass(frozen=True)
class TuneResult:
    """Outcome of a gain search.

    Attributes
    ----------
    controller
        The controller with the best gains found.
    j_cost
        J of Eq. (12) on the training road with those gains [sum of SI RMS values].
    j_passive
        J of the passive plant on the same road.
    params
        The chosen parameters by name.
    history
        (parameters, J) of every evaluation, in order.
    training
        Description of the training road (name, seed, duration, speed, actuator).
    """

    controller: Controller
    j_cost: float
    j_passive: float
    params: dict[str, float]
    history: list[tuple[dict[str, float], float]] = field(default_factory=list)
    training: dict[str, Any] = field(default_factory=dict)

    @property
    def improvement_pct(self) -> float:
        """Reduction of J against passive [%]."""
        return 100.0 * (1.0 - self.j_cost / self.j_passive)
