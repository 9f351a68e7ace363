"""Tests of the FNN training algorithms (AFSA, PSO, BP, hybrids) and the error rate."""

from __future__ import annotations

import numpy as np
import pytest

from fieldkit.control import fnn
from fieldkit.control.fuzzy import ClassicAlpha
from fieldkit.control.fuzzy_controller import ChannelScales
from fieldkit.control.training import (
    METHODS,
    AfsaHyper,
    BpHyper,
    PsoHyper,
    TrainHyper,
    TrainingData,
    afsa_minimise,
    error_rate,
    pso_minimise,
    train,
)
from fieldkit.core.errors import ParameterError, TrainingError
from fieldkit.core.signals import BODY_SIGNALS
from fieldkit.sim.tuning.fuzzy import TuningSetup


def _sphere(x: np.ndarray) -> float:
    return float(np.sum((x - 0.3) ** 2))


def _rastrigin(x: np.ndarray) -> float:
    return float(10 * len(x) + np.sum(x**2 - 10 * np.cos(2 * np.pi * x)))


def test_afsa_finds_sphere_minimum() -> None:
    """Sphere in 4-D on [-2, 2]^4, minimum 0 at 0.3. AFSA samples prey points within the
    visual range (5 % of the range = 0.2 here), which bounds its precision to a fraction of
    that: cost < 1e-2 is a distance < 0.1 from the minimum."""
    lo, hi = np.full(4, -2.0), np.full(4, 2.0)
    hyper = AfsaHyper(population=15, iterations=50, visual=0.05, step=0.03)
    res = afsa_minimise(_sphere, lo, hi, hyper, np.random.default_rng(1))
    assert res.f_best < 1e-2
    assert np.all(np.diff(res.history_f) <= 0.0)  # bulletin board never worsens


def test_afsa_escapes_rastrigin_local_minima() -> None:
    """2-D Rastrigin on [-5.12, 5.12]^2: local minima every 1 (cost >= 1 away from the
    origin's basin); reaching < 1 means the global basin was found."""
    lo, hi = np.full(2, -5.12), np.full(2, 5.12)
    res = afsa_minimise(
        _rastrigin,
        lo,
        hi,
        AfsaHyper(population=20, iterations=40, step=0.03),
        np.random.default_rng(3),
    )
    assert res.f_best < 1.0
    assert np.linalg.norm(res.x_best) < 0.5


def test_pso_finds_sphere_and_rastrigin_minimum() -> None:
    lo, hi = np.full(4, -2.0), np.full(4, 2.0)
    res = pso_minimise(
        _sphere, lo, hi, PsoHyper(particles=20, iterations=100), np.random.default_rng(2)
    )
    assert res.f_best < 1e-6  # PSO's steps shrink with the swarm: converges tightly
    lo2, hi2 = np.full(2, -5.12), np.full(2, 5.12)
    res2 = pso_minimise(
        _rastrigin, lo2, hi2, PsoHyper(particles=30, iterations=100), np.random.default_rng(4)
    )
    assert res2.f_best < 1.0


def test_optimisers_are_seeded() -> None:
    lo, hi = np.full(3, -1.0), np.full(3, 1.0)
    a = afsa_minimise(
        _sphere, lo, hi, AfsaHyper(population=5, iterations=5), np.random.default_rng(9)
    )
    b = afsa_minimise(
        _sphere, lo, hi, AfsaHyper(population=5, iterations=5), np.random.default_rng(9)
    )
    np.testing.assert_array_equal(a.history_x, b.history_x)


def test_error_rate_closed_form() -> None:
    """e = (1 + k) e' gives exactly 100 |k| %."""
    t = np.random.default_rng(0).uniform(0.1, 1.0, (50, 2))
    assert error_rate(1.05 * t, t) == pytest.approx(5.0)
    assert error_rate(t, t) == 0.0
    with pytest.raises(TrainingError, match="shape"):
        error_rate(t[:3], t)


def _data() -> TrainingData:
    rng = np.random.default_rng(5)
    x = np.clip(rng.normal(0.0, 1.5, (600, 2)), -5, 5)
    t = ClassicAlpha(0.5, 0.2, 0.7, 0.2)(x[:, 0], x[:, 1])
    return TrainingData.from_samples(x, t, description={"source": "test"})


SMALL = TrainHyper(
    afsa=AfsaHyper(population=8, iterations=5),
    pso=PsoHyper(particles=8, iterations=5),
    bp=BpHyper(iterations=60),
    batch=100,
)


@pytest.mark.parametrize("method", METHODS)
def test_train_is_reproducible_and_reports_history(method: str) -> None:
    data = _data()
    a = train(method, 3, data, SMALL)
    b = train(method, 3, data, SMALL)
    np.testing.assert_array_equal(a.theta, b.theta)
    n_expected = {"bp": 60, "afsa": 5, "pso-bp": 65, "afsa-bp": 65}[method]
    assert len(a.error_rate_pct) == n_expected == len(a.to_pandas())
    assert a.final_error_rate == pytest.approx(
        error_rate(fnn.forward(a.theta, data.x_test), data.t_test)
    )
    assert a.data_description["source"] == "test"


def test_bp_lowers_the_error() -> None:
    res = train("bp", 0, _data(), TrainHyper(bp=BpHyper(iterations=300)))
    assert res.error_rate_pct[-1] < 0.5 * res.error_rate_pct[0]


def test_bp_divergence_is_reported() -> None:
    with pytest.raises(TrainingError, match="lower learning_rate"):
        train(
            "bp",
            0,
            _data(),
            TrainHyper(bp=BpHyper(iterations=200, learning_rate=1e6, momentum=0.0)),
        )


def test_bad_inputs_are_rejected() -> None:
    with pytest.raises(ParameterError, match="valid names are: afsa, afsa-bp, bp, pso-bp"):
        train("sgd", 0, _data())
    with pytest.raises(TrainingError, match="never be tuned on"):
        TuningSetup(seeds=(0,))
    with pytest.raises(TrainingError, match="shape"):
        TrainingData(np.zeros((3, 3)), np.zeros((3, 2)), np.zeros((1, 2)), np.zeros((1, 2)))


def test_weight_box_follows_the_targets() -> None:
    from fieldkit.control import fnn
    from fieldkit.control.training.hybrid import TrainHyper

    t = np.array([[0.1, 0.2], [0.3, 0.25]])
    assert TrainHyper().weight_box(t) == (0.0, pytest.approx(0.6))
    assert TrainHyper(w_box="fixed", w_low=0.1, w_high=1.5).weight_box(t) == (0.1, 1.5)
    assert TrainHyper().weight_box(np.full((2, 2), 5.0))[1] == fnn.ALPHA_MAX  # capped
    # model files written before the option searched the fixed box
    assert TrainHyper.from_dict({}).w_box == "fixed"
    assert TrainHyper.from_dict(TrainHyper().to_dict()).w_box == "data"
    with pytest.raises(ParameterError, match="w_box"):
        TrainHyper(w_box="auto")


def test_full_state_start_is_the_lqr_peer() -> None:
    """The full-state structure runs the LQR peer's law plus the fuzzy channels: with silent
    channels it is the peer to round-off, and the idle start of the tuning within 1e-4."""
    from fieldkit.control.gains import force_limit, tuned_lqr
    from fieldkit.plant.params import get_preset
    from fieldkit.plant.road.profile import make_wheel_inputs
    from fieldkit.sim.engine import simulate
    from fieldkit.sim.tuning import fuzzy as tuning

    plant = get_preset("paper")
    setup = TuningSetup(actuator="ideal", structure="full-state")
    obs, gain = tuning.structure_base(plant, setup)
    assert gain is not None
    assert gain.shape == (4, 18)
    z = tuning.start_vector("ideal", "full-state", plant)
    fuzzy = tuning.controller_from_vector(
        plant, obs, z, f_max_n=force_limit(plant, "ideal"), state_gain=gain
    )
    assert fuzzy.structure == "full-state"
    assert fuzzy.gamma == 0.0
    silent = fuzzy.with_(scales=tuple(ChannelScales(s.acc, s.vel, 1e-12) for s in fuzzy.scales))
    road = make_wheel_inputs("class-d", 20 / 3.6, 8.0, seed=1000, convention="paper")
    b = simulate(plant, road, tuned_lqr(plant, "ideal"), actuator="ideal")
    for ctrl, rtol in ((silent, 1e-12), (fuzzy, 1e-4)):
        a = simulate(plant, road, ctrl, actuator="ideal")
        for sig in BODY_SIGNALS:
            np.testing.assert_allclose(a.rms(sig), b.rms(sig), rtol=rtol)
    assert b.rms("body_acc") > 0.0


def test_unknown_structure_is_rejected() -> None:
    with pytest.raises(TrainingError, match="unknown fuzzy structure 'three-input'"):
        TuningSetup(structure="three-input")
