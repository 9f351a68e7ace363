"""The linear peers' shipped gains: skyhook and LQR with the gains, observer and force limit
that ``fieldkit train --linear`` found (:mod:`fieldkit.sim.tuning.linear`),
read from ``fieldkit/data/controllers/linear_gains.json``; and the peers' own force limit
(``docs/sim.md``, "Force limit")."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from fieldkit.control.linear import Lqr, LqrWeights, Skyhook
from fieldkit.control.observer import KalmanTuning
from fieldkit.core.errors import ControllerError, unknown_name
from fieldkit.plant.params import PlantParams

IDEAL_LIMIT_FACTOR = 4.0
"""Own command limit of the ideal-actuator peers, in multiples of ``Ps*A2`` [-]."""


def force_limit(plant: PlantParams, actuator: str) -> float:
    """Own saturation of the tuned peers [N]: ``IDEAL_LIMIT_FACTOR * Ps*A2`` for the ideal
    actuator (a start-up guard, ``docs/sim.md`` "Force limit"; the actuator itself is
    unlimited), the cylinder capacity ``Ps*A2`` for the valve."""
    cap = float(plant.actuator.max_force_n)
    return IDEAL_LIMIT_FACTOR * cap if actuator == "ideal" else cap


GAINS_FILE = "linear_gains.json"
"""Shipped gains, in ``fieldkit/data/controllers/``, written by ``fieldkit train --linear``
(:func:`fieldkit.sim.tuning.linear.build_gains`): per actuator and controller the
parameters, the training J, the passive J and the training roads. Rerun it after the plant
preset or the actuator model changes."""


def gains_path() -> Path:
    """Path of the shipped gains file inside the package."""
    from fieldkit.core.data import data_path

    return data_path("controllers", GAINS_FILE)


def shipped_gains() -> dict[str, Any]:
    """The shipped gains file as a dict (``{actuator: {"skyhook"|"lqr": {...}}}``)."""
    path = gains_path()
    try:
        doc: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as err:
        raise ControllerError(
            f"cannot read the shipped linear gains {str(path)!r} ({err}); rebuild them with "
            "`fieldkit train --linear`"
        ) from err
    return doc


def peer_tuning(convention: str) -> KalmanTuning:
    """Observer of the tuned peers: designed for the class-D road of the training roads'
    PSD ``convention``, the same observer as the fuzzy controllers'
    (:func:`fieldkit.sim.tuning.fuzzy.observer_for`)."""
    return KalmanTuning(road_convention=convention)


def _tuned(name: str, actuator: str) -> tuple[dict[str, float], KalmanTuning]:
    table = shipped_gains()["actuators"]
    if actuator not in table:
        raise unknown_name("actuator model", actuator, list(table))
    entry = table[actuator][name]
    params = {k: float(v) for k, v in entry["params"].items()}
    obs = entry.get("observer")  # an entry without one runs the default observer
    tuning = KalmanTuning(**{**obs, "sensors": tuple(obs["sensors"])}) if obs else KalmanTuning()
    return params, tuning


def tuned_skyhook(plant: PlantParams, actuator: str = "valve", **kwargs: Any) -> Skyhook:
    """Skyhook with the shipped gains and observer for ``actuator`` (:func:`shipped_gains`),
    saturated at :func:`force_limit` unless ``f_max_n`` is given."""
    kwargs.setdefault("f_max_n", force_limit(plant, actuator))
    g, tuning = _tuned("skyhook", actuator)
    kwargs.setdefault("tuning", tuning)
    return Skyhook(
        plant, g["c_sky_nspm"], g["c_pitch_nmsprad"], g["c_roll_nmsprad"], g["c_cancel_nspm"],
        **kwargs,
    )  # fmt: skip


def tuned_lqr(plant: PlantParams, actuator: str = "valve", **kwargs: Any) -> Lqr:
    """LQR with the shipped weights and observer for ``actuator`` (:func:`shipped_gains`),
    saturated at :func:`force_limit` unless ``f_max_n`` is given."""
    kwargs.setdefault("f_max_n", force_limit(plant, actuator))
    p, tuning = _tuned("lqr", actuator)
    kwargs.setdefault("tuning", tuning)
    w = LqrWeights(
        w_acc=(1.0, 1.0, p["w_roll"]),
        q_defl_pm2=p["q_defl_pm2"],
        q_tyre_pm2=p["q_tyre_pm2"],
        r_force_pn2=p["r_force_pn2"],
    )
    return Lqr(plant, w, **kwargs)
