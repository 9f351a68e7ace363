"""The array contract (:mod:`fieldkit.core.signals`) against the layers that rely on it."""

from __future__ import annotations

from typing import get_args

import pytest

from fieldkit.core import signals as sig
from fieldkit.core.errors import ParameterError


def test_actuators_are_the_literal_default_first() -> None:
    assert sig.ACTUATORS == get_args(sig.Actuator) == ("valve", "ideal")
    assert len(set(sig.ACTUATORS)) == len(sig.ACTUATORS)


def test_every_actuator_is_a_plant_model_and_a_registry_actuator() -> None:
    from fieldkit.control.registry import get_controller
    from fieldkit.plant.actuator import ACT_IDEAL, ACT_VALVE, actuator_kind

    assert {actuator_kind(a) for a in sig.ACTUATORS} == {ACT_IDEAL, ACT_VALVE}
    for a in sig.ACTUATORS:
        get_controller("passive", actuator=a)
    with pytest.raises(ParameterError, match="valid names are: ideal, valve"):
        actuator_kind("servo")


def test_body_signals_are_the_simulation_columns_with_their_units() -> None:
    from fieldkit.sim.result import UNITS

    assert sig.BODY_SIGNALS == ("body_acc", "pitch_acc", "roll_acc")
    assert [UNITS[s] for s in sig.BODY_SIGNALS] == ["m/s^2", "rad/s^2", "rad/s^2"]
    # the first three slots of the measurement vector are the body signals, in this order
    assert (sig.Y_BODY_ACC, sig.Y_PITCH_ACC, sig.Y_ROLL_ACC) == (0, 1, 2)


def test_corner_order_is_the_linear_model_state_order() -> None:
    from fieldkit.plant.linear import INPUT_NAMES, STATE_NAMES

    assert sig.CORNERS == ("fl", "fr", "rl", "rr")
    assert STATE_NAMES[3:7] == tuple(f"zu_{c}" for c in sig.CORNERS)
    assert tuple(f"f_{c}" for c in sig.CORNERS) == INPUT_NAMES


def test_measurement_vector_slots_tile_it_once() -> None:
    width = {"Y_CORNER_ACC": 4, "Y_DEFL": 4, "Y_PRESSURE": 4, "Y_UNSPRUNG_ACC": 4}
    slots: list[int] = []
    for name in dir(sig):
        if name.startswith("Y_"):
            start = getattr(sig, name)
            slots += range(start, start + width.get(name, 1))
    assert sorted(slots) == list(range(sig.N_Y))
    diag = [sig.D_ALPHA1, sig.D_ALPHA2, sig.D_BETA, sig.D_MODE]
    assert len(set(diag)) == len(diag)
    assert max(diag) < sig.N_D
