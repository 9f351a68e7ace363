"""Tests of the controller registry, the model files and the fuzzy controller kernel."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from fieldkit.control import model_io
from fieldkit.control.base import Passive
from fieldkit.control.fnn import ALPHA_MAX, ALPHA_MIN, forward
from fieldkit.control.fuzzy import ClassicAlpha, ts_infer_reference
from fieldkit.control.fuzzy_controller import FuzzyController
from fieldkit.control.fuzzy_kernel import force_split, fuzzy_step
from fieldkit.control.observer_kernel import OBS_BODY_RATE, OBS_DEFL_RATE, OBS_X, observer_step
from fieldkit.control.registry import NAMES, default_path, get_controller
from fieldkit.core.errors import ControllerError, ParameterError
from fieldkit.core.signals import N_D, N_Y, Y_BODY_ACC, Y_PITCH_ACC, Y_ROLL_ACC

SHIPPED = default_path("afsa-bp-ts", "ideal")


def _model() -> FuzzyController:
    return model_io.load(SHIPPED)


def _python_step(c: FuzzyController, s: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Second implementation of one body-level tick: all-rule T-S, numpy FNN, numpy split."""
    observer_step.py_func(c.observer, s, 0, y)
    gen = []
    accs = (y[Y_BODY_ACC], y[Y_PITCH_ACC], y[Y_ROLL_ACC])
    for ch, sc in enumerate(c.scales):
        x1 = float(np.clip(5.0 * accs[ch] / sc.acc, -5, 5))
        x2 = float(np.clip(5.0 * s[OBS_BODY_RATE + ch] / sc.vel, -5, 5))
        if c.universe == "fnn":
            assert c.fnn_theta is not None
            a1, a2 = np.clip(forward(c.fnn_theta, np.array([[x1, x2]]))[0], ALPHA_MIN, ALPHA_MAX)
        elif c.universe == "classic":
            a1, a2 = c.alpha(np.array([x1]), np.array([x2]))[0]
        else:
            a1 = a2 = 1.0
        y_n = ts_infer_reference(x1, x2, a1, a2, np.sqrt(a1 * a2), c.rules.consequents())
        gen.append(sc.force * y_n / 5.0)
    u = force_split(*c.geometry) @ np.array(gen)
    if c.state_gain is not None:  # the full-state consequent, -K x_hat
        n = c.state_gain.shape[1]
        u = u - c.state_gain @ s[OBS_X : OBS_X + n]
    u = u + c.gamma * c.c_eq_nspm * s[OBS_DEFL_RATE : OBS_DEFL_RATE + 4]
    u = np.clip(u, -c.f_max_n, c.f_max_n)  # the controller's own force limit
    s[23 - 4 : 23] = u  # OBS_U: the force the observer will see next tick
    return np.asarray(u)


@pytest.mark.parametrize("actuator", ["ideal", "valve"])
@pytest.mark.parametrize("universe", ["fixed", "classic", "fnn"])
def test_kernel_matches_python_second_implementation(universe: str, actuator: str) -> None:
    # ideal: the full-state structure (state gain), valve: the paper's two-input form
    c = model_io.load(default_path("afsa-bp-ts", actuator))
    assert c.structure == {"ideal": "full-state", "valve": "two-input"}[actuator]
    c = c.with_(universe=universe, alpha=ClassicAlpha(0.4, 0.1, 0.6, 0.2))
    p = c.pack()
    rng = np.random.default_rng(0)
    s_k, s_p = c.initial_state(), c.initial_state()
    for _ in range(50):
        y = rng.normal(0.0, 1.0, N_Y)
        u_k, d = np.zeros(4), np.zeros(N_D)
        fuzzy_step(p, s_k, y, 1e-3, u_k, d)
        u_p = _python_step(c, s_p, y)
        np.testing.assert_allclose(u_k, u_p, rtol=1e-9, atol=1e-6)


def test_force_split_reproduces_the_body_forces() -> None:
    s = force_split(2.3, 2.1, 1.9)
    b = np.array([[1, 1, 1, 1], [-2.3, -2.3, 2.1, 2.1], [0.95, -0.95, 0.95, -0.95]])
    np.testing.assert_allclose(b @ s, np.eye(3), atol=1e-12)


def test_json_round_trip_gives_identical_kernel_output(tmp_path: Path) -> None:
    c = _model()
    path = model_io.save(c, tmp_path / "m.json", {"seed": 3})
    c2, prov = model_io.load_with_provenance(path)
    np.testing.assert_array_equal(c.pack(), c2.pack())
    assert prov["seed"] == 3
    assert "fieldkit_version" in prov
    y = np.random.default_rng(1).normal(size=N_Y)
    outs = []
    for ctrl in (c, c2):
        u, d = np.zeros(4), np.zeros(N_D)
        fuzzy_step(ctrl.pack(), ctrl.initial_state(), y, 1e-3, u, d)
        outs.append(u)
    np.testing.assert_array_equal(outs[0], outs[1])


def test_shipped_model_carries_provenance() -> None:
    _, prov = model_io.load_with_provenance(SHIPPED)
    assert prov["method"] == "afsa-bp"
    assert 0.0 < prov["final_error_rate"] < 100.0
    assert "error rate" in prov["error_rate_definition"]
    assert all(s >= 1000 for s in prov["tuning"]["seeds"])


def test_registry_names_and_errors(tmp_path: Path) -> None:
    assert isinstance(get_controller("passive"), Passive)
    assert get_controller("afsa-bp-ts", actuator="ideal").universe == "fnn"  # type: ignore[attr-defined]
    assert get_controller(str(SHIPPED)).name == "afsa-bp-ts"
    with pytest.raises(ParameterError, match=r"valid names are: .*afsa-bp-ts.*lqr.*skyhook"):
        get_controller("pid")
    with pytest.raises(ParameterError, match="unknown actuator 'magic'"):
        get_controller("vu-ts", actuator="magic")
    with pytest.raises(ControllerError, match="does not exist"):
        get_controller(str(tmp_path / "none.json"))
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"format": "other"}))
    with pytest.raises(ControllerError, match="not a fieldkit controller file"):
        model_io.load(bad)
    assert "ts-fixed" in NAMES


def test_two_input_variant_by_name() -> None:
    # ideal: its own file (the default is full-state); valve: the default, renamed
    ideal = get_controller("afsa-bp-ts-2in", actuator="ideal")
    assert isinstance(ideal, FuzzyController)
    assert ideal.structure == "two-input"
    assert ideal.name == "afsa-bp-ts-2in"
    valve = get_controller("afsa-bp-ts-2in", actuator="valve")
    default = get_controller("afsa-bp-ts", actuator="valve")
    assert isinstance(valve, FuzzyController)
    assert valve.name == "afsa-bp-ts-2in"
    np.testing.assert_array_equal(valve.pack(), default.pack())


def test_state_gain_shape_is_checked() -> None:
    c = _model()
    with pytest.raises(ParameterError, match=r"state_gain must be a finite \(4, 18\) array"):
        c.with_(state_gain=np.zeros((4, 3)))


def test_save_is_atomic_and_leaves_no_temporary(tmp_path: Path) -> None:
    c = _model()
    path = model_io.save(c, tmp_path / "m.json")
    before = path.read_bytes()
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(ControllerError, match="cannot write controller file"):
        model_io.save(c, blocker / "m.json")  # parent is a file
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file", "m.json"]


def test_file_version_follows_the_state_gain(tmp_path: Path) -> None:
    # a file with the full-state term is version 2, so a version-1 reader refuses it rather
    # than running the controller without that term; the two-input form stays version 1
    full = model_io.load(default_path("afsa-bp-ts", "ideal"))
    two = model_io.load(default_path("afsa-bp-ts", "valve"))
    assert model_io.controller_to_dict(full)["format_version"] == 2
    assert model_io.controller_to_dict(two)["format_version"] == 1
    for path, ctrl in ((default_path("afsa-bp-ts", "ideal"), full),
                       (default_path("afsa-bp-ts", "valve"), two)):  # fmt: skip
        shipped = json.loads(path.read_text())["format_version"]
        assert shipped == model_io.controller_to_dict(ctrl)["format_version"]
    doc = model_io.controller_to_dict(full)
    doc["format_version"] = 3
    with pytest.raises(ControllerError, match="version 3 is not supported"):
        model_io.controller_from_dict(doc, "x.json")
