"""Tests of the limits study (fieldkit.studies.limits): the sampled inertial loop against
its closed form, a linearised second reading and the nonlinear plant."""

from __future__ import annotations

import numpy as np
import pytest

from fieldkit.core.errors import ParameterError
from fieldkit.studies import limits


def _one_mode_recursion(k_ratio: float, n: int = 4000) -> np.ndarray:
    """u_k = -(K/J) (F + u_{k-1}) with F = 1 N and J = 1 kg, written out tick by tick."""
    u = np.zeros(n)
    prev = 0.0
    for k in range(n):
        prev = -k_ratio * (1.0 + prev)
        u[k] = prev
    return u


@pytest.mark.parametrize("k_ratio", [0.2, 0.5, 0.9, 0.995])
def test_closed_form_matches_the_recursion_when_stable(k_ratio: float) -> None:
    b = limits.acc_feedback_bound(k_ratio)
    u = _one_mode_recursion(k_ratio)
    assert b.stable
    assert b.pole == -k_ratio
    # the held acceleration (F + u) / J settles at the closed form's attenuation
    assert 1.0 + u[-1] == pytest.approx(b.attenuation, rel=1e-6)
    # and at most halves it (the bound the module docstring states)
    assert b.attenuation > 0.5


@pytest.mark.parametrize("k_ratio", [1.05, 1.5, 3.0])
def test_closed_form_matches_the_recursion_when_unstable(k_ratio: float) -> None:
    assert not limits.acc_feedback_bound(k_ratio).stable
    u = _one_mode_recursion(k_ratio, 120)
    assert abs(u[-1]) > 10.0 * abs(u[10])  # grows
    assert np.all(np.sign(u[60:-1]) != np.sign(u[61:]))  # alternating tick by tick


def test_bad_ratio_is_refused() -> None:
    with pytest.raises(ParameterError, match="K/J"):
        limits.acc_feedback_bound(float("nan"))
    with pytest.raises(ParameterError, match="channel"):
        limits.acc_feedback_probe("yaw", 0.5)
    with pytest.raises(ParameterError, match="training seeds"):
        limits.channel_scan(seeds=(0,))


def test_linearised_radius_is_below_one_under_the_bound_and_above_it_past() -> None:
    # well below the boundary the linearised loop is stable, far above it is not
    for channel in limits.CHANNELS:
        assert limits.sampled_loop_radius(channel, 0.5) < 1.0
        assert limits.sampled_loop_radius(channel, 3.0) > 1.0


@pytest.mark.parametrize("channel", ["pitch", "roll"])
def test_plant_boundary_agrees_with_the_linearised_reading(channel: str) -> None:
    lo_l, hi_l = limits.acc_feedback_boundary(channel, method="linear", steps=6)
    lo_p, hi_p = limits.acc_feedback_boundary(channel, method="plant", steps=6)
    # two independent readings (eigenvalues of the held linear model, sign alternation of
    # the nonlinear plant's command): measured 1.11-1.15 linearised against 1.04-1.07 on the
    # plant (8 bisection steps); the linearised damper, taken at the road's strut rate, is
    # stiffer than the quadratic law at the small rates of the probe's onset
    gap = 0.5 * (lo_l + hi_l) - 0.5 * (lo_p + hi_p)
    assert 0.0 <= gap < 0.12
    # the strut and wheels take up part of each tick's command: above the one-mode 1,
    # but not by much
    assert 1.0 < lo_p < 1.5


def test_probe_tells_stable_from_unstable() -> None:
    ok = limits.acc_feedback_probe("roll", 0.5)
    bad = limits.acc_feedback_probe("roll", 2.0)
    assert ok.stable
    assert ok.tick_autocorr > 0.9
    assert not bad.stable
    assert bad.tick_autocorr < -0.5
    assert ok.acc_rms_ratio < 1.0 < bad.acc_rms_ratio


def test_universe_leverage_has_every_shipped_controller() -> None:
    tab = limits.universe_leverage("ideal", seeds=(1000,), duration_s=5.0)
    assert list(tab["controller"]) == ["passive", "ts-fixed", "vu-ts", "bp-ts", "afsa-bp-ts"]
    fuzzy = tab.iloc[1:]
    assert np.all(fuzzy["J"] < tab["J"].iloc[0])  # every fuzzy controller beats passive
    assert np.all(np.isfinite(fuzzy[["body_pct", "pitch_pct", "roll_pct"]].to_numpy()))


def test_channel_scan_is_sorted_and_complete() -> None:
    tab = limits.channel_scan("ideal", "roll", k_ratios=(0.3,), skyhook=(1e5, 1e6), duration_s=5.0)
    assert len(tab) == 2
    assert tab["roll_pct"].is_monotonic_decreasing


def test_valve_sensitivity_more_flow_helps_and_the_baseline_is_the_shipped_valve() -> None:
    tab = limits.valve_sensitivity(
        ("lqr",), flow_factors=(1.0, 2.0), lag_factors=(1.0,), seeds=(1000,), duration_s=5.0
    )
    base = tab[tab["flow_factor"] == 1.0].iloc[0]
    more = tab[tab["flow_factor"] == 2.0].iloc[0]
    # the unchanged valve is the shipped one: its row equals a direct run on the plain plant
    from fieldkit.control.registry import get_controller
    from fieldkit.plant.params import get_preset
    from fieldkit.plant.road.profile import make_wheel_inputs
    from fieldkit.sim.engine import simulate

    plant = get_preset("paper")
    road = make_wheel_inputs("class-d", 20.0 / 3.6, 5.0, seed=1000, convention="paper")
    p0 = simulate(plant, road, None, actuator="valve").rms("body_acc")
    lqr = get_controller("lqr", actuator="valve", plant=plant)
    r = simulate(plant, road, lqr, actuator="valve")
    assert base["body_pct"] == pytest.approx(100.0 * (1.0 - r.rms("body_acc") / p0), rel=1e-12)
    assert more["body_pct"] > base["body_pct"]  # the rated flow binds
