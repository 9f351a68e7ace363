"""The 7-DOF sprayer linearised about static equilibrium (Eqs. 1-5), for controller design.

``x' = A x + B u + E w`` with the 14 states of :data:`STATE_NAMES` (deviations from static
equilibrium, SI units, conventions of :mod:`fieldkit.core.signals`), the four active forces
``u`` [N] and the road ``w`` (four heights [m], then their rates [m/s]). The strut is Eq. (1)
linearised at ``xL = 0`` with its statistically equivalent linear damper; the tyre is linear
and always in contact. Matrices: ``docs/plant.md`` ("The linear 7-DOF model")."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.signal import cont2discrete

from fieldkit.core.errors import ParameterError
from fieldkit.core.signals import BODY_SIGNALS
from fieldkit.plant.params import PlantParams

STATE_NAMES: tuple[str, ...] = (
    "z_b",
    "pitch",
    "roll",
    "zu_fl",
    "zu_fr",
    "zu_rl",
    "zu_rr",
    "z_b_rate",
    "pitch_rate",
    "roll_rate",
    "zu_fl_rate",
    "zu_fr_rate",
    "zu_rl_rate",
    "zu_rr_rate",
)
"""State names in order; units m, rad, rad, m x4, then m/s, rad/s, rad/s, m/s x4."""
INPUT_NAMES: tuple[str, ...] = ("f_fl", "f_fr", "f_rl", "f_rr")
"""Active force inputs [N]."""
ROAD_NAMES: tuple[str, ...] = (
    "q_fl",
    "q_fr",
    "q_rl",
    "q_rr",
    "q_fl_rate",
    "q_fr_rate",
    "q_rl_rate",
    "q_rr_rate",
)
"""Road inputs [m] and [m/s]."""


@dataclass(frozen=True)
class Mode:
    """One oscillatory (complex pair) or real mode of ``A``."""

    natural_frequency_hz: float
    """Undamped natural frequency ``|lambda|/(2 pi)`` [Hz]."""
    damped_frequency_hz: float
    """Damped frequency ``|Im lambda|/(2 pi)`` [Hz]; 0 for an over-damped (real) mode."""
    damping_ratio: float
    """``-Re(lambda)/|lambda|`` [-]."""
    eigenvalue: complex
    """The eigenvalue [1/s] (the one with ``Im >= 0`` of a pair)."""
    dominant_state: str
    """Position state with the largest share in the mode shape (energy-normalised)."""


@dataclass(frozen=True)
class DiscreteLinearModel:
    """Zero-order-hold discretisation of :class:`LinearModel` at period ``dt_s``.

    ``x[k+1] = Ad x[k] + Bd u[k] + Ed w[k]``.
    """

    Ad: np.ndarray
    """(14, 14) state transition."""
    Bd: np.ndarray
    """(14, 4) active-force input [per N]."""
    Ed: np.ndarray
    """(14, 8) road input."""
    C_acc: np.ndarray
    """(3, 14) body/pitch/roll acceleration output (same as the continuous model)."""
    D_acc: np.ndarray
    """(3, 4) feed-through of the active forces to the accelerations."""
    F_acc: np.ndarray
    """(3, 8) feed-through of the road to the accelerations."""
    dt_s: float
    """Sample period [s]."""


@dataclass(frozen=True)
class LinearModel:
    """Continuous linear model ``x' = A x + B u + E w`` of the 7-DOF sprayer.

    See the module docstring for the state, input and road orders.
    """

    A: np.ndarray
    """(14, 14) state matrix."""
    B: np.ndarray
    """(14, 4) active-force input matrix [per N]."""
    E: np.ndarray
    """(14, 8) road input matrix (heights then rates)."""
    C_acc: np.ndarray
    """(3, 14) output matrix of body_acc [m/s^2], pitch_acc, roll_acc [rad/s^2]."""
    D_acc: np.ndarray
    """(3, 4) active-force feed-through to the accelerations."""
    F_acc: np.ndarray
    """(3, 8) road feed-through to the accelerations (zero: the road acts via the tyres)."""
    C_defl: np.ndarray
    """(4, 14) strut deflections ``z_s - z_u`` FL..RR [m]."""
    M: np.ndarray
    """(7, 7) mass matrix diag(m_ts, Jp, Jr, m_u x4) [kg, kg m^2]."""
    K: np.ndarray
    """(7, 7) stiffness matrix [N/m, N m/rad, ...]."""
    C: np.ndarray
    """(7, 7) damping matrix [N s/m, ...]."""
    strut_stiffness_npm: float
    """Linearised strut stiffness used [N/m]."""
    strut_damping_Nspm: float
    """Equivalent linear strut damping used [N s/m]."""
    state_names: tuple[str, ...] = STATE_NAMES
    input_names: tuple[str, ...] = INPUT_NAMES
    road_names: tuple[str, ...] = ROAD_NAMES
    acc_names: tuple[str, ...] = BODY_SIGNALS
    """Rows of the acceleration output (``C_acc``): [m/s^2], [rad/s^2], [rad/s^2]."""

    def modes(self) -> list[Mode]:
        """Modes of ``A`` sorted by natural frequency (one entry per complex pair)."""
        lam, vec = np.linalg.eig(self.A)
        out: list[Mode] = []
        done = np.zeros(lam.size, dtype=bool)
        # energy-like weights so heave [m] and pitch [rad] shares compare fairly
        w = np.sqrt(np.diag(self.M))
        for i in np.argsort(np.abs(lam)):
            if done[i]:
                continue
            done[i] = True
            if abs(lam[i].imag) > 1e-9:
                # mark its conjugate
                j = np.argmin(np.abs(lam - np.conj(lam[i])) + done * 1e30)
                done[j] = True
            wn = abs(lam[i])
            shape = np.abs(vec[:7, i]) * w
            out.append(
                Mode(
                    natural_frequency_hz=float(wn / (2 * np.pi)),
                    damped_frequency_hz=float(abs(lam[i].imag) / (2 * np.pi)),
                    damping_ratio=float(-lam[i].real / wn) if wn > 0 else 1.0,
                    eigenvalue=complex(lam[i].real, abs(lam[i].imag)),
                    dominant_state=STATE_NAMES[int(np.argmax(shape))],
                )
            )
        out.sort(key=lambda m: m.natural_frequency_hz)
        return out

    def natural_frequencies(self) -> np.ndarray:
        """Undamped natural frequencies ``|lambda|/(2 pi)`` [Hz] of the oscillatory modes
        (complex pairs of ``A``), ascending."""
        return np.array(
            [m.natural_frequency_hz for m in self.modes() if m.damped_frequency_hz > 0.0]
        )

    def undamped_frequencies(self) -> np.ndarray:
        """Natural frequencies [Hz] of the undamped system ``M q'' + K q = 0``, ascending
        (``sqrt(eig(M^-1 K))/(2 pi)``)."""
        w2 = np.linalg.eigvals(np.linalg.solve(self.M, self.K)).real
        return np.sort(np.sqrt(np.maximum(w2, 0.0))) / (2 * np.pi)

    def modes_frame(self) -> pd.DataFrame:
        """The modes as a table (one row per mode)."""
        return pd.DataFrame([m.__dict__ for m in self.modes()])

    def to_discrete(self, dt_s: float) -> DiscreteLinearModel:
        """Zero-order-hold discretisation (``scipy.signal.cont2discrete``) at ``dt_s`` [s]."""
        if not (np.isfinite(dt_s) and dt_s > 0.0):
            raise ParameterError(f"to_discrete: dt_s = {dt_s!r} must be a positive period [s]")
        bw = np.hstack([self.B, self.E])
        ad, bwd, _, _, _ = cont2discrete(
            (self.A, bw, np.eye(14), np.zeros((14, 12))), dt_s, method="zoh"
        )
        return DiscreteLinearModel(
            Ad=np.asarray(ad),
            Bd=np.asarray(bwd[:, :4]),
            Ed=np.asarray(bwd[:, 4:]),
            C_acc=self.C_acc,
            D_acc=self.D_acc,
            F_acc=self.F_acc,
            dt_s=float(dt_s),
        )


def corner_matrix(plant: PlantParams) -> np.ndarray:
    """(4, 3) map ``T`` from body [z_b, phi, theta] to strut-top heights FL..RR (Eq. 5)."""
    return np.array([[1.0, p, r] for p, r in plant.sprayer.corner_lever_m])


def linearise(plant: PlantParams, *, strut_velocity_rms_mps: float | None = None) -> LinearModel:
    """Linearise the sprayer about static equilibrium.

    Parameters
    ----------
    plant
        Plant parameters.
    strut_velocity_rms_mps
        RMS strut velocity [m/s] for the equivalent linear damper; the strut's
        ``damper_linearisation_velocity_rms_mps`` if None.

    Returns
    -------
    LinearModel
    """
    s, h = plant.sprayer, plant.hps
    k = h.stiffness_npm  # Eq. (1) linearised
    c = h.linear_damping_Nspm(strut_velocity_rms_mps)
    kt, ct = s.tyre_stiffness_npm, s.tyre_damping_Nspm
    t = corner_matrix(plant)  # z_s = T @ [z_b, phi, theta]   Eq. (5)
    # generalised coordinates q = [z_b, phi, theta, zu1..4]; strut deflection d = T qb - zu
    s_mat = np.hstack([t, -np.eye(4)])  # (4, 7): defl = S q
    m_mat = np.diag(
        [s.body_mass_kg, s.pitch_inertia_kgm2, s.roll_inertia_kgm2] + [s.unsprung_mass_kg] * 4
    )
    # strut force on the body = -k*defl - c*defl' (compression pushes up); on the wheel the
    # opposite. Generalised force = S^T * (force on body), so K = k S^T S, C = c S^T S.
    tyre_sel = np.hstack([np.zeros((4, 3)), np.eye(4)])  # zu = P q
    k_mat = k * s_mat.T @ s_mat + kt * tyre_sel.T @ tyre_sel  # Eqs. (2)-(3)
    c_mat = c * s_mat.T @ s_mat + ct * tyre_sel.T @ tyre_sel
    minv = np.linalg.inv(m_mat)
    a = np.zeros((14, 14))
    a[:7, 7:] = np.eye(7)
    a[7:, :7] = -minv @ k_mat
    a[7:, 7:] = -minv @ c_mat
    # active force f_i acts like a strut force: on the body +f (S^T maps body-side forces)
    b = np.zeros((14, 4))
    b[7:, :] = minv @ s_mat.T
    e = np.zeros((14, 8))
    e[7:, :4] = minv @ (kt * tyre_sel.T)
    e[7:, 4:] = minv @ (ct * tyre_sel.T)
    return LinearModel(
        A=a,
        B=b,
        E=e,
        C_acc=a[7:10, :].copy(),
        D_acc=b[7:10, :].copy(),
        F_acc=e[7:10, :].copy(),
        C_defl=np.hstack([s_mat, np.zeros((4, 7))]),
        M=m_mat,
        K=k_mat,
        C=c_mat,
        strut_stiffness_npm=k,
        strut_damping_Nspm=c,
    )
