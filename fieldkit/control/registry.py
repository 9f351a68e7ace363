"""Controllers by name: ``get_controller(name, actuator=..., plant=...)``.

Names: ``passive``, ``skyhook``, ``lqr`` (the linear peers with the gains shipped in
:mod:`fieldkit.sim.tuning.linear`, tuned per actuator),
``ts-fixed``, ``vu-ts``, ``bp-ts``, ``afsa-bp-ts`` (the fuzzy defaults shipped in
``fieldkit/data/controllers/<name>_<actuator>.json``, produced by
``fieldkit train --build-defaults --actuator <actuator>``; the linear
gains are in ``linear_gains.json`` beside them, produced by
``fieldkit train --linear``), or a path ending in ``.json``
(a trained controller file, :mod:`fieldkit.control.model_io`). Each shipped fuzzy default
is tuned for one actuator model, so the actuator is part of the look-up.

``afsa-bp-ts-2in`` is the paper's two-input AFSA-BP&T-S: its own file where the shipped
default is the full-state structure (:mod:`fieldkit.sim.tuning.defaults`), otherwise
the default itself under that name.

``skyhook-ekf``, ``lqr-ekf`` are the linear peers with their shipped gains on the extended
Kalman observer (``observer="nonlinear"`` of :mod:`fieldkit.control.linear`: the Eq. (1)
strut and, under the valve, its oil states in the filter's model).
"""

from __future__ import annotations

from pathlib import Path

from fieldkit.control import model_io
from fieldkit.control.base import Controller, Passive
from fieldkit.core.errors import ControllerError, unknown_name
from fieldkit.core.signals import ACTUATORS
from fieldkit.plant.params import PlantParams

FUZZY_DEFAULTS: tuple[str, ...] = ("ts-fixed", "vu-ts", "bp-ts", "afsa-bp-ts")
"""Names of the shipped fuzzy controllers."""
LINEAR: tuple[str, ...] = ("skyhook", "lqr")
"""Names of the linear peers (fieldkit.control.linear)."""
TWO_INPUT = "afsa-bp-ts-2in"
"""The paper's two-input AFSA-BP&T-S (see the module docstring)."""
LINEAR_EKF: tuple[str, ...] = ("skyhook-ekf", "lqr-ekf")
"""The linear peers on the extended Kalman observer (see the module docstring)."""
NAMES: tuple[str, ...] = ("passive", *LINEAR, *FUZZY_DEFAULTS, TWO_INPUT, *LINEAR_EKF)
"""Every controller name the registry knows."""


def default_path(name: str, actuator: str) -> Path:
    """Path of a shipped fuzzy default inside the package."""
    from fieldkit.core.data import data_path

    return data_path("controllers", f"{name}_{actuator}.json")


def get_controller(
    name: str, *, actuator: str = "valve", plant: PlantParams | None = None
) -> Controller:
    """The controller called ``name``, tuned for ``actuator``.

    Parameters
    ----------
    name
        One of :data:`NAMES` or a path ending in ``.json``.
    actuator
        ``"ideal"`` or ``"valve"``: which tuning to load.
    plant
        Plant parameters for the linear peers (``paper`` preset if None).

    Raises
    ------
    ParameterError
        Unknown name or actuator (the message lists the valid ones).
    ControllerError
        A model file is missing or malformed.
    """
    if name.endswith(".json"):
        return model_io.load(name)
    if actuator not in ACTUATORS:
        raise unknown_name("actuator", actuator, ACTUATORS)
    if name == "passive":
        return Passive()
    if name in (*FUZZY_DEFAULTS, TWO_INPUT):
        ctrl = model_io.load(shipped_path(name, actuator))
        return ctrl if ctrl.name == name else ctrl.with_(label=name)
    if name in LINEAR:
        return _linear(name, actuator, plant)
    if name in LINEAR_EKF:
        return _linear(name.removesuffix("-ekf"), actuator, plant, observer="nonlinear")
    raise unknown_name("controller", name, [*NAMES, "<file>.json"])


def shipped_path(name: str, actuator: str) -> Path:
    """The model file behind a shipped fuzzy name: ``<name>_<actuator>.json``, and for
    ``afsa-bp-ts-2in`` the default ``afsa-bp-ts`` file where that default is itself the
    two-input form.

    Raises
    ------
    ControllerError
        The file is missing (the message says how to rebuild it).
    """
    path = default_path(name, actuator)
    if name == TWO_INPUT and not path.exists():
        default = default_path("afsa-bp-ts", actuator)
        if default.exists() and model_io.load(default).state_gain is None:
            return default
    if not path.exists():
        from fieldkit.core.data import PACKAGE_DIR

        raise ControllerError(
            f"shipped controller {name!r} for actuator {actuator!r} is missing: no file "
            f"{path} in the fieldkit package at {PACKAGE_DIR}; reinstall fieldkit there "
            "(`pip install -e .` in a clone) or rebuild the shipped controllers with "
            "`fieldkit train --build-defaults`"
        )
    return path


def _linear(
    name: str, actuator: str, plant: PlantParams | None, observer: str = "linear"
) -> Controller:
    from fieldkit.control.gains import tuned_lqr, tuned_skyhook
    from fieldkit.plant.params import get_preset

    plant = plant if plant is not None else get_preset("paper")
    factory = tuned_skyhook if name == "skyhook" else tuned_lqr
    ctrl: Controller = factory(plant, actuator, observer=observer, ekf_actuator=actuator)
    return ctrl
