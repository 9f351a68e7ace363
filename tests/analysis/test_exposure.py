"""Operator exposure: seat kinematics against a rotation-matrix rigid body, A(8) and the
action / limit times against hand-computed values, vector sums, the Annex C bands at their
edges, and the weighted seat values against ISO 2631-1's weighting table."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from scipy.spatial.transform import Rotation

from fieldkit.analysis.exposure import (
    COMFORT_FACTORS,
    DEFAULT_SEAT_POSITION_M,
    DEFAULT_SEAT_SOURCE,
    EXPOSURE_ACTION_VALUE_MPS2,
    EXPOSURE_LIMIT_VALUE_MPS2,
    HEALTH_FACTORS,
    comfort_bands,
    comfort_reaction,
    daily_exposure,
    exposure_by_controller,
    hours_to_value,
    partial_exposure,
    run_seat_signal,
    seat_acceleration,
    seat_exposure,
    vector_sum,
)
from fieldkit.analysis.statistics import bootstrap_ci
from fieldkit.core.errors import AnalysisError, ParameterError
from fieldkit.core.run import SEAT_POSITION_KEY, SEAT_POSITION_SOURCE_KEY, Run, RunMeta
from fieldkit.plant.params import get_preset
from fieldkit.sensors.analog import G_MPS2
from tests.analysis.test_comfort import iso_table

SEAT = (1.8, -0.4, 1.1)


# --- kinematics -----------------------------------------------------------------------------
def _motion(t: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """k-th time derivative of heave [m], pitch and roll [rad]: sums of sines, large angles."""
    w = 2 * np.pi * np.array([0.7, 1.9, 2.6])

    def d(amp: tuple[float, float, float], ph: tuple[float, float, float]) -> np.ndarray:
        terms = [
            a * wi**k * np.sin(wi * t + p + k * np.pi / 2)
            for a, wi, p in zip(amp, w, ph, strict=True)
        ]
        return np.asarray(np.sum(terms, axis=0), dtype=np.float64)

    heave = d((0.05, 0.02, 0.01), (0.0, 1.0, 2.0))
    pitch = d((0.12, 0.05, 0.02), (0.3, 0.7, 1.9))
    roll = d((0.10, 0.04, 0.03), (1.1, 2.2, 0.4))
    return heave, pitch, roll


def _rigid_body_seat(t: np.ndarray, seat: tuple[float, float, float]) -> np.ndarray:
    """The second implementation: the seat point's world position ``c + R r`` (scipy's ZYX
    rotation, yaw 0) differentiated twice numerically, its specific force seen in the body
    axes ``R^T (a + g z_hat)``, 1 g off z."""
    dt = 1e-4

    def position(tt: np.ndarray) -> np.ndarray:
        heave, pitch, roll = _motion(tt, 0)
        rot = Rotation.from_euler("ZYX", np.column_stack([0 * tt, pitch, roll]))
        moved = rot.apply(np.asarray(seat)) + np.column_stack([0 * tt, 0 * tt, heave])
        return np.asarray(moved, dtype=np.float64)

    acc_world = (position(t + dt) - 2 * position(t) + position(t - dt)) / dt**2
    _, pitch, roll = _motion(t, 0)
    rot = Rotation.from_euler("ZYX", np.column_stack([0 * t, pitch, roll]))
    f = rot.inv().apply(acc_world + np.array([0.0, 0.0, G_MPS2]))
    f[:, 2] -= G_MPS2
    return np.asarray(f, dtype=np.float64)


def test_seat_kinematics_match_a_rotating_rigid_body() -> None:
    t = np.linspace(0.0, 3.0, 301)
    _heave, pitch, roll = _motion(t, 0)
    _, pitch_rate, roll_rate = _motion(t, 1)
    heave_acc, pitch_acc, roll_acc = _motion(t, 2)
    got = seat_acceleration(
        SEAT,
        heave_acc,
        pitch_acc,
        roll_acc,
        pitch=pitch,
        roll=roll,
        pitch_rate=pitch_rate,
        roll_rate=roll_rate,
    )
    want = _rigid_body_seat(t, SEAT)
    # finite-difference error (dt = 1e-4 s) and round-off: < 1e-4 m/s^2 on values up to ~10
    np.testing.assert_allclose(got, want, atol=2e-4)
    # the test has power: the small-angle form without tilt and rates is far off at 0.15 rad
    linear = seat_acceleration(SEAT, heave_acc, pitch_acc, roll_acc)
    assert np.max(np.abs(linear - want)) > 0.5


def test_small_angle_seat_at_a_corner_follows_eq5_levers() -> None:
    # fieldkit's signs (core/signals.py, Eq. 5): the FL strut top at (a, l/2, 0) moves by
    # z - a*phi + l/2*theta, which plant.params states as the corner levers
    s = get_preset("paper").sprayer
    rng = np.random.default_rng(3)
    zdd, pdd, rdd = rng.normal(size=(3, 500))
    for (x, y), (p_lev, r_lev) in zip(
        [
            (s.front_axle_m, s.track_m / 2),
            (s.front_axle_m, -s.track_m / 2),
            (-s.rear_axle_m, s.track_m / 2),
            (-s.rear_axle_m, -s.track_m / 2),
        ],
        s.corner_lever_m,
        strict=True,
    ):
        acc = seat_acceleration((x, y, 0.0), zdd, pdd, rdd)
        np.testing.assert_allclose(acc[:, 2], zdd + p_lev * pdd + r_lev * rdd, atol=1e-12)
        np.testing.assert_allclose(acc[:, :2], 0.0, atol=1e-12)  # no lever above the CoM
    # above the centre of mass: pitch (nose down) pushes the seat forward, roll (left up) right
    acc = seat_acceleration((0.0, 0.0, 1.0), zdd, pdd, rdd)
    np.testing.assert_allclose(acc[:, 0], pdd, atol=1e-12)
    np.testing.assert_allclose(acc[:, 1], -rdd, atol=1e-12)


def test_static_tilt_puts_gravity_into_the_seat_axes() -> None:
    # nose down by 0.1 rad: a forward accelerometer reads -g sin(0.1) (as when braking);
    # left side up by 0.05 rad: a left one reads +g cos(p) sin(0.05)
    z = np.zeros(4)
    acc = seat_acceleration(
        DEFAULT_SEAT_POSITION_M, z, z, z, pitch=np.full(4, 0.1), roll=np.full(4, 0.05)
    )
    np.testing.assert_allclose(acc[:, 0], -G_MPS2 * math.sin(0.1), rtol=1e-12)
    np.testing.assert_allclose(acc[:, 1], G_MPS2 * math.cos(0.1) * math.sin(0.05), rtol=1e-12)
    np.testing.assert_allclose(
        acc[:, 2], G_MPS2 * (math.cos(0.1) * math.cos(0.05) - 1.0), rtol=1e-12
    )
    level = seat_acceleration(DEFAULT_SEAT_POSITION_M, z, z, z)
    np.testing.assert_array_equal(level, 0.0)


# --- A(8), hours, vector sum, bands -----------------------------------------------------------
def test_a8_and_hours_of_a_constant_exposure() -> None:
    # a_wz = 0.8 m/s^2 (k = 1) for 8 h: A(8) = 0.8; for 4 h: 0.8 sqrt(4/8) = 0.565685
    assert daily_exposure([({"z": 0.8}, 8.0)]).value_mps2 == pytest.approx(0.8, rel=1e-12)
    assert partial_exposure(0.8, 4.0) == pytest.approx(0.5656854249, rel=1e-9)
    # time to the action value: 8 h (0.5 / 0.8)^2 = 8 x 0.390625 = 3.125 h;
    # to the limit value: 8 h (1.15 / 0.8)^2 = 8 x 2.06640625 = 16.53125 h
    assert hours_to_value(0.8, EXPOSURE_ACTION_VALUE_MPS2) == pytest.approx(3.125, rel=1e-12)
    assert hours_to_value(0.8, EXPOSURE_LIMIT_VALUE_MPS2) == pytest.approx(16.53125, rel=1e-12)
    # x axis a_wx = 0.5 m/s^2: k a_w = 1.4 x 0.5 = 0.7 > a_wz = 0.6, so A(8) = 0.7 from x;
    # hours to the action value 8 (0.5 / 0.7)^2 = 4.0816327 h, to the limit 8 (1.15/0.7)^2
    # = 21.591837 h
    d = daily_exposure([({"x": 0.5, "y": 0.1, "z": 0.6}, 8.0)])
    assert d.axis == "x"
    assert d.value_mps2 == pytest.approx(0.7, rel=1e-12)
    assert d.per_axis_mps2["y"] == pytest.approx(0.14, rel=1e-12)
    assert hours_to_value(0.7, 0.5) == pytest.approx(4.0816327, rel=1e-7)
    assert hours_to_value(0.7, 1.15) == pytest.approx(21.591837, rel=1e-7)
    assert d.above_action_value
    assert not d.above_limit_value
    # at the time to a value, A(8) is that value
    assert partial_exposure(0.7, hours_to_value(0.7, 1.15)) == pytest.approx(1.15, rel=1e-12)
    assert hours_to_value(0.0, 0.5) == math.inf


def test_a8_of_a_two_period_exposure() -> None:
    # 0.8 m/s^2 (z) for 4 h and 0.3 m/s^2 for 2 h:
    # A(8) = sqrt((0.8^2 x 4 + 0.3^2 x 2) / 8) = sqrt((2.56 + 0.18) / 8) = sqrt(0.3425)
    #      = 0.58523500
    d = daily_exposure([({"z": 0.8}, 4.0), ({"z": 0.3}, 2.0)])
    assert d.value_mps2 == pytest.approx(0.58523500, rel=1e-8)
    assert (d.axis, d.duration_h) == ("z", 6.0)
    # two axes, 6 h of {x 0.5, z 0.6} and 2 h of {x 0.2, z 0.9}:
    # A_x = sqrt(((1.4 x 0.5)^2 x 6 + (1.4 x 0.2)^2 x 2) / 8) = sqrt((2.94 + 0.1568) / 8)
    #     = sqrt(0.3871) = 0.62217361
    # A_z = sqrt((0.36 x 6 + 0.81 x 2) / 8) = sqrt(3.78 / 8) = sqrt(0.4725) = 0.68738635
    d = daily_exposure([({"x": 0.5, "z": 0.6}, 6.0), ({"x": 0.2, "z": 0.9}, 2.0)])
    assert d.per_axis_mps2["x"] == pytest.approx(0.62217361, rel=1e-8)
    assert d.per_axis_mps2["z"] == pytest.approx(0.68738635, rel=1e-8)
    assert d.axis == "z"
    assert d.value_mps2 == pytest.approx(0.68738635, rel=1e-8)
    # a period split in two gives the same A(8) as the whole
    whole = daily_exposure([({"z": 0.8}, 6.0)]).value_mps2
    split = daily_exposure([({"z": 0.8}, 2.0), ({"z": 0.8}, 4.0)]).value_mps2
    assert split == pytest.approx(whole, rel=1e-12)


def test_vector_sums() -> None:
    # a_w = (0.3, 0.4, 1.2): comfort sqrt(0.09 + 0.16 + 1.44) = sqrt(1.69) = 1.3;
    # health sqrt(0.42^2 + 0.56^2 + 1.2^2) = sqrt(0.1764 + 0.3136 + 1.44) = sqrt(1.93)
    aw = {"x": 0.3, "y": 0.4, "z": 1.2}
    assert vector_sum(aw, COMFORT_FACTORS) == pytest.approx(1.3, rel=1e-12)
    assert vector_sum(aw, HEALTH_FACTORS) == pytest.approx(math.sqrt(1.93), rel=1e-12)


@pytest.mark.parametrize(
    ("a_v", "reaction"),
    [
        (0.0, "not uncomfortable"),
        (0.3149, "not uncomfortable"),
        (0.315, "a little uncomfortable"),
        (0.4999, "a little uncomfortable"),
        (0.5, "a little uncomfortable / fairly uncomfortable"),
        (0.63, "a little uncomfortable / fairly uncomfortable"),
        (0.6301, "fairly uncomfortable"),
        (0.8, "fairly uncomfortable / uncomfortable"),
        (1.0, "fairly uncomfortable / uncomfortable"),
        (1.0001, "uncomfortable"),
        (1.25, "uncomfortable / very uncomfortable"),
        (1.6, "uncomfortable / very uncomfortable"),
        (1.6001, "very uncomfortable"),
        (2.0, "very uncomfortable"),
        (2.0001, "very uncomfortable / extremely uncomfortable"),
        (2.5, "very uncomfortable / extremely uncomfortable"),
        (2.5001, "extremely uncomfortable"),
        (10.0, "extremely uncomfortable"),
    ],
)
def test_annex_c_bands_at_their_edges(a_v: float, reaction: str) -> None:
    # ISO 2631-1 Annex C.2.3: < 0.315 not; 0.315-0.63 a little; 0.5-1 fairly; 0.8-1.6
    # uncomfortable; 1.25-2.5 very; > 2 extremely uncomfortable (ranges inclusive)
    assert comfort_reaction(a_v) == reaction


def test_bad_values_are_one_line_errors() -> None:
    with pytest.raises(AnalysisError, match="a_v must be finite"):
        comfort_bands(math.nan)
    with pytest.raises(ParameterError, match="exposure duration must be a finite duration"):
        partial_exposure(0.5, 0.0)
    with pytest.raises(ParameterError, match="unknown axis 'w'"):
        daily_exposure([({"w": 0.5}, 8.0)])
    with pytest.raises(ParameterError, match="at least one"):
        daily_exposure([])


# --- one run and per controller -------------------------------------------------------------
FS = 200.0


def _run(
    controller: str = "passive",
    index: int = 0,
    *,
    body_amp: float = 1.0,
    f_body_hz: float = 4.0,
    pitch_amp: float = 0.0,
    f_pitch_hz: float = 1.0,
    extra: dict[str, object] | None = None,
    seat_z: np.ndarray | None = None,
) -> Run:
    t = np.arange(round(60 * FS)) / FS
    cols = {
        "t": t,
        "body_acc": body_amp * np.sin(2 * np.pi * f_body_hz * t),
        "pitch_acc": pitch_amp * np.sin(2 * np.pi * f_pitch_hz * t),
        "roll_acc": np.zeros_like(t),
    }
    if seat_z is not None:
        cols["seat_acc_z"] = seat_z
    meta = RunMeta(f"x/{controller}/{index:02d}", "x", controller, index, 4.2, 0, extra=extra or {})
    return Run(meta, pd.DataFrame(cols))


def test_weighted_seat_values_follow_the_iso_weighting_table() -> None:
    # seat 1 m above the CoM: x = pitch_acc (1 Hz, 0.5 rad/s^2), z = body_acc (4 Hz, 1 m/s^2);
    # ISO 2631-1 Table 3: Wd(1 Hz) = 1.011, Wk(4 Hz) = 1.054 (x 1000 in the table's csv)
    run = _run(pitch_amp=0.5, extra={SEAT_POSITION_KEY: [0.0, 0.0, 1.0]})
    e = seat_exposure(run, method="fft", window_s=(10.0, 50.0))
    wd, wk = iso_table("Wd")[1.0] / 1000, iso_table("Wk")[4.0] / 1000
    assert e.a_w_mps2["x"] == pytest.approx(wd * 0.5 / math.sqrt(2), rel=6e-3)
    assert e.a_w_mps2["z"] == pytest.approx(wk * 1.0 / math.sqrt(2), rel=6e-3)
    assert e.a_w_mps2["y"] == 0.0
    # A(8) for 8 h: the highest of 1.4 a_wx = 0.500 and a_wz = 0.745 -> z
    assert e.daily.axis == "z"
    assert e.daily.value_mps2 == pytest.approx(e.a_w_mps2["z"], rel=1e-12)
    assert e.hours_to_action_value == pytest.approx(8 * (0.5 / e.a_w_mps2["z"]) ** 2, rel=1e-12)
    assert e.position_source == "the run's metadata"
    assert e.duration_s == pytest.approx(40.0)


def test_seat_position_from_metadata_default_and_recorded_axes() -> None:
    given = _run(extra={SEAT_POSITION_KEY: "[1.0, 0.5, 0.8]", SEAT_POSITION_SOURCE_KEY: "m.toml"})
    sig = run_seat_signal(given)
    assert (sig.position_m, sig.position_source) == ((1.0, 0.5, 0.8), "m.toml")
    sig = run_seat_signal(_run())
    assert (sig.position_m, sig.position_source) == (DEFAULT_SEAT_POSITION_M, DEFAULT_SEAT_SOURCE)
    seat_z = np.full(round(60 * FS), 9.8) + 0.1 * np.sin(np.arange(round(60 * FS)))
    sig = run_seat_signal(_run(seat_z=seat_z))
    assert sig.sources == {"x": "estimated", "y": "estimated", "z": "recorded"}
    np.testing.assert_array_equal(sig.acc_mps2[:, 2], seat_z)
    assert "seat_acc_z" in sig.inputs


def test_a_bad_seat_position_in_the_metadata_names_the_run_and_key() -> None:
    for bad, what in (
        ([1.0, 2.0], "must list 3 numbers"),
        ("[1, 2, nan]", "must be \\[x, y, z\\] in metres"),
        ([1800.0, 0.0, 900.0], "more than 20 m"),
    ):
        with pytest.raises(AnalysisError, match=f"run 'x/passive/00'.*seat_position_m.*{what}"):
            run_seat_signal(_run(extra={SEAT_POSITION_KEY: bad}))


def test_per_controller_means_and_ci() -> None:
    runs = [
        _run("passive", i, body_amp=1.0 + 0.05 * i, extra={SEAT_POSITION_KEY: [0, 0, 0]})
        for i in range(4)
    ] + [
        _run("afsa-bp-ts", i, body_amp=0.5 + 0.02 * i, extra={SEAT_POSITION_KEY: [0, 0, 0]})
        for i in range(3)
    ]
    res = exposure_by_controller(
        runs, controllers=["passive", "afsa-bp-ts"], working_day_h=6.0, n_resamples=999
    )
    assert list(res.controllers["controller"]) == ["passive", "afsa-bp-ts"]
    row = res.controllers.iloc[0]
    mine = res.runs[res.runs["controller"] == "passive"]
    assert row["n_runs"] == 4
    assert row["a8"] == pytest.approx(mine["a8"].mean(), rel=1e-12)
    ci = bootstrap_ci(mine["a8"].to_numpy(), n_resamples=999, seed=0)
    assert (row["a8_ci_low"], row["a8_ci_high"]) == (ci.low, ci.high)
    # A(8) for 6 h is sqrt(6/8) of the 8 h value; the hours to a value do not depend on T
    assert row["a8"] == pytest.approx(math.sqrt(6 / 8) * mine["k_a_w_z"].mean(), rel=1e-12)
    assert row["hours_to_elv"] == pytest.approx(
        8 * (EXPOSURE_LIMIT_VALUE_MPS2 / mine["k_a_w_z"].mean()) ** 2, rel=1e-12
    )
    assert row["dominant_axis"] == "z"
    assert row["comfort_reaction"] == comfort_reaction(row["a_v_comfort"])
    assert set(res.runs["seat_signal"]) == {"rigid-body estimate"}
