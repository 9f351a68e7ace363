"""Closed-loop tuning of the fuzzy controller for J (Eq. 12) and the FNN's training record.

:func:`tune_fuzzy` chooses the channel scales and the damper compensation of the
fixed-universe controller, :func:`tune_alpha` the classic variable universe (the FNN's
ideal expansion factors), and :func:`make_training_data` logs the FNN's samples from a
closed-loop run; both consequent structures (:data:`STRUCTURES`) are tuned. Everything
runs on training roads only (:data:`TRAINING_SEEDS`), each actuator on its own. The method
and its choices: ``docs/sim.md`` ("The fuzzy controllers' tuning")."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.optimize

from fieldkit.control.fuzzy import ClassicAlpha, RuleBase
from fieldkit.control.fuzzy_controller import ChannelScales, FuzzyController
from fieldkit.control.fuzzy_kernel import D_X1, D_X2
from fieldkit.control.gains import force_limit
from fieldkit.control.training.target import TrainingData
from fieldkit.core.errors import FieldkitError, TrainingError
from fieldkit.core.signals import BODY_SIGNALS
from fieldkit.plant.params import PlantParams
from fieldkit.sim.tuning.linear import TRAINING_SEED, first_simplex

if TYPE_CHECKING:
    from fieldkit.control.base import Controller
    from fieldkit.plant.road.inputs import WheelInputs

TRAINING_SEEDS: tuple[int, ...] = (TRAINING_SEED, TRAINING_SEED + 1, TRAINING_SEED + 2)
"""Road seeds tuning and training may use (the evaluation seeds are 0..999)."""
CONTROL_RATE_HZ = 1000.0
"""Control rate of the shipped fuzzy controllers [Hz], the plant's rate: a high-gain
velocity term needs the fast tick (``docs/sim.md``, "Control rate and observer sensors")."""
OBSERVER_SENSORS: tuple[str, ...] = ("corner_acc", "gyro")
"""Sensors of the fuzzy controllers' observer: the strut-top accelerometers and the gyros.
With the displacement sensors a high skyhook gain on the velocity estimates drives the body
(``docs/sim.md``, "Control rate and observer sensors"); Fig. 5's observer study keeps its
own sensor set (:mod:`fieldkit.studies.fig5`)."""
STRUCTURES: tuple[str, ...] = ("two-input", "full-state")
"""Consequent structures of the fuzzy controllers: the paper's two-input form, and the
full-state form whose consequents also carry the LQR peer's state feedback."""
RULES = RuleBase(k_acc=1.0, k_vel=1.0, s_acc=0.5, s_vel=0.5)
"""Rule base of the shipped controllers: unit local gains (the channel scales carry the
physical gains) stiffening by 50 % from ZO to NB/PB."""


@dataclass(frozen=True)
class TuningSetup:
    """The training scenario.

    Attributes
    ----------
    plant_preset
        Plant preset name (``fieldkit.plant.params.get_preset``).
    actuator
        ``"ideal"`` or ``"valve"``.
    road
        Road name.
    speed_mps
        Speed [m/s] (20 km/h).
    duration_s
        Length of each tuning run [s].
    seeds
        Road seeds (training seeds only): the two roads the linear peers are tuned on
        (:mod:`fieldkit.sim.tuning.linear`); one road over-fits the full-state tuning.
    convention
        Road PSD convention (``"paper"``, the one the paper preset is calibrated on).
    rate_hz
        Control rate of the tuned controllers [Hz] (the plant runs at 1 kHz).
    structure
        ``"two-input"`` (the paper's channels alone) or ``"full-state"`` (the channels on
        top of the shipped LQR peer's state feedback and observer for ``actuator``).
    """

    plant_preset: str = "paper"
    actuator: str = "valve"
    road: str = "class-d"
    speed_mps: float = 20.0 / 3.6
    duration_s: float = 20.0
    seeds: tuple[int, ...] = (1000, 1001)
    convention: str = "paper"
    rate_hz: float = CONTROL_RATE_HZ
    structure: str = "two-input"

    def __post_init__(self) -> None:
        if self.structure not in STRUCTURES:
            raise TrainingError(
                f"unknown fuzzy structure {self.structure!r}; valid: {', '.join(STRUCTURES)}"
            )
        bad = [s for s in self.seeds if s not in TRAINING_SEEDS]
        if bad:
            raise TrainingError(
                f"tuning seeds {bad} are not training seeds {TRAINING_SEEDS}; the evaluation "
                "seeds must never be tuned on"
            )

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (provenance)."""
        return asdict(self)


def setup_from_dict(d: dict[str, Any]) -> TuningSetup:
    """Inverse of :meth:`TuningSetup.to_dict` (e.g. a model file's ``provenance["tuning"]``);
    missing fields take their defaults."""
    known = {f: d[f] for f in TuningSetup.__dataclass_fields__ if f in d}
    if "seeds" in known:
        known["seeds"] = tuple(int(v) for v in known["seeds"])
    return TuningSetup(**known)


def observer_for(plant: PlantParams, convention: str, rate_hz: float = 1000.0) -> np.ndarray:
    """The packed Kalman observer the fuzzy controllers use (:data:`OBSERVER_SENSORS`;
    design road class D at 20 km/h in ``convention``)."""
    from fieldkit.control.observer import KalmanTuning, observer_pack

    tuning = KalmanTuning(road_convention=convention, sensors=OBSERVER_SENSORS)
    return observer_pack(plant, tuning, 1.0 / rate_hz)


def structure_base(plant: PlantParams, setup: TuningSetup) -> tuple[np.ndarray, np.ndarray | None]:
    """(packed observer, state gain or None) of the controllers of ``setup.structure``.

    Two-input: the accelerometer/gyro observer (:func:`observer_for`), no state term.
    Full-state: the shipped LQR peer for ``setup.actuator``
    (:func:`fieldkit.control.gains.tuned_lqr`): its observer (designed for the training
    roads' PSD, :func:`fieldkit.control.gains.peer_tuning`, the same as the two-input one)
    and its gain ``K`` (4, 18) on the full estimate (body, wheels, their rates, the four
    road heights).
    """
    if setup.structure == "two-input":
        return observer_for(plant, setup.convention, setup.rate_hz), None
    from fieldkit.control.gains import tuned_lqr

    lqr = tuned_lqr(plant, setup.actuator, rate_hz=setup.rate_hz)
    return lqr.observer_params, lqr.gain


def controller_from_vector(
    plant: PlantParams,
    observer: np.ndarray,
    z: np.ndarray,
    *,
    universe: str = "fixed",
    alpha: ClassicAlpha | None = None,
    fnn_theta: np.ndarray | None = None,
    label: str = "ts-fixed",
    rate_hz: float = CONTROL_RATE_HZ,
    f_max_n: float = math.inf,
    state_gain: np.ndarray | None = None,
) -> FuzzyController:
    """Build a body-level fuzzy controller from the tuning vector ``z``.

    ``z = [ln acc_h, ln vel_h, ln F_h, ln acc_p, ln vel_p, ln M_p, ln acc_r, ln vel_r,
    ln M_r, gamma]`` (SI units inside the logs: m/s^2, m/s, N; rad/s^2, rad/s, N m).
    ``state_gain``: the full-state term (None: the two-input structure).
    """
    z = np.asarray(z, dtype=float)
    sp = plant.sprayer
    scales = tuple(
        ChannelScales(
            float(np.exp(z[3 * k])), float(np.exp(z[3 * k + 1])), float(np.exp(z[3 * k + 2]))
        )
        for k in range(3)
    )
    return FuzzyController(
        observer=observer,
        geometry=(sp.front_axle_m, sp.rear_axle_m, sp.track_m),
        c_eq_nspm=plant.hps.linear_damping_Nspm(),
        scales=scales,
        rules=RULES,
        universe=universe,
        alpha=alpha or ClassicAlpha(),
        fnn_theta=fnn_theta,
        allocation="body",
        gamma=float(np.clip(z[9], 0.0, 1.2)),
        label=label,
        rate_hz=rate_hz,
        f_max_n=f_max_n,
        state_gain=state_gain,
    )


IDLE_CHANNEL: tuple[float, float] = (1e-6, 1.0)
"""``(K/J, skyhook gain [N s/m or N m s/rad])`` of an idle channel: the start of the
full-state search: its forces are negligible (the body accelerations are the LQR peer's
to within 1e-4 relative, tested), so the search starts from that peer."""


def start_vector(
    actuator: str, structure: str = "two-input", plant: PlantParams | None = None
) -> np.ndarray:
    """Starting point of the search: an engineer's first guess per actuator (two-input), or
    the LQR peer alone, its three channels idle and no damper compensation (full-state,
    which needs ``plant`` for the body inertias)."""
    force = 2.0e4 if actuator == "ideal" else 4.0e3
    gamma = 0.9 if actuator == "ideal" else 0.0
    z = np.log([3.0, 0.3, force, 3.0, 0.3, force * 2.3, 1.0, 0.1, force * 0.95])
    z = np.concatenate([z, [gamma]])
    if structure == "full-state":
        if plant is None:
            raise TrainingError("start_vector: the full-state start needs the plant")
        sp = plant.sprayer
        inertia = (sp.body_mass_kg, sp.pitch_inertia_kgm2, sp.roll_inertia_kgm2)
        for ch in range(3):
            z = _channel_vector(z, ch, IDLE_CHANNEL[0], inertia[ch], IDLE_CHANNEL[1])
        z[9] = 0.0
    return z


def body_rms_rows(
    plant: PlantParams,
    roads: Sequence[WheelInputs],
    controller: Controller | None,
    actuator: str,
) -> np.ndarray | None:
    """(n_roads, 3) RMS of body, pitch and roll acceleration of ``controller`` on each road,
    or None when any run fails (unstable or diverged). The one road loop of the fuzzy
    tuning and of :mod:`fieldkit.studies.limits`."""
    from fieldkit.sim.engine import simulate

    rows = np.empty((len(roads), 3))
    for k, road in enumerate(roads):
        try:
            r = simulate(plant, road, controller, actuator=actuator)
        except FieldkitError:
            return None
        rows[k] = [r.rms(s) for s in BODY_SIGNALS]
    return rows


class _Evaluator:
    """J of Eq. (12) for a controller, averaged over the setup's roads (cached inputs)."""

    def __init__(self, setup: TuningSetup) -> None:
        from fieldkit.plant.params import get_preset
        from fieldkit.plant.road.profile import make_wheel_inputs

        self.setup = setup
        self.plant = get_preset(setup.plant_preset)
        self.inputs = [
            make_wheel_inputs(
                setup.road, setup.speed_mps, setup.duration_s, seed=s, convention=setup.convention
            )
            for s in setup.seeds
        ]
        self.n_eval = 0

    def j(self, controller: FuzzyController) -> float:
        self.n_eval += 1
        rows = body_rms_rows(self.plant, self.inputs, controller, self.setup.actuator)
        if rows is None:
            return 1e3  # unstable or diverged: worse than any working controller
        total = 0.0
        for b, p, r in rows:
            total += b + p + r  # Eq. (12), summed road by road
        return total / len(self.inputs)


PRESCAN_K_RATIOS: tuple[float, ...] = (0.1, 0.3, 0.6, 0.9)
"""Inertial gains ``K/J`` of the per-channel prescan (below the sampled loop's bound of
about 1.1 at 1 kHz, :mod:`fieldkit.studies.limits`)."""
PRESCAN_SKYHOOK: tuple[float, ...] = (1e4, 1e5, 3e5, 1e6, 3e6)
"""Skyhook gains of the prescan [N s/m] (heave) or [N m s/rad] (pitch, roll)."""


LINEAR_EDGE_ACC = 50.0
"""Acceleration at the universe edge of a linear channel pair [m/s^2 or rad/s^2]."""
LINEAR_EDGE_VEL = 2.0
"""Velocity at the universe edge of a linear channel pair [m/s or rad/s]."""


def linear_channel(k_acc: float, k_vel: float) -> ChannelScales:
    """Channel scales realising the linear pair ``F = -k_acc a - k_vel v`` (inertial gain
    [N s^2/m or N m s^2/rad], skyhook gain [N s/m or N m s/rad]) with the rule base
    :data:`RULES` near ZO: the output scale is the larger of the two terms at the edges
    :data:`LINEAR_EDGE_ACC`, :data:`LINEAR_EDGE_VEL`, which the road never reaches, so the
    universe's edge does not saturate the channel."""
    force = max(LINEAR_EDGE_ACC * k_acc, LINEAR_EDGE_VEL * k_vel)
    return ChannelScales(force / k_acc, force / k_vel, force)


def _channel_vector(
    z: np.ndarray, ch: int, k_ratio: float, inertia: float, kv: float
) -> np.ndarray:
    """``z`` with channel ``ch`` set to the linear pair ``(k_ratio * inertia, kv)``."""
    sc = linear_channel(k_ratio * inertia, kv)
    out = z.copy()
    out[3 * ch : 3 * ch + 3] = np.log([sc.acc, sc.vel, sc.force])
    return out


SIMPLEX_STEP = np.array([0.7] * 9 + [0.2])
"""Edge of Nelder-Mead's first simplex in :func:`tune_fuzzy`: 0.7 in the logarithm of each
channel scale (a factor of 2) and 0.2 in ``gamma``. scipy's default (5 % of each
coordinate) is a step of 5 % in ``ln 3 m/s^2`` and leaves the small logs nearly fixed."""
ALPHA_SIMPLEX_STEP = np.array([0.2, 0.1, 0.2, 0.1])
"""Edge of the first simplex of :func:`tune_alpha` in ``(tau1, eps1, tau2, eps2)``."""


def tune_fuzzy(
    setup: TuningSetup, *, max_evals: int = 400, prescan: bool = True
) -> tuple[FuzzyController, float]:
    """Tune the fixed-universe controller for J; returns (controller, J).

    With ``prescan`` (the default) each channel in turn (heave, pitch, roll) first takes the
    best of a grid of linear inertial / skyhook pairs (:data:`PRESCAN_K_RATIOS` x
    :data:`PRESCAN_SKYHOOK`, 60 runs in all), the start vector kept when no pair beats it;
    Nelder-Mead then refines all ten parameters. Why: J weighs roll little, so from the
    engineer's start vector the simplex settles with a nearly idle roll channel
    (``docs/sim.md``, "Prescan and first simplex").
    """
    ev = _Evaluator(setup)
    obs, state_gain = structure_base(ev.plant, setup)
    f_max = force_limit(ev.plant, setup.actuator)  # the peers' start-up guard

    def build(z: np.ndarray) -> FuzzyController:
        return controller_from_vector(
            ev.plant, obs, z, rate_hz=setup.rate_hz, f_max_n=f_max, state_gain=state_gain
        )

    def cost(z: np.ndarray) -> float:
        return ev.j(build(z))

    z0 = start_vector(setup.actuator, setup.structure, ev.plant)
    if prescan:
        sp = ev.plant.sprayer
        inertia = (sp.body_mass_kg, sp.pitch_inertia_kgm2, sp.roll_inertia_kgm2)
        best = cost(z0)
        for ch in range(3):
            base = z0
            for kr in PRESCAN_K_RATIOS:
                for kv in PRESCAN_SKYHOOK:
                    z = _channel_vector(base, ch, kr, inertia[ch], kv)
                    j = cost(z)
                    if j < best:
                        best, z0 = j, z
    res = scipy.optimize.minimize(
        cost,
        z0,
        method="Nelder-Mead",
        options={
            "maxfev": max_evals,
            "xatol": 1e-3,
            "fatol": 1e-4,
            "initial_simplex": first_simplex(z0, SIMPLEX_STEP),
        },
    )
    return build(res.x), float(res.fun)


def tune_alpha(
    setup: TuningSetup, base: FuzzyController, *, max_evals: int = 150
) -> tuple[ClassicAlpha, float]:
    """Tune the classic expansion factors of ``base`` (variable universe) for J."""
    ev = _Evaluator(setup)

    def alpha_of(v: np.ndarray) -> ClassicAlpha:
        return ClassicAlpha(
            float(np.clip(v[0], 0.05, 2.0)),
            float(np.clip(v[1], 0.01, 1.0)),
            float(np.clip(v[2], 0.05, 2.0)),
            float(np.clip(v[3], 0.01, 1.0)),
        )

    def cost(v: np.ndarray) -> float:
        return ev.j(base.with_(universe="classic", alpha=alpha_of(v), label="vu-ts"))

    v0 = np.array([0.5, 0.3, 0.5, 0.3])
    res = scipy.optimize.minimize(
        cost,
        v0,
        method="Nelder-Mead",
        options={"maxfev": max_evals, "initial_simplex": first_simplex(v0, ALPHA_SIMPLEX_STEP)},
    )
    return alpha_of(res.x), float(res.fun)


def make_training_data(
    setup: TuningSetup,
    controller: FuzzyController,
    *,
    seed: int = 1001,
    duration_s: float = 50.0,
    decimate: int = 11,
) -> TrainingData:
    """Closed-loop record of ``controller`` (classic universe) as FNN samples.

    Every ``decimate``-th control tick's logged channel inputs ``x = (x1_n, x2_n)`` (the
    channels rotate tick by tick, so all three appear) with the ideal factors
    ``e' = alpha(x)`` of the controller's tuned classic map. ``decimate`` is prime to the
    3 channels. The engine logs at 1 kHz and holds the diagnostics between ticks, so the
    ticks are taken first (every ``1000 / rate_hz``-th sample).
    """
    from fieldkit.plant.road.profile import make_wheel_inputs
    from fieldkit.sim.engine import simulate

    if seed not in TRAINING_SEEDS:
        raise TrainingError(f"training record seed {seed} is not a training seed {TRAINING_SEEDS}")
    ev = _Evaluator(setup)
    inp = make_wheel_inputs(
        setup.road, setup.speed_mps, duration_s, seed=seed, convention=setup.convention
    )
    r = simulate(ev.plant, inp, controller.with_(universe="classic"), actuator=setup.actuator)
    n_sub = round(float(r.metadata["fs_hz"]) / controller.rate_hz)
    x = r.diagnostics[::n_sub][1::decimate][:, [D_X1, D_X2]]
    t = controller.alpha(x[:, 0], x[:, 1])
    desc = {
        "record": f"{setup.road} {setup.convention} {setup.speed_mps:.3f} m/s seed={seed} "
        f"{duration_s:g} s, closed loop under the tuned classic VU controller",
        "plant_preset": setup.plant_preset,
        "actuator": setup.actuator,
        "ideal_alpha": asdict(controller.alpha),
        "decimate": decimate,
        "rate_hz": controller.rate_hz,
    }
    return TrainingData.from_samples(x, t, description=desc)
