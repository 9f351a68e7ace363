"""Gain search for the linear peers (skyhook, LQR): minimise J of Eq. (12) on training roads.

The training roads are seeded class-D realisations (seeds from :data:`TRAINING_SEED` on,
never the evaluation seeds 0..999); the actuator model is fixed before the search, and
gains that make the loop diverge score ``inf``. The search (Latin hypercube, a coordinate
sweep, then Nelder-Mead on the base-10 logarithms of the gains) is deterministic.
``fieldkit train --linear`` writes the shipped gains
(:func:`fieldkit.control.gains.gains_path`). The search and the peers' force limit:
``docs/sim.md`` ("The linear peers' gain search")."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import asdict
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.optimize
import scipy.stats

from fieldkit.control.base import Controller
from fieldkit.control.gains import (
    force_limit,
    gains_path,
    peer_tuning,
    shipped_gains,
)
from fieldkit.control.linear import Lqr, LqrWeights, Skyhook, TuneResult
from fieldkit.control.observer import KalmanTuning
from fieldkit.core.errors import ControllerError, ParameterError, SimulationError, unknown_name
from fieldkit.core.signals import ACTUATORS
from fieldkit.plant.params import PlantParams

if TYPE_CHECKING:
    from fieldkit.plant.road.inputs import WheelInputs
    from fieldkit.sim.result import SimulationResult

TRAINING_SEED = 1000
"""Default seed of the training road (evaluation seeds are below 1000)."""


def eq12_cost(result: SimulationResult) -> float:
    """J of Eq. (12): RMS body + RMS roll + RMS pitch acceleration of a SimulationResult."""
    return float(result.rms("body_acc") + result.rms("pitch_acc") + result.rms("roll_acc"))


def _training_road(
    road: str, speed_mps: float, duration_s: float, seed: int, convention: str
) -> WheelInputs:
    from fieldkit.plant.road.profile import make_wheel_inputs

    if seed < TRAINING_SEED:
        raise ParameterError(
            f"training seed {seed} is in the evaluation range 0..{TRAINING_SEED - 1}; "
            f"tune on seeds >= {TRAINING_SEED}"
        )
    return make_wheel_inputs(road, speed_mps, duration_s, seed=seed, convention=convention)


SIMPLEX_STEP_DECADES = 0.5
"""Edge of Nelder-Mead's first simplex, in decades of each gain: scipy's default (5 % of
each coordinate) is too small a step to leave a region where J is flat."""


COORDINATE_POINTS = 8
"""Points per coordinate of the search's sweep stage."""


def first_simplex(
    z: np.ndarray,
    step: float | np.ndarray,
    lo: np.ndarray | None = None,
    hi: np.ndarray | None = None,
) -> np.ndarray:
    """First simplex of Nelder-Mead around ``z``: ``z`` and one vertex per coordinate moved
    by ``step`` (a scalar or one per coordinate), towards the inside of ``[lo, hi]`` where
    ``z + step`` would leave it (no bounds: always ``z + step``). Used by this search and by
    the fuzzy tuning (:mod:`fieldkit.sim.tuning.fuzzy`)."""
    z = np.asarray(z, dtype=float)
    steps = np.broadcast_to(np.asarray(step, dtype=float), z.shape)
    lo_ = np.full(z.shape, -np.inf) if lo is None else np.asarray(lo, dtype=float)
    hi_ = np.full(z.shape, np.inf) if hi is None else np.asarray(hi, dtype=float)
    out = np.tile(z, (z.size + 1, 1))
    for k in range(z.size):
        up = z[k] + steps[k]
        out[k + 1, k] = up if up <= hi_[k] else z[k] - steps[k]
    return np.asarray(np.clip(out, lo_, hi_))


def _search(
    plant: PlantParams,
    actuator: str,
    build: Callable[[dict[str, float]], Controller],
    names: tuple[str, ...],
    x0: np.ndarray,
    bounds: list[tuple[float, float]],
    *,
    road: str,
    speed_mps: float,
    duration_s: float,
    seed: int,
    convention: str,
    max_evals: int,
    n_roads: int,
) -> TuneResult:
    from fieldkit.sim.engine import simulate

    roads = [
        _training_road(road, speed_mps, duration_s, seed + k, convention) for k in range(n_roads)
    ]
    j_passive = float(
        np.mean([eq12_cost(simulate(plant, r, None, actuator=actuator)) for r in roads])
    )
    history: list[tuple[dict[str, float], float]] = []

    def cost(z: np.ndarray) -> float:
        params = {n: float(10.0**v) for n, v in zip(names, z, strict=True)}
        try:
            ctrl = build(params)
            j = float(
                np.mean([eq12_cost(simulate(plant, r, ctrl, actuator=actuator)) for r in roads])
            )
        except SimulationError:  # diverged on any training road: rejected
            j = math.inf
        if not math.isfinite(j):
            j = math.inf
        history.append((params, j))
        return j if math.isfinite(j) else 1e6

    # stage 1: the class defaults and a seeded Latin-hypercube sample of the box
    n_explore = max(1, max_evals // 3)
    sampler = scipy.stats.qmc.LatinHypercube(d=len(names), seed=seed)
    lo = np.array([b[0] for b in bounds])
    hi = np.array([b[1] for b in bounds])
    starts = [np.clip(x0, lo, hi), *(lo + (hi - lo) * sampler.random(n_explore - 1))]
    scores = [cost(z) for z in starts]
    # stage 2: one sweep along each coordinate (COORDINATE_POINTS evenly over its bounds,
    # the others held at the best point so far): J weighs roll little, and a search that
    # starts with an idle roll gain finds no slope to follow
    z_best = starts[int(np.argmin(scores))]
    j_best = float(min(scores))
    for k in range(len(names)):
        base = z_best.copy()
        for v in np.linspace(lo[k], hi[k], COORDINATE_POINTS):
            z = base.copy()
            z[k] = v
            j = cost(z)
            if j < j_best:
                z_best, j_best = z, j
    # stage 3: Nelder-Mead from the best point with the remaining budget
    scipy.optimize.minimize(
        cost,
        z_best,
        method="Nelder-Mead",
        bounds=bounds,
        options={
            "maxfev": max(1, max_evals - n_explore - COORDINATE_POINTS * len(names)),
            "xatol": 0.02,
            "fatol": 1e-4,
            "initial_simplex": first_simplex(z_best, SIMPLEX_STEP_DECADES, lo, hi),
        },
    )
    best_params, best_j = min(history, key=lambda h: h[1])
    ctrl: Controller = build(best_params)
    training = {
        "roads": [r.road for r in roads],
        "seeds": [seed + k for k in range(n_roads)],
        "duration_s": duration_s,
        "speed_mps": speed_mps,
        "actuator": actuator,
        "evaluations": len(history),
        "method": "Latin hypercube, coordinate sweep, then Nelder-Mead on log10 parameters",
    }
    return TuneResult(ctrl, best_j, j_passive, best_params, history, training)


def tune_peer(
    controller: str,
    plant: PlantParams,
    actuator: str = "valve",
    *,
    seed: int = TRAINING_SEED,
    road: str = "class-d",
    speed_mps: float = 20.0 / 3.6,
    duration_s: float = 20.0,
    convention: str = "paper",
    max_evals: int = 200,
    n_roads: int = 2,
    tuning: KalmanTuning | None = None,
) -> TuneResult:
    """Choose the gains of the linear peer ``controller`` (``"skyhook"`` or ``"lqr"``)
    minimising J on the training roads.

    Skyhook: the heave, pitch and roll skyhook gains and the damper compensation. LQR: the
    force, strut and tyre deflection and roll weights; the acceleration weights of body and
    pitch stay 1 (Eq. 12 weighs its RMS terms equally), the roll weight is searched because
    J adds RMS values while the LQ cost adds squares.

    Parameters
    ----------
    controller
        ``"skyhook"`` or ``"lqr"``.
    plant
        The plant the peer and its observer are designed for.
    actuator
        ``"ideal"`` or ``"valve"``: fixed before the search.
    seed, road, speed_mps, duration_s, convention
        The training roads: seeds ``seed .. seed + n_roads - 1`` (>= 1000).
    max_evals
        Budget of cost evaluations (each ``n_roads`` closed-loop runs).
    n_roads
        Training roads J is averaged over; gains that diverge on any of them are
        rejected (on one road the search can find gains on the edge of stability).
    tuning
        Observer noise model (default :func:`peer_tuning` of ``convention``).
    """
    tuning = tuning if tuning is not None else peer_tuning(convention)
    f_max = force_limit(plant, actuator)
    build: Callable[[dict[str, float]], Controller]
    if controller == "skyhook":
        names = ("c_sky_nspm", "c_pitch_nmsprad", "c_roll_nmsprad", "c_cancel_nspm")
        x0 = np.log10([30e3, 150e3, 50e3, 10e3])
        bounds = [(0.0, 6.0), (0.0, 7.0), (0.0, 7.0), (0.0, 5.0)]

        def build(p: dict[str, float]) -> Controller:
            return Skyhook(
                plant, p["c_sky_nspm"], p["c_pitch_nmsprad"], p["c_roll_nmsprad"],
                p["c_cancel_nspm"], tuning=tuning, f_max_n=f_max,
            )  # fmt: skip

    elif controller == "lqr":
        names = ("r_force_pn2", "q_defl_pm2", "q_tyre_pm2", "w_roll")
        x0 = np.log10([1e-9, 1e2, 1e2, 1.0])  # inside the bounds below
        bounds = [(-12.0, -3.0), (-2.0, 6.0), (-2.0, 6.0), (-1.0, 2.0)]

        def build(p: dict[str, float]) -> Controller:
            w = LqrWeights(
                w_acc=(1.0, 1.0, p["w_roll"]),
                q_defl_pm2=p["q_defl_pm2"],
                q_tyre_pm2=p["q_tyre_pm2"],
                r_force_pn2=p["r_force_pn2"],
            )
            return Lqr(plant, w, tuning=tuning, f_max_n=f_max)

    else:
        raise unknown_name("linear peer", controller, ("skyhook", "lqr"))
    return _search(
        plant, actuator, build, names, x0, bounds, road=road, speed_mps=speed_mps,
        duration_s=duration_s, seed=seed, convention=convention, max_evals=max_evals,
        n_roads=n_roads,
    )  # fmt: skip


def tune_skyhook(plant: PlantParams, actuator: str = "valve", **training: Any) -> TuneResult:
    """Choose the skyhook gains (heave, pitch, roll, damper compensation) minimising J;
    keyword arguments as :func:`tune_peer`."""
    return tune_peer("skyhook", plant, actuator, **training)


def tune_lqr(plant: PlantParams, actuator: str = "valve", **training: Any) -> TuneResult:
    """Choose the LQR weights (force, strut and tyre deflection, roll) minimising J;
    keyword arguments as :func:`tune_peer`."""
    return tune_peer("lqr", plant, actuator, **training)


def build_command(actuators: tuple[str, ...], max_evals: int) -> str:
    """The ``fieldkit train --linear`` command line that runs :func:`build_gains` with these
    arguments: the gains file's provenance (the same arguments, the same text)."""
    parts = ["fieldkit", "train", "--linear"]
    if set(actuators) != set(ACTUATORS):
        parts += [f"--actuator {a}" for a in actuators]
    return " ".join([*parts, f"--max-evals {max_evals}"])


def build_gains(
    actuators: tuple[str, ...] = tuple(sorted(ACTUATORS)), *, max_evals: int = 200
) -> dict[str, Any]:
    """Tune skyhook and LQR for each actuator on the "paper" preset and write
    :func:`gains_path` (the entries of the other actuators are kept); returns the file's
    content (``fieldkit train --linear``)."""
    from fieldkit._version import __version__
    from fieldkit.plant.params import get_preset

    plant = get_preset("paper")
    try:
        doc = shipped_gains()
    except ControllerError:
        doc = {"actuators": {}}
    doc["format"] = "fieldkit-linear-gains"
    doc["fieldkit_version"] = __version__
    doc["command"] = build_command(actuators, max_evals)
    for actuator in actuators:
        entry: dict[str, Any] = {}
        for name, fn in (("skyhook", tune_skyhook), ("lqr", tune_lqr)):
            res = fn(plant, actuator, max_evals=max_evals)
            entry[name] = {
                "params": {k: float(f"{v:.4g}") for k, v in res.params.items()},
                "j_training": res.j_cost,
                "j_passive_training": res.j_passive,
                "improvement_pct": res.improvement_pct,
                "training": res.training,
                "observer": asdict(getattr(res.controller, "tuning", KalmanTuning())),
                "f_max_n": force_limit(plant, actuator),
            }
            print(f"{name} {actuator}: {entry[name]['params']}, J {res.improvement_pct:+.1f} %")
        doc["actuators"][actuator] = entry
    gains_path().write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    return doc
