"""The operator's whole-body vibration exposure at the seat (ISO 2631-1, Directive 2002/44/EC).

:func:`seat_acceleration` gives what an accelerometer fixed to the body at the seat reads,
from the run's heave, pitch and roll (rigid body, the frame and signs of
:mod:`fieldkit.core.signals`); a run that records ``seat_acc_x/y/z`` uses those instead.
:func:`seat_exposure` weights each axis (ISO 2631-1 Wd on x and y, Wk on z, from
:mod:`fieldkit.analysis.comfort`), applies the axis multiplying factors, forms the vector
sums and the comfort reaction of Annex C, and the daily exposure A(8) of the Directive with
the hours to its action and limit values. :func:`exposure_by_controller` does every run and
the per-controller means with a bootstrap CI. Every constant below names its source; the
derivations, sign conventions and worked values are in ``docs/exposure.md``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from fieldkit.analysis.comfort import comfort
from fieldkit.analysis.statistics import bootstrap_ci
from fieldkit.core.errors import AnalysisError, ParameterError
from fieldkit.core.run import SEAT_POSITION_KEY, SEAT_POSITION_SOURCE_KEY, Run, seat_position
from fieldkit.sensors.analog import G_MPS2

AXES: tuple[str, str, str] = ("x", "y", "z")
"""Seat axes in the body frame: x forward, y left, z up (ISO 2631-1 Fig. 1's seated axes)."""
SEAT_CHANNELS: Mapping[str, str] = {a: f"seat_acc_{a}" for a in AXES}
"""Run channels of a recorded seat accelerometer per axis [m/s^2]."""
SEAT_WEIGHTINGS: Mapping[str, str] = {"x": "Wd", "y": "Wd", "z": "Wk"}
"""ISO 2631-1:1997 §7.2.2 and §8.2.2, Table 1: Wd on the horizontal (x, y), Wk on the vertical
(z) seat-surface acceleration of a seated person."""
HEALTH_FACTORS: Mapping[str, float] = {"x": 1.4, "y": 1.4, "z": 1.0}
"""Axis multiplying factors k for health, seated person (ISO 2631-1:1997 §7.2.3); the same
1.4, 1.4, 1.0 that Directive 2002/44/EC Annex B.1 applies to A(8)."""
COMFORT_FACTORS: Mapping[str, float] = {"x": 1.0, "y": 1.0, "z": 1.0}
"""Axis multiplying factors k for comfort on the seat surface (ISO 2631-1:1997 §8.2.3)."""
EXPOSURE_ACTION_VALUE_MPS2 = 0.5
"""Daily exposure action value for whole-body vibration, A(8) [m/s^2] (Directive
2002/44/EC Art. 3(2)(b))."""
EXPOSURE_LIMIT_VALUE_MPS2 = 1.15
"""Daily exposure limit value for whole-body vibration, A(8) [m/s^2] (Directive 2002/44/EC
Art. 3(2)(a))."""
REFERENCE_DURATION_H = 8.0
"""Reference period T0 of the daily exposure A(8) [h] (Directive 2002/44/EC Annex B.1)."""
DEFAULT_WORKING_DAY_H = 8.0
"""Daily driving time assumed when none is given [h]: a full 8 h shift in the seat, the
Directive's reference period, so A(8) equals the highest k a_w."""
BASIC_METHOD_MAX_CREST = 9.0
"""Largest crest factor for which ISO 2631-1:1997 §6.2.1 accepts the basic (RMS) method."""
DEFAULT_SEAT_POSITION_M: tuple[float, float, float] = (1.8, 0.0, 1.0)
"""Seat position assumed where a run states none [m], body frame (x forward of the centre of
mass, y left, z up). ASSUMED (the paper gives no cab geometry): on the centre line, 0.5 m
behind the ``paper`` sprayer's front axle (a = 2.3 m) and 1 m above the centre of mass. The
shipped ``paper-field.toml`` states the same position in ``[seat]``."""
DEFAULT_SEAT_SOURCE = (
    "fieldkit's assumed default (fieldkit.analysis.exposure.DEFAULT_SEAT_POSITION_M)"
)
"""How a result names the seat position when it is :data:`DEFAULT_SEAT_POSITION_M`."""


@dataclass(frozen=True)
class ComfortBand:
    """One comfort reaction of ISO 2631-1:1997 Annex C.2.3 and its range of a_v [m/s^2]."""

    label: str
    low_mps2: float
    """Lower end [m/s^2]; included unless :attr:`low_open`."""
    high_mps2: float
    """Upper end [m/s^2]; included unless :attr:`high_open`."""
    low_open: bool = False
    high_open: bool = False

    def contains(self, a_v_mps2: float) -> bool:
        """True when ``a_v_mps2`` [m/s^2] lies in the band."""
        above = a_v_mps2 > self.low_mps2 if self.low_open else a_v_mps2 >= self.low_mps2
        below = a_v_mps2 < self.high_mps2 if self.high_open else a_v_mps2 <= self.high_mps2
        return above and below


COMFORT_BANDS: tuple[ComfortBand, ...] = (
    ComfortBand("not uncomfortable", 0.0, 0.315, high_open=True),
    ComfortBand("a little uncomfortable", 0.315, 0.63),
    ComfortBand("fairly uncomfortable", 0.5, 1.0),
    ComfortBand("uncomfortable", 0.8, 1.6),
    ComfortBand("very uncomfortable", 1.25, 2.5),
    ComfortBand("extremely uncomfortable", 2.0, math.inf, low_open=True),
)
"""ISO 2631-1:1997 Annex C.2.3, comfort reactions to the overall vibration total value a_v
(public transport, seat surface): "less than 0.315 m/s^2 not uncomfortable" up to "greater
than 2 m/s^2 extremely uncomfortable". The bands overlap; a value inside two has both."""


def comfort_bands(a_v_mps2: float) -> tuple[ComfortBand, ...]:
    """The Annex C bands holding the vector sum ``a_v_mps2`` [m/s^2] (one or two)."""
    if not (math.isfinite(a_v_mps2) and a_v_mps2 >= 0.0):
        raise AnalysisError(f"comfort band: a_v must be finite and >= 0 m/s^2, got {a_v_mps2!r}")
    return tuple(b for b in COMFORT_BANDS if b.contains(a_v_mps2))


def comfort_reaction(a_v_mps2: float) -> str:
    """The Annex C reaction to ``a_v_mps2`` [m/s^2], e.g. ``"fairly uncomfortable /
    uncomfortable"`` where two bands overlap."""
    return " / ".join(b.label for b in comfort_bands(a_v_mps2))


# --- seat kinematics ------------------------------------------------------------------------
def _series(x: ArrayLike | None, n: int, name: str) -> NDArray[np.float64]:
    if x is None:
        return np.zeros(n)
    arr = np.asarray(x, dtype=np.float64)
    if arr.shape != (n,):
        raise AnalysisError(f"seat acceleration: {name} has shape {arr.shape}, expected ({n},)")
    return arr


def seat_acceleration(
    position_m: Sequence[float],
    body_acc: ArrayLike,
    pitch_acc: ArrayLike,
    roll_acc: ArrayLike,
    *,
    pitch: ArrayLike | None = None,
    roll: ArrayLike | None = None,
    pitch_rate: ArrayLike | None = None,
    roll_rate: ArrayLike | None = None,
    g_mps2: float = G_MPS2,
) -> NDArray[np.float64]:
    """What an accelerometer fixed to the body at ``position_m`` reads, 1 g taken off z.

    Rigid body without surge, sway or yaw (the 7-DOF model's motions): the specific force at
    the centre of mass, heave ``body_acc`` plus gravity seen in the tilted body frame, plus
    the rotational terms ``alpha x r + omega x (omega x r)``. ``pitch``/``roll`` are the
    ZYX Euler angles of :mod:`fieldkit.core.signals` (positive pitch dips the nose, positive
    roll lifts the left side) and the rates and accelerations their time derivatives; a
    missing angle or rate counts as zero. Derivation: ``docs/exposure.md``.

    Parameters
    ----------
    position_m
        Seat ``(x, y, z)`` in the body frame: x forward of the centre of mass, y left, z up [m].
    body_acc
        Vertical acceleration of the centre of mass, gravity removed [m/s^2].
    pitch_acc, roll_acc
        Angular accelerations [rad/s^2].
    pitch, roll
        Angles [rad]; they put gravity into the seat's x and y axes.
    pitch_rate, roll_rate
        Angular rates [rad/s] (centripetal terms).
    g_mps2
        Gravitational acceleration [m/s^2].

    Returns
    -------
    numpy.ndarray
        ``(n, 3)`` seat acceleration along the body x, y, z axes [m/s^2], with the static
        1 g removed from z (a level body at rest reads zero).
    """
    rx, ry, rz = (float(v) for v in position_m)
    zdd = np.asarray(body_acc, dtype=np.float64)
    if zdd.ndim != 1:
        raise AnalysisError(f"seat acceleration: body_acc must be 1-D, got shape {zdd.shape}")
    n = zdd.size
    pdd = _series(pitch_acc, n, "pitch_acc")
    rdd = _series(roll_acc, n, "roll_acc")
    p = _series(pitch, n, "pitch")
    r = _series(roll, n, "roll")
    pd_ = _series(pitch_rate, n, "pitch_rate")
    rd = _series(roll_rate, n, "roll_rate")
    sp, cp, sr, cr = np.sin(p), np.cos(p), np.sin(r), np.cos(r)
    # body angular velocity and acceleration of ZYX Euler angles with zero yaw
    w = np.stack([rd, cr * pd_, -sr * pd_], axis=1)
    dw = np.stack([rdd, cr * pdd - sr * rd * pd_, -sr * pdd - cr * rd * pd_], axis=1)
    # specific force at the centre of mass in the body frame: R^T (0, 0, zdd + g)
    up = np.stack([-sp, cp * sr, cp * cr], axis=1)
    f = (zdd + g_mps2)[:, None] * up
    lever = np.array([rx, ry, rz])
    f = f + np.cross(dw, lever) + np.cross(w, np.cross(w, lever))
    f[:, 2] -= g_mps2
    return np.asarray(f, dtype=np.float64)


# --- daily exposure -------------------------------------------------------------------------
def _hours(value: float, name: str) -> float:
    if not (math.isfinite(value) and value > 0.0):
        raise ParameterError(f"{name} must be a finite duration > 0 h, got {value!r}")
    return float(value)


def _acc(value: float, name: str) -> float:
    if not (math.isfinite(value) and value >= 0.0):
        raise AnalysisError(f"{name} must be a finite acceleration >= 0 m/s^2, got {value!r}")
    return float(value)


def partial_exposure(k_a_w_mps2: float, duration_h: float) -> float:
    """A(8) of one period: ``k a_w sqrt(T / 8 h)`` [m/s^2] (Directive 2002/44/EC Annex B.1)."""
    k_a_w = _acc(k_a_w_mps2, "k a_w")
    t = _hours(duration_h, "exposure duration")
    return k_a_w * math.sqrt(t / REFERENCE_DURATION_H)


def hours_to_value(k_a_w_mps2: float, value_mps2: float) -> float:
    """Daily exposure time [h] at which ``k a_w`` reaches the A(8) ``value_mps2``:
    ``8 h (value / (k a_w))^2``; infinite for no vibration."""
    k_a_w = _acc(k_a_w_mps2, "k a_w")
    if not (math.isfinite(value_mps2) and value_mps2 > 0.0):
        raise ParameterError(f"A(8) value must be > 0 m/s^2, got {value_mps2!r}")
    if k_a_w == 0.0:
        return math.inf
    return REFERENCE_DURATION_H * (value_mps2 / k_a_w) ** 2


@dataclass(frozen=True)
class DailyExposure:
    """A(8) of a working day: per axis and the highest (Directive 2002/44/EC Annex B.1)."""

    per_axis_mps2: Mapping[str, float]
    """A_x(8), A_y(8), A_z(8) [m/s^2] (k applied)."""
    value_mps2: float
    """A(8) = the highest of them [m/s^2]."""
    axis: str
    """The axis giving A(8)."""
    duration_h: float
    """Total exposure time of the day [h]."""

    @property
    def above_action_value(self) -> bool:
        """A(8) above the exposure action value 0.5 m/s^2."""
        return self.value_mps2 > EXPOSURE_ACTION_VALUE_MPS2

    @property
    def above_limit_value(self) -> bool:
        """A(8) above the exposure limit value 1.15 m/s^2."""
        return self.value_mps2 > EXPOSURE_LIMIT_VALUE_MPS2


def daily_exposure(
    periods: Sequence[tuple[Mapping[str, float], float]],
    *,
    factors: Mapping[str, float] = HEALTH_FACTORS,
) -> DailyExposure:
    """A(8) of a day of several periods, each ``(a_w per axis [m/s^2], duration [h])``.

    Per axis ``A_j(8) = sqrt(sum_i (k_j a_wj,i)^2 T_i / 8 h)`` (Directive 2002/44/EC Annex
    B.1 with ISO 2631-1:1997 Annex B.3's energy sum of exposures); A(8) is the highest axis.
    An axis a period does not give counts as no vibration in it.
    """
    if not periods:
        raise ParameterError("daily exposure: give at least one (a_w, hours) period")
    unknown = sorted({a for aw, _ in periods for a in aw} - set(factors))
    if unknown:
        raise ParameterError(f"daily exposure: unknown axis {unknown[0]!r}; axes: {list(factors)}")
    total = 0.0
    energy = dict.fromkeys(factors, 0.0)
    for i, (aw, hours) in enumerate(periods):
        t = _hours(hours, f"period {i} duration")
        total += t
        for axis, value in aw.items():
            energy[axis] += (factors[axis] * _acc(value, f"period {i} a_w{axis}")) ** 2 * t
    per_axis = {a: math.sqrt(e / REFERENCE_DURATION_H) for a, e in energy.items()}
    axis = max(per_axis, key=lambda a: per_axis[a])
    return DailyExposure(per_axis, per_axis[axis], axis, total)


def vector_sum(a_w_mps2: Mapping[str, float], factors: Mapping[str, float]) -> float:
    """Vibration total value ``a_v = sqrt(sum_j (k_j a_wj)^2)`` [m/s^2] (ISO 2631-1:1997 §6.5)."""
    return math.sqrt(sum((factors[a] * _acc(v, f"a_w{a}")) ** 2 for a, v in a_w_mps2.items()))


# --- one run --------------------------------------------------------------------------------
def has_seat_inputs(run: Run) -> bool:
    """True when ``run`` can give a seat acceleration on every axis: each axis recorded
    (``seat_acc_*``) or the heave, pitch and roll accelerations for the estimate."""
    cols = set(run.data.columns)
    recorded = all(SEAT_CHANNELS[a] in cols for a in AXES)
    return recorded or {"body_acc", "pitch_acc", "roll_acc"} <= cols


def run_seat_position(
    run: Run, position_m: Sequence[float] | None = None
) -> tuple[tuple[float, float, float], str]:
    """The seat position [m] used for ``run`` and where it came from: ``position_m`` if
    given, else the run's ``seat_position_m`` metadata (campaign plan or channel map), else
    :data:`DEFAULT_SEAT_POSITION_M`."""
    where = f"run {run.meta.run_id!r}"
    if position_m is not None:
        pos = seat_position(list(position_m), where="seat position_m", error=ParameterError)
        return pos, "given to the analysis"
    raw = run.meta.extra.get(SEAT_POSITION_KEY)
    if raw is None:
        return DEFAULT_SEAT_POSITION_M, DEFAULT_SEAT_SOURCE
    pos = seat_position(raw, where=f"{where}: metadata {SEAT_POSITION_KEY!r}", error=AnalysisError)
    return pos, str(run.meta.extra.get(SEAT_POSITION_SOURCE_KEY) or "the run's metadata")


@dataclass(frozen=True, eq=False)
class SeatSignal:
    """The seat acceleration of one run and where each axis came from."""

    acc_mps2: NDArray[np.float64]
    """``(n, 3)`` seat acceleration x, y, z in the body frame [m/s^2]."""
    fs_hz: float
    """Sample rate [Hz]."""
    sources: Mapping[str, str]
    """Axis -> ``"recorded"`` (a ``seat_acc_*`` channel) or ``"estimated"`` (rigid body)."""
    position_m: tuple[float, float, float]
    """Seat position used for the estimated axes [m]."""
    position_source: str
    """Where :attr:`position_m` came from."""
    n_dropped: int
    """Samples left out because an input was not finite."""
    inputs: tuple[str, ...] = ()
    """The run channels the seat acceleration was computed from."""


def run_seat_signal(
    run: Run,
    *,
    position_m: Sequence[float] | None = None,
    window_s: tuple[float, float] | None = None,
) -> SeatSignal:
    """The seat acceleration of ``run`` over ``window_s`` [s] (half-open; None: whole run):
    a recorded ``seat_acc_*`` channel where the run has one, else :func:`seat_acceleration`
    at the seat position (:func:`run_seat_position`)."""
    pos, source = run_seat_position(run, position_m)
    data = run.data
    t = data["t"].to_numpy(dtype=np.float64)
    keep = np.ones(t.size, bool)
    if window_s is not None:
        keep = (t >= window_s[0]) & (t < window_s[1])
    sources = {a: "recorded" if SEAT_CHANNELS[a] in data.columns else "estimated" for a in AXES}
    cols: dict[str, NDArray[np.float64]] = {}
    if any(s == "estimated" for s in sources.values()):
        needed = ["body_acc", "pitch_acc", "roll_acc"]
        optional = [c for c in ("pitch", "roll", "pitch_rate", "roll_rate") if c in data.columns]
        cols = {c: run.channel(c).to_numpy(dtype=np.float64) for c in needed + optional}
    for a in AXES:
        if sources[a] == "recorded":
            cols[SEAT_CHANNELS[a]] = run.channel(SEAT_CHANNELS[a]).to_numpy(dtype=np.float64)
    finite = keep.copy()
    for v in cols.values():
        finite &= np.isfinite(v)
    n_dropped = int(keep.sum() - finite.sum())
    if finite.sum() < 2:
        raise AnalysisError(
            f"run {run.meta.run_id!r}: fewer than two samples with finite seat inputs "
            f"({', '.join(cols)}) in the window"
        )
    sel = {k: v[finite] for k, v in cols.items()}
    acc = np.empty((int(finite.sum()), 3))
    if "body_acc" in sel:
        est = seat_acceleration(
            pos,
            sel["body_acc"],
            sel["pitch_acc"],
            sel["roll_acc"],
            pitch=sel.get("pitch"),
            roll=sel.get("roll"),
            pitch_rate=sel.get("pitch_rate"),
            roll_rate=sel.get("roll_rate"),
        )
        acc[:] = est
    for j, a in enumerate(AXES):
        if sources[a] == "recorded":
            acc[:, j] = sel[SEAT_CHANNELS[a]]
    return SeatSignal(acc, run.fs_hz, sources, pos, source, n_dropped, tuple(cols))


@dataclass(frozen=True)
class SeatExposure:
    """ISO 2631-1 and Directive 2002/44/EC values of one run's seat acceleration."""

    run_id: str
    controller: str
    a_w_mps2: Mapping[str, float]
    """Frequency-weighted RMS per axis (Wd x, y; Wk z) [m/s^2]."""
    crest_factor: Mapping[str, float]
    """Crest factor of each weighted axis (dimensionless)."""
    sources: Mapping[str, str]
    """Axis -> ``"recorded"`` or ``"estimated"``."""
    position_m: tuple[float, float, float]
    position_source: str
    duration_s: float
    """Length of the evaluated record [s]."""
    working_day_h: float
    """Daily driving time the A(8) assumes [h]."""
    n_dropped: int
    inputs: tuple[str, ...] = ()
    """The run channels the seat acceleration was computed from."""

    @property
    def k_a_w_mps2(self) -> dict[str, float]:
        """Health-weighted ``k a_w`` per axis (k = 1.4, 1.4, 1.0) [m/s^2]."""
        return {a: HEALTH_FACTORS[a] * v for a, v in self.a_w_mps2.items()}

    @property
    def vector_sum_health_mps2(self) -> float:
        """a_v with the health factors [m/s^2]."""
        return vector_sum(self.a_w_mps2, HEALTH_FACTORS)

    @property
    def vector_sum_comfort_mps2(self) -> float:
        """a_v with the comfort factors (1, 1, 1) [m/s^2]: what Annex C grades."""
        return vector_sum(self.a_w_mps2, COMFORT_FACTORS)

    @property
    def comfort_reaction(self) -> str:
        """Annex C reaction to :attr:`vector_sum_comfort_mps2`."""
        return comfort_reaction(self.vector_sum_comfort_mps2)

    @property
    def daily(self) -> DailyExposure:
        """A(8) for :attr:`working_day_h` of driving like this run."""
        return daily_exposure([(self.a_w_mps2, self.working_day_h)])

    @property
    def hours_to_action_value(self) -> float:
        """Daily driving time to the exposure action value [h]."""
        return hours_to_value(max(self.k_a_w_mps2.values()), EXPOSURE_ACTION_VALUE_MPS2)

    @property
    def hours_to_limit_value(self) -> float:
        """Daily driving time to the exposure limit value [h]."""
        return hours_to_value(max(self.k_a_w_mps2.values()), EXPOSURE_LIMIT_VALUE_MPS2)

    @property
    def basic_method_sufficient(self) -> bool:
        """Every axis' crest factor within 9 (ISO 2631-1:1997 §6.2.1)."""
        return all(not c > BASIC_METHOD_MAX_CREST for c in self.crest_factor.values())

    def to_dict(self) -> dict[str, float | int | str | bool]:
        """One flat record (units in :data:`RUN_UNITS`)."""
        d = self.daily
        rec: dict[str, float | int | str | bool] = {
            "run_id": self.run_id,
            "controller": self.controller,
        }
        rec.update({f"a_w_{a}": self.a_w_mps2[a] for a in AXES})
        rec.update({f"k_a_w_{a}": self.k_a_w_mps2[a] for a in AXES})
        rec.update(
            {
                "a_v_comfort": self.vector_sum_comfort_mps2,
                "a_v_health": self.vector_sum_health_mps2,
                "comfort_reaction": self.comfort_reaction,
                "dominant_axis": d.axis,
                "a8": d.value_mps2,
                "hours_to_eav": self.hours_to_action_value,
                "hours_to_elv": self.hours_to_limit_value,
                "crest_max": float(np.nanmax(list(self.crest_factor.values())))
                if any(np.isfinite(list(self.crest_factor.values())))
                else math.nan,
                "basic_method_ok": self.basic_method_sufficient,
                "seat_signal": _source_text(self.sources),
                "seat_inputs": ", ".join(self.inputs),
                "seat_position_m": json.dumps(list(self.position_m)),
                "seat_position_source": self.position_source,
                "duration_s": self.duration_s,
                "n_dropped": self.n_dropped,
            }
        )
        return rec


RUN_UNITS: Mapping[str, str] = {
    **{f"a_w_{a}": "m/s^2" for a in AXES},
    **{f"k_a_w_{a}": "m/s^2" for a in AXES},
    "a_v_comfort": "m/s^2",
    "a_v_health": "m/s^2",
    "a8": "m/s^2",
    "hours_to_eav": "h",
    "hours_to_elv": "h",
    "seat_position_m": "m",
    "duration_s": "s",
}
"""Units of the columns of :meth:`SeatExposure.to_dict`."""


def _source_text(sources: Mapping[str, str]) -> str:
    kinds = set(sources.values())
    if kinds == {"estimated"}:
        return "rigid-body estimate"
    if kinds == {"recorded"}:
        return "recorded seat accelerometer"
    rec = ", ".join(a for a in AXES if sources[a] == "recorded")
    return f"recorded ({rec}), rigid-body estimate (other axes)"


def seat_exposure(
    run: Run,
    *,
    working_day_h: float = DEFAULT_WORKING_DAY_H,
    position_m: Sequence[float] | None = None,
    window_s: tuple[float, float] | None = None,
    method: Literal["iir", "fft"] = "iir",
) -> SeatExposure:
    """ISO 2631-1 and A(8) of one run at the seat (see the module docstring).

    Parameters
    ----------
    run
        The run (``body_acc``, ``pitch_acc``, ``roll_acc``; ``pitch``, ``roll`` and their
        rates where held; ``seat_acc_*`` where recorded).
    working_day_h
        Daily driving time A(8) assumes [h].
    position_m
        Seat position [m] overriding the run's (default: the run's, else the default).
    window_s
        Time window [s] (half-open); None: the whole run.
    method
        Weighting by the causal IIR filter or in frequency (:func:`~fieldkit.analysis.comfort.
        apply_weighting`).
    """
    hours = _hours(working_day_h, "working day")
    sig = run_seat_signal(run, position_m=position_m, window_s=window_s)
    a_w: dict[str, float] = {}
    crest: dict[str, float] = {}
    for j, a in enumerate(AXES):
        x = sig.acc_mps2[:, j]
        if np.ptp(x) == 0.0:  # no vibration in this axis (e.g. a seat on a roll-free centre line)
            a_w[a], crest[a] = 0.0, math.nan
            continue
        c = comfort(
            x,
            sig.fs_hz,
            SEAT_WEIGHTINGS[a],
            method=method,
            channel=f"run {run.meta.run_id!r} seat {a}",
            unit="m/s^2",
        )
        a_w[a], crest[a] = c.rms_weighted, c.crest_factor
    return SeatExposure(
        run_id=run.meta.run_id,
        controller=run.meta.controller,
        a_w_mps2=a_w,
        crest_factor=crest,
        sources=dict(sig.sources),
        position_m=sig.position_m,
        position_source=sig.position_source,
        duration_s=sig.acc_mps2.shape[0] / sig.fs_hz,
        working_day_h=hours,
        n_dropped=sig.n_dropped,
        inputs=sig.inputs,
    )


# --- per controller -------------------------------------------------------------------------
CONTROLLER_UNITS: Mapping[str, str] = {
    **{f"a_w_{a}": "m/s^2" for a in AXES},
    **{f"k_a_w_{a}": "m/s^2" for a in AXES},
    "a_v_comfort": "m/s^2",
    "a_v_health": "m/s^2",
    "a8": "m/s^2",
    "a8_ci_low": "m/s^2",
    "a8_ci_high": "m/s^2",
    "hours_to_eav": "h",
    "hours_to_elv": "h",
    "working_day_h": "h",
}
"""Units of the columns of :attr:`ExposureResults.controllers`."""


@dataclass(frozen=True, eq=False)
class ExposureResults:
    """The exposure of every run and per controller."""

    runs: pd.DataFrame
    """One row per run (:meth:`SeatExposure.to_dict`)."""
    controllers: pd.DataFrame
    """One row per controller: mean a_w, k, k a_w per axis, vector sums, comfort reaction,
    dominant axis, mean A(8) with its bootstrap CI, hours to the action and limit values."""
    working_day_h: float
    """Daily driving time A(8) assumes [h]."""
    confidence: float
    """Confidence level of the A(8) CIs."""


def _controller_row(
    ctrl: str,
    runs: pd.DataFrame,
    working_day_h: float,
    confidence: float,
    n_resamples: int,
    seed: int,
) -> dict[str, float | int | str]:
    a_w = {a: float(runs[f"a_w_{a}"].mean()) for a in AXES}
    k_a_w = {a: HEALTH_FACTORS[a] * a_w[a] for a in AXES}
    a8 = runs["a8"].to_numpy(dtype=np.float64)
    mean_a8 = float(a8.mean())
    if a8.size >= 2:
        ci = bootstrap_ci(
            a8, confidence=confidence, n_resamples=n_resamples, seed=seed, name=f"{ctrl} A(8)"
        )
        low, high, ci_method = ci.low, ci.high, ci.method
    else:
        low, high, ci_method = math.nan, math.nan, "n < 2"
    a_v_comfort = float(runs["a_v_comfort"].mean())
    scale = math.sqrt(working_day_h / REFERENCE_DURATION_H)  # A(8) = max k a_w * scale

    def hours(limit: float, a8_value: float) -> float:
        return hours_to_value(a8_value / scale, limit) if math.isfinite(a8_value) else math.nan

    row: dict[str, float | int | str] = {"controller": ctrl, "n_runs": len(runs)}
    row.update({f"a_w_{a}": a_w[a] for a in AXES})
    row.update({f"k_{a}": HEALTH_FACTORS[a] for a in AXES})
    row.update({f"k_a_w_{a}": k_a_w[a] for a in AXES})
    row.update(
        {
            "a_v_comfort": a_v_comfort,
            "a_v_health": float(runs["a_v_health"].mean()),
            "comfort_reaction": comfort_reaction(a_v_comfort),
            "dominant_axis": max(AXES, key=lambda a: k_a_w[a]),
            "working_day_h": working_day_h,
            "a8": mean_a8,
            "a8_ci_low": low,
            "a8_ci_high": high,
            "a8_ci_method": ci_method,
            "hours_to_eav": hours(EXPOSURE_ACTION_VALUE_MPS2, mean_a8),
            "hours_to_elv": hours(EXPOSURE_LIMIT_VALUE_MPS2, mean_a8),
            "verdict": _verdict(mean_a8),
        }
    )
    return row


def _verdict(a8: float) -> str:
    if a8 > EXPOSURE_LIMIT_VALUE_MPS2:
        return "above the limit value"
    if a8 > EXPOSURE_ACTION_VALUE_MPS2:
        return "above the action value"
    return "below the action value"


def exposure_by_controller(
    runs: Iterable[Run],
    *,
    controllers: Sequence[str] | None = None,
    working_day_h: float = DEFAULT_WORKING_DAY_H,
    position_m: Sequence[float] | None = None,
    window_s: tuple[float, float] | None = None,
    method: Literal["iir", "fft"] = "iir",
    confidence: float = 0.95,
    n_resamples: int = 9999,
    seed: int = 0,
) -> ExposureResults:
    """The seat exposure of every run and the per-controller means.

    Parameters
    ----------
    runs
        The runs to evaluate (pass the valid ones).
    controllers
        Row order of the per-controller table (default: sorted names); controllers without
        a run are left out.
    working_day_h
        Daily driving time A(8) assumes [h].
    position_m
        Seat position [m] for every run (default: each run's own, else the default).
    window_s
        Time window of each run [s]; None: the whole run.
    method
        Weighting method (``"iir"`` or ``"fft"``).
    confidence, n_resamples, seed
        Bootstrap CI of the mean A(8) (:func:`fieldkit.analysis.statistics.bootstrap_ci`).
    """
    hours = _hours(working_day_h, "working day")
    records = [
        seat_exposure(
            r, working_day_h=hours, position_m=position_m, window_s=window_s, method=method
        ).to_dict()
        for r in runs
    ]
    if not records:
        raise AnalysisError("operator exposure: no runs to evaluate")
    table = pd.DataFrame(records)
    table.attrs["units"] = dict(RUN_UNITS)
    held = set(table["controller"])
    order = [c for c in (controllers or sorted(held)) if c in held]
    order += sorted(held - set(order))
    rows = [
        _controller_row(
            c,
            table[table["controller"] == c],
            hours,
            confidence,
            n_resamples,
            seed,
        )
        for c in order
    ]
    per_ctrl = pd.DataFrame(rows)
    per_ctrl.attrs["units"] = dict(CONTROLLER_UNITS)
    return ExposureResults(table, per_ctrl, hours, confidence)
