"""What bounds the paper's fuzzy controller on this plant (``fieldkit study limits``).

Four measurements, on training roads only: the stability bound of the sampled inertial
loop (:func:`acc_feedback_bound`, :func:`sampled_loop_radius`, :func:`acc_feedback_probe`),
one channel's best gains with the quadratic damper's residual left (:func:`channel_scan`),
the leverage of the variable universe (:func:`universe_leverage`) and, under the valve,
which valve limit binds (:func:`valve_sensitivity`). The derivations and what they show:
``docs/studies.md`` ("What bounds the fuzzy controller")."""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from fieldkit.core.errors import ParameterError
from fieldkit.core.signals import BODY_SIGNALS
from fieldkit.plant.params import PlantParams
from fieldkit.sim.tuning.fuzzy import body_rms_rows

if TYPE_CHECKING:
    from fieldkit.control.base import Controller
    from fieldkit.plant.road.inputs import WheelInputs
    from fieldkit.sim.result import SimulationResult

CHANNELS: tuple[str, ...] = ("heave", "pitch", "roll")
"""Body channels of the fuzzy controller, in kernel order."""


@dataclass(frozen=True)
class AccFeedbackBound:
    """Closed form of the sampled inertial loop ``u_k = -(K/J) (F + u_{k-1})``.

    Attributes
    ----------
    k_ratio
        ``K/J``, the inertial gain over the mode's inertia (dimensionless).
    pole
        Pole of the recursion, ``-K/J``.
    stable
        ``|pole| < 1``.
    attenuation
        Held acceleration over the passive one for a constant ``F``, ``1 / (1 + K/J)``
        (meaningful only when stable).
    """

    k_ratio: float
    pole: float
    stable: bool
    attenuation: float


def acc_feedback_bound(k_ratio: float) -> AccFeedbackBound:
    """The closed form of the sampled inertial loop ``u_k = -(K/J) (F + u_{k-1})`` for
    ``K/J = k_ratio`` (>= 0): pole ``-K/J``, attenuation ``1 / (1 + K/J)``."""
    if not (np.isfinite(k_ratio) and k_ratio >= 0.0):
        raise ParameterError(f"k_ratio = {k_ratio!r}: K/J must be finite and >= 0")
    return AccFeedbackBound(
        k_ratio=float(k_ratio),
        pole=-float(k_ratio),
        stable=bool(k_ratio < 1.0),
        attenuation=1.0 / (1.0 + float(k_ratio)),
    )


def _bisect(
    stable: Callable[[float], bool], lo: float, hi: float, steps: int
) -> tuple[float, float]:
    """Narrow ``[lo, hi]`` (``stable(lo)`` true, ``stable(hi)`` false) to the boundary."""
    if not stable(lo) or stable(hi):
        raise ParameterError(f"no stability boundary of K/J between {lo} and {hi}")
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        if stable(mid):
            lo = mid
        else:
            hi = mid
    return lo, hi


def sampled_loop_radius(channel: str, k_ratio: float, *, rate_hz: float = 1000.0) -> float:
    """Spectral radius of the linearised plant under the sampled inertial loop of one channel.

    The second, independent reading of point 1: the plant linearised about equilibrium
    (:func:`fieldkit.plant.linear.linearise`, the strut's equivalent damping), held over a
    tick (``to_discrete``), the channel's generalised force ``g_k = -K a_k`` split onto the
    corners (:func:`fieldkit.control.fuzzy_kernel.force_split`) and ``a_k`` read before the
    new command: ``a_k = C x_k + D s g_{k-1}``. The state ``[x_k, g_{k-1}]`` evolves by a
    15 x 15 matrix whose spectral radius is returned (< 1: stable). Unlike the one-mode
    closed form it holds the strut damping and the wheels, which take up part of each
    tick's command.
    """
    from fieldkit.control.fuzzy_kernel import force_split
    from fieldkit.plant.linear import linearise
    from fieldkit.plant.params import get_preset

    idx = _channel_index(channel)
    plant = get_preset("paper")
    sp = plant.sprayer
    lin = linearise(plant)
    dm = lin.to_discrete(1.0 / rate_hz)
    split = force_split(sp.front_axle_m, sp.rear_axle_m, sp.track_m)[:, idx]
    k = k_ratio * _inertia(plant, channel)
    c = lin.C_acc[idx]
    d = float(lin.D_acc[idx] @ split)
    n = dm.Ad.shape[0]
    m = np.zeros((n + 1, n + 1))
    bs = dm.Bd @ split
    m[:n, :n] = dm.Ad - k * np.outer(bs, c)
    m[:n, n] = -k * d * bs
    m[n, :n] = -k * c
    m[n, n] = -k * d
    return float(np.max(np.abs(np.linalg.eigvals(m))))


def acc_feedback_boundary(
    channel: str, *, method: str = "plant", rate_hz: float = 1000.0, steps: int = 7
) -> tuple[float, float]:
    """Interval of ``K/J`` holding the stability boundary of the sampled inertial loop.

    ``method="plant"`` bisects :func:`acc_feedback_probe` (the nonlinear plant);
    ``method="linear"`` bisects :func:`sampled_loop_radius`. The one-mode closed form
    (:func:`acc_feedback_bound`) puts it at exactly 1.
    """
    if method == "plant":
        return _bisect(
            lambda kr: acc_feedback_probe(channel, kr, rate_hz=rate_hz).stable, 0.5, 3.0, steps
        )
    if method == "linear":
        return _bisect(
            lambda kr: sampled_loop_radius(channel, kr, rate_hz=rate_hz) < 1.0, 0.5, 3.0, steps
        )
    raise ParameterError(f"unknown method {method!r}; valid: plant, linear")


def _plant_and_roads(
    seeds: Sequence[int], duration_s: float
) -> tuple[PlantParams, list[WheelInputs]]:
    from fieldkit.plant.params import get_preset
    from fieldkit.plant.road.profile import make_wheel_inputs
    from fieldkit.sim.tuning.fuzzy import TRAINING_SEEDS

    bad = [s for s in seeds if s not in TRAINING_SEEDS]
    if bad:
        raise ParameterError(
            f"seeds {bad} are not training seeds {TRAINING_SEEDS}; the limits study never "
            "runs on the evaluation seeds of Table 4"
        )
    plant = get_preset("paper")
    roads = [
        make_wheel_inputs("class-d", 20.0 / 3.6, duration_s, seed=s, convention="paper")
        for s in seeds
    ]
    return plant, roads


def _inertia(plant: PlantParams, channel: str) -> float:
    sp = plant.sprayer
    return float(
        {
            "heave": sp.body_mass_kg,
            "pitch": sp.pitch_inertia_kgm2,
            "roll": sp.roll_inertia_kgm2,
        }[channel]
    )


def _channel_index(channel: str) -> int:
    if channel not in CHANNELS:
        raise ParameterError(f"unknown channel {channel!r}; valid: {', '.join(CHANNELS)}")
    return CHANNELS.index(channel)


def _generalised(result: SimulationResult, channel: str, column: str = "act_cmd_n") -> np.ndarray:
    """Heave force [N] or pitch / roll moment [N m] of the four corner commands."""
    f = np.asarray(getattr(result, column))
    if channel == "heave":
        return np.asarray(f.sum(axis=1))
    levers = np.asarray(result.corner_lever_m)
    return np.asarray(f @ levers[:, 0 if channel == "pitch" else 1])


@dataclass(frozen=True)
class ProbeResult:
    """One run of :func:`acc_feedback_probe`.

    Attributes
    ----------
    channel, k_ratio
        The probed channel and its ``K/J``.
    tick_autocorr
        Lag-one autocorrelation of the channel's command sampled at the control ticks:
        near +1 for a smooth command, near -1 when it alternates tick by tick (unstable);
        -1 when the run diverged outright (then ``acc_rms_ratio`` is inf).
    stable
        ``tick_autocorr > 0``.
    acc_rms_ratio
        The channel's RMS acceleration over the passive plant's on the same road.
    """

    channel: str
    k_ratio: float
    tick_autocorr: float
    stable: bool
    acc_rms_ratio: float


@functools.lru_cache(maxsize=4)
def _probe_observer(rate_hz: float) -> np.ndarray:
    """The fuzzy controllers' packed observer at ``rate_hz`` (one DARE per rate, not one per
    probe of a bisection)."""
    from fieldkit.plant.params import get_preset
    from fieldkit.sim.tuning.fuzzy import observer_for

    return observer_for(get_preset("paper"), "paper", rate_hz)


def acc_feedback_probe(
    channel: str,
    k_ratio: float,
    *,
    seed: int = 1000,
    duration_s: float = 5.0,
    rate_hz: float = 1000.0,
) -> ProbeResult:
    """Run the pure inertial term ``u = -K a`` on one channel of the real plant (ideal
    actuator, fixed universe, linear rules, no velocity term, no damper compensation) and
    tell whether the sampled loop is stable (``docs/studies.md``, "Sampled acceleration
    feedback")."""
    from fieldkit.control.fuzzy import RuleBase
    from fieldkit.control.fuzzy_controller import ChannelScales, FuzzyController
    from fieldkit.core.errors import SimulationError
    from fieldkit.sim.engine import simulate

    idx = _channel_index(channel)
    if not (np.isfinite(k_ratio) and k_ratio > 0.0):
        raise ParameterError(f"k_ratio = {k_ratio!r}: K/J must be finite and > 0")
    plant, (road,) = _plant_and_roads((seed,), duration_s)
    inertia = _inertia(plant, channel)
    # the acceleration at the universe edge far above any on the road: the channel is linear
    acc_edge = 100.0
    off = ChannelScales(1.0, 1.0, 1e-9)
    on = ChannelScales(acc_edge, 1e12, k_ratio * inertia * acc_edge)
    sp = plant.sprayer
    ctrl = FuzzyController(
        observer=_probe_observer(rate_hz).copy(),
        geometry=(sp.front_axle_m, sp.rear_axle_m, sp.track_m),
        c_eq_nspm=plant.hps.linear_damping_Nspm(),
        scales=tuple(on if k == idx else off for k in range(3)),
        rules=RuleBase(k_acc=1.0, k_vel=1.0, s_acc=0.0, s_vel=0.0),
        universe="fixed",
        gamma=0.0,
        label=f"inertial-{channel}",
        rate_hz=rate_hz,
    )
    try:
        r = simulate(plant, road, ctrl, actuator="ideal")
    except SimulationError:  # diverged outright: the plainest instability
        return ProbeResult(channel, float(k_ratio), -1.0, False, math.inf)
    p0 = simulate(plant, road, None, actuator="ideal")
    n_sub = round(float(r.metadata["fs_hz"]) / rate_hz)
    g = _generalised(r, channel)[::n_sub]
    g = g[len(g) // 5 :]  # past the start-up
    g = g - g.mean()
    denom = float(np.dot(g, g))
    ac = float(np.dot(g[:-1], g[1:]) / denom) if denom > 0.0 else 1.0
    sig = BODY_SIGNALS[idx]
    return ProbeResult(channel, float(k_ratio), ac, ac > 0.0, r.rms(sig) / p0.rms(sig))


def _evaluate(
    plant: PlantParams,
    roads: Sequence[WheelInputs],
    controller: Controller | None,
    actuator: str,
) -> np.ndarray:
    """Mean (RMS body, pitch, roll acceleration) over ``roads``; inf when a run fails."""

    rows = body_rms_rows(plant, roads, controller, actuator)
    return np.full(3, np.inf) if rows is None else np.asarray(rows.mean(axis=0))


def channel_scan(
    actuator: str = "ideal",
    channel: str = "roll",
    *,
    k_ratios: Sequence[float] = (0.1, 0.3, 0.6, 0.9),
    skyhook: Sequence[float] = (1e4, 1e5, 3e5, 1e6, 3e6),
    seeds: Sequence[int] = (1000,),
    duration_s: float = 20.0,
) -> pd.DataFrame:
    """Improvement [%] on each axis for a grid of one channel's gains, the others as shipped.

    The channel of the shipped ``vu-ts`` controller is replaced by the linear pair
    ``K = k_ratio * J`` (inertial, [N s^2/m] or [N m s^2/rad]) and ``Kv`` (skyhook, [N s/m]
    or [N m s/rad]), :func:`fieldkit.sim.tuning.fuzzy.linear_channel`. Rows sorted
    best first on the channel's own axis.
    """
    from fieldkit.control.fuzzy_controller import FuzzyController
    from fieldkit.control.registry import get_controller
    from fieldkit.sim.tuning.fuzzy import linear_channel

    idx = _channel_index(channel)
    plant, roads = _plant_and_roads(seeds, duration_s)
    base = get_controller("vu-ts", actuator=actuator, plant=plant)
    assert isinstance(base, FuzzyController)
    passive = _evaluate(plant, roads, None, actuator)
    inertia = _inertia(plant, channel)
    rows = []
    for kr in k_ratios:
        for kv in skyhook:
            scales = list(base.scales)
            scales[idx] = linear_channel(kr * inertia, kv)
            rms = _evaluate(plant, roads, base.with_(scales=tuple(scales)), actuator)
            imp = 100.0 * (1.0 - rms / passive)
            rows.append(
                {
                    "k_ratio": kr,
                    "skyhook": kv,
                    "body_pct": imp[0],
                    "pitch_pct": imp[1],
                    "roll_pct": imp[2],
                    "J": float(rms.sum()),
                }
            )
    own = ("body_pct", "pitch_pct", "roll_pct")[idx]
    return pd.DataFrame(rows).sort_values(own, ascending=False, ignore_index=True)


def universe_leverage(
    actuator: str = "ideal", *, seeds: Sequence[int] = (1000, 1001), duration_s: float = 20.0
) -> pd.DataFrame:
    """J of Eq. (12) and the improvements for the shipped fuzzy controllers (fixed, classic
    VU, BP-trained and AFSA-BP-trained FNN) on training roads, with passive as reference."""
    from fieldkit.control.registry import FUZZY_DEFAULTS, get_controller

    plant, roads = _plant_and_roads(seeds, duration_s)
    passive = _evaluate(plant, roads, None, actuator)
    rows = [{"controller": "passive", "J": float(passive.sum())}]
    for name in FUZZY_DEFAULTS:
        rms = _evaluate(
            plant, roads, get_controller(name, actuator=actuator, plant=plant), actuator
        )
        imp = 100.0 * (1.0 - rms / passive)
        rows.append(
            {
                "controller": name,
                "J": float(rms.sum()),
                "body_pct": imp[0],
                "pitch_pct": imp[1],
                "roll_pct": imp[2],
            }
        )
    return pd.DataFrame(rows)


def valve_sensitivity(
    controllers: Sequence[str] = ("afsa-bp-ts", "lqr"),
    *,
    flow_factors: Sequence[float] = (1.0, 2.0),
    lag_factors: Sequence[float] = (1.0, 0.2),
    seeds: Sequence[int] = (1000, 1001),
    duration_s: float = 20.0,
) -> pd.DataFrame:
    """Improvement [%] of the shipped valve controllers, gains unchanged, on a valve with
    its rated flow (``ActuatorParams.max_flow_m3ps``, the flow at full opening) and its
    lags (spool and driver time constants) scaled: which of the valve's limits binds."""
    import dataclasses

    from fieldkit.control.registry import get_controller

    plant, roads = _plant_and_roads(seeds, duration_s)
    passive = _evaluate(plant, roads, None, "valve")
    act0 = plant.actuator
    rows = []
    for ff in flow_factors:
        for lf in lag_factors:
            act = dataclasses.replace(
                act0,
                max_flow_m3ps=act0.max_flow_m3ps * ff,
                spool_time_constant_s=act0.spool_time_constant_s * lf,
                driver_time_constant_s=act0.driver_time_constant_s * lf,
            )
            varied = plant.with_(actuator=act)
            for name in controllers:
                ctrl = get_controller(name, actuator="valve", plant=plant)
                imp = 100.0 * (1.0 - _evaluate(varied, roads, ctrl, "valve") / passive)
                rows.append(
                    {
                        "flow_factor": ff,
                        "lag_factor": lf,
                        "controller": name,
                        "body_pct": imp[0],
                        "pitch_pct": imp[1],
                        "roll_pct": imp[2],
                    }
                )
    return pd.DataFrame(rows)


def limits_report(actuator: str = "ideal") -> str:
    """The three studies as text (``fieldkit study limits``)."""
    lines = [f"What bounds the fuzzy controller ({actuator} actuator, training roads only)", ""]
    lines.append(
        "1. Sampled inertial term u = -K a, 1 kHz, ideal actuator: the largest stable K/J "
        "(one-mode closed form 1, at which the held acceleration is halved)"
    )
    for channel in CHANNELS:
        lo_l, hi_l = acc_feedback_boundary(channel, method="linear")
        lo_p, hi_p = acc_feedback_boundary(channel, method="plant")
        at = acc_feedback_probe(channel, 0.9)
        lines.append(
            f"   {channel:<5} linearised plant {lo_l:.3f}-{hi_l:.3f} | nonlinear plant "
            f"{lo_p:.3f}-{hi_p:.3f} | at K/J = 0.9 the {channel} acceleration RMS is "
            f"{100.0 * at.acc_rms_ratio:.0f} % of passive"
        )
    lines += ["", "2. Roll channel gain scan (other channels as shipped), best first"]
    scan = channel_scan(actuator, "roll")
    lines.append(scan.head(6).to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    lines += ["", "3. Leverage of the variable universe: J of Eq. (12) on training roads"]
    lev = universe_leverage(actuator)
    lines.append(lev.to_string(index=False, float_format=lambda v: f"{v:.4f}"))
    fuzzy = lev["J"].iloc[1:]
    lines.append(
        f"   spread of J over the four fuzzy controllers: "
        f"{100.0 * (fuzzy.max() - fuzzy.min()) / fuzzy.min():.2f} %"
    )
    if actuator == "valve":
        lines += [
            "",
            (
                "4. Which valve limit binds: the shipped gains on a valve with its rated flow "
                "and its lags scaled"
            ),
        ]
        sens = valve_sensitivity()
        lines.append(sens.to_string(index=False, float_format=lambda v: f"{v:.1f}"))
    return "\n".join(lines)
