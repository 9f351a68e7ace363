"""Calibrate the unpublished passive parameters of the ``paper`` preset to Tables 3 and 4.

:func:`calibrate_paper_preset` fits the pitch inertia, the roll inertia and the strut
orifice area to the six passive figures the paper publishes (Table 4's RMS on class D at
20 km/h, Table 3's obstacle ptp; :mod:`fieldkit.core.paper`) by least squares on their log
errors, on the same road realisations at every iterate (``fieldkit calibrate``).
:func:`obstacle_check` reports Table 3 for every obstacle reading. The fit and its result:
``docs/studies.md`` ("Calibration of the paper preset")."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
import pandas as pd
import scipy.optimize

from fieldkit.core.errors import ParameterError, SimulationError
from fieldkit.core.paper import TABLE3_PASSIVE, TABLE4_PASSIVE
from fieldkit.core.signals import BODY_SIGNALS
from fieldkit.plant.params import PlantParams, get_preset
from fieldkit.plant.road.inputs import WheelInputs
from fieldkit.plant.road.obstacle import OBSTACLE_PRESETS, obstacle_inputs, table3_inputs
from fieldkit.plant.road.profile import make_wheel_inputs
from fieldkit.sim.engine import simulate

PARAMETERS: tuple[str, str, str] = ("pitch_inertia_kgm2", "roll_inertia_kgm2", "orifice_area_m2")
"""Fitted parameters, in the order of the Newton iteration's unknowns."""


def forward_jacobian(
    metrics: Callable[[np.ndarray], np.ndarray],
    theta: np.ndarray,
    m: np.ndarray,
    perturb: Callable[[np.ndarray, int], float],
) -> np.ndarray:
    """Forward-difference Jacobian of ``metrics`` at ``theta`` (where it is ``m``): column
    ``j`` is ``(metrics(th) - m) / h`` with ``th`` a copy of ``theta`` that ``perturb(th, j)``
    moves in coordinate ``j`` and ``h`` the step it returns."""
    jac = np.empty((m.size, theta.size))
    for j in range(theta.size):
        th = theta.copy()
        h = perturb(th, j)
        jac[:, j] = (metrics(th) - m) / h
    return jac


@dataclass(frozen=True, kw_only=True)
class FitOutcome:
    """What a calibration fitted and how close it came: the fields both calibrations report
    (:func:`calibrate_paper_preset` and
    :func:`fieldkit.studies.calibrate_section.calibrate_field_section`)."""

    fitted: dict[str, float]
    """Fitted values by parameter name, SI units."""
    achieved: tuple[float, float, float]
    """Mean passive RMS body [m/s^2], pitch, roll [rad/s^2] with the fitted values."""
    target: tuple[float, float, float]
    """Target RMS body [m/s^2], pitch, roll [rad/s^2]."""
    iterations: int
    """Iterations made."""
    history: list[dict[str, float]] = field(default_factory=list)
    """Parameters and metrics at every iterate."""

    def to_pandas(self) -> pd.DataFrame:
        """The iteration history as a table."""
        return pd.DataFrame(self.history)


@dataclass(frozen=True, kw_only=True)
class CalibrationResult(FitOutcome):
    """Outcome of :func:`calibrate_paper_preset`: ``fitted`` holds J_p [kg m^2], J_r
    [kg m^2] and the orifice area [m^2], ``target`` Table 4's passive RMS, ``iterations``
    the Newton iterations (the joint fit: evaluations of the six figures)."""

    plant: PlantParams
    """The plant with the fitted values."""
    seeds: tuple[int, ...]
    """Road seeds used."""
    achieved_table3: tuple[float, float, float] | None = None
    """Passive obstacle ptp body [m/s^2], pitch, roll [rad/s^2] with the fitted values (the
    joint fit only)."""
    target_table3: tuple[float, float, float] | None = None
    """Table 3 passive ptp targets (the joint fit only)."""

    @property
    def relative_error(self) -> tuple[float, float, float]:
        """(achieved - target)/target for body, pitch, roll [-]."""
        a, t = np.array(self.achieved), np.array(self.target)
        e = (a - t) / t
        return (float(e[0]), float(e[1]), float(e[2]))

    def __str__(self) -> str:
        f = self.fitted
        e = self.relative_error
        return (
            f"paper preset calibration ({len(self.seeds)} seeds, {self.iterations} iterations)\n"
            f"  pitch inertia Jp = {f['pitch_inertia_kgm2']:.0f} kg m^2\n"
            f"  roll inertia  Jr = {f['roll_inertia_kgm2']:.0f} kg m^2\n"
            f"  orifice area     = {f['orifice_area_m2'] * 1e6:.2f} mm^2\n"
            f"  RMS body/pitch/roll = {self.achieved[0]:.3f} / {self.achieved[1]:.3f} / "
            f"{self.achieved[2]:.3f} (target {self.target[0]} / {self.target[1]} / "
            f"{self.target[2]}; error {e[0]:+.1%} / {e[1]:+.1%} / {e[2]:+.1%})"
            + self._table3_line()
        )

    def _table3_line(self) -> str:
        if self.achieved_table3 is None or self.target_table3 is None:
            return ""
        a, t = self.achieved_table3, self.target_table3
        e = [x / y - 1.0 for x, y in zip(a, t, strict=True)]
        return (
            f"\n  obstacle ptp body/pitch/roll = {a[0]:.3f} / {a[1]:.3f} / {a[2]:.3f} "
            f"(Table 3: {t[0]} / {t[1]} / {t[2]}; error {e[0]:+.1%} / {e[1]:+.1%} / "
            f"{e[2]:+.1%})"
        )


def class_d_roads(
    plant: PlantParams,
    seeds: tuple[int, ...] | list[int],
    *,
    duration_s: float = 50.0,
    speed_mps: float = 20.0 / 3.6,
    convention: str = "paper",
) -> list[WheelInputs]:
    """The class-D wheel inputs of Table 4's run for each seed (1 kHz)."""
    return [
        make_wheel_inputs(
            "class-d",
            speed_mps,
            duration_s,
            seed=int(s),
            convention=convention,
            wheelbase_m=plant.sprayer.wheelbase_m,
            track_m=plant.sprayer.track_m,
        )
        for s in seeds
    ]


def mean_rms(plant: PlantParams, roads: list[WheelInputs]) -> tuple[float, float, float]:
    """Mean over ``roads`` of the passive RMS body [m/s^2], pitch, roll [rad/s^2]."""
    vals = np.array([[simulate(plant, w).rms(s) for s in BODY_SIGNALS] for w in roads])
    m = vals.mean(axis=0)
    return (float(m[0]), float(m[1]), float(m[2]))


def _with(plant: PlantParams, theta: np.ndarray) -> PlantParams:
    jp, jr, area = np.exp(theta)
    return replace(
        plant,
        sprayer=replace(plant.sprayer, pitch_inertia_kgm2=float(jp), roll_inertia_kgm2=float(jr)),
        hps=replace(plant.hps, orifice_area_m2=float(area)),
    )


def calibrate_paper_preset(
    *,
    n_seeds: int = 8,
    duration_s: float = 50.0,
    seeds: tuple[int, ...] | None = None,
    start: PlantParams | None = None,
    target: tuple[float, float, float] = TABLE4_PASSIVE,
    rel_tol: float = 2e-3,
    max_iter: int = 8,
    tables: tuple[str, ...] = ("table4", "table3"),
    target_table3: tuple[float, float, float] = TABLE3_PASSIVE,
) -> CalibrationResult:
    """Fit J_p, J_r and the strut orifice area to the passive rows of Tables 4 and 3.

    Parameters
    ----------
    n_seeds
        Number of road realisations (seeds ``0 .. n_seeds-1`` unless ``seeds`` is given).
    duration_s
        Length of each run [s] (Table 4: 50 s).
    seeds
        Explicit road seeds.
    start
        Starting plant (default: the current ``paper`` preset).
    target
        Target mean RMS body [m/s^2], pitch, roll [rad/s^2].
    rel_tol
        Stop when every metric is within this relative error of its target [-]. One 50 s
        road scatters by a few per cent in RMS, so tighter than ~1e-3 only fits the chosen
        seeds.
    max_iter
        Newton iterations at most.
    tables
        ``("table4", "table3")`` (default): the joint least-squares fit of the six figures
        (``docs/studies.md``; ``rel_tol`` and ``max_iter`` do not apply).
        ``("table4",)``: Table 4's three figures exactly, by the Newton iteration.
    target_table3
        Target obstacle ptp body [m/s^2], pitch, roll [rad/s^2] of the joint fit.

    Returns
    -------
    CalibrationResult
        The fitted plant; ``print(result)`` shows the values for ``params.py``.

    Raises
    ------
    SimulationError
        If the Newton iteration does not reach ``rel_tol`` in ``max_iter`` steps, or the
        joint fit does not converge.
    ParameterError
        ``tables`` is neither of the two above.
    """
    plant = start if start is not None else get_preset("paper")
    use_seeds = tuple(range(n_seeds)) if seeds is None else tuple(int(s) for s in seeds)
    roads = class_d_roads(plant, use_seeds, duration_s=duration_s)
    if tuple(tables) == ("table4", "table3"):
        return _joint_fit(plant, roads, use_seeds, target, target_table3)
    if tuple(tables) != ("table4",):
        raise ParameterError(
            f"calibrate_paper_preset: tables = {tables!r}; valid: ('table4', 'table3') "
            "(the joint fit) or ('table4',)"
        )
    tgt = np.log(np.asarray(target, dtype=float))
    theta = np.log(
        [
            plant.sprayer.pitch_inertia_kgm2,
            plant.sprayer.roll_inertia_kgm2,
            plant.hps.orifice_area_m2,
        ]
    )
    history: list[dict[str, float]] = []

    def metrics(th: np.ndarray) -> np.ndarray:
        out: np.ndarray = np.log(np.asarray(mean_rms(_with(plant, th), roads)))
        return out

    step = 0.05  # finite-difference step in log parameter (5 %)
    m = metrics(theta)
    for it in range(max_iter + 1):
        history.append(
            {
                "iteration": float(it),
                **{p: float(v) for p, v in zip(PARAMETERS, np.exp(theta), strict=True)},
                **{s: float(v) for s, v in zip(BODY_SIGNALS, np.exp(m), strict=True)},
            }
        )
        if np.all(np.abs(np.exp(m - tgt) - 1.0) < rel_tol):
            fitted = _with(plant, theta)
            return CalibrationResult(
                plant=fitted,
                fitted=dict(zip(PARAMETERS, (float(v) for v in np.exp(theta)), strict=True)),
                achieved=tuple(float(v) for v in np.exp(m)),  # type: ignore[arg-type]
                target=tuple(float(v) for v in target),  # type: ignore[arg-type]
                seeds=use_seeds,
                iterations=it,
                history=history,
            )
        if it == max_iter:
            break

        def perturb(th: np.ndarray, j: int) -> float:
            th[j] += step
            return step

        jac = forward_jacobian(metrics, theta, m, perturb)
        delta = np.linalg.solve(jac, tgt - m)
        delta = np.clip(delta, -0.5, 0.5)  # at most a factor e^0.5 per step
        theta = theta + delta
        m = metrics(theta)
    raise SimulationError(
        f"calibrate_paper_preset: no fit within {rel_tol:.1%} after {max_iter} iterations "
        f"(last RMS {np.exp(m).round(3).tolist()} against {list(target)}); raise max_iter "
        f"or relax rel_tol"
    )


def obstacle_ptp(plant: PlantParams) -> tuple[float, float, float]:
    """Passive ptp over the first 10 s of Table 3's obstacle run: body [m/s^2], pitch, roll
    [rad/s^2]."""
    r = simulate(plant, table3_inputs("obstacle", wheelbase_m=plant.sprayer.wheelbase_m))
    v = [r.ptp(s, 0.0, 10.0) for s in BODY_SIGNALS]
    return (float(v[0]), float(v[1]), float(v[2]))


def _joint_fit(
    plant: PlantParams,
    roads: list[WheelInputs],
    seeds: tuple[int, ...],
    target: tuple[float, float, float],
    target3: tuple[float, float, float],
) -> CalibrationResult:
    """Least squares on the log errors of the Table 4 (``target``) and Table 3
    (``target3``) figures."""
    tgt = np.log(np.concatenate([np.asarray(target, dtype=float), np.asarray(target3)]))
    history: list[dict[str, float]] = []

    def residuals(th: np.ndarray) -> np.ndarray:
        p = _with(plant, th)
        m = np.concatenate([mean_rms(p, roads), obstacle_ptp(p)])
        history.append(
            {
                "iteration": float(len(history)),
                **{k: float(v) for k, v in zip(PARAMETERS, np.exp(th), strict=True)},
                **{f"table4_{s}": float(v) for s, v in zip(BODY_SIGNALS, m[:3], strict=True)},
                **{f"table3_{s}": float(v) for s, v in zip(BODY_SIGNALS, m[3:], strict=True)},
            }
        )
        out: np.ndarray = np.log(m) - tgt
        return out

    theta0 = np.log(
        [
            plant.sprayer.pitch_inertia_kgm2,
            plant.sprayer.roll_inertia_kgm2,
            plant.hps.orifice_area_m2,
        ]
    )
    sol = scipy.optimize.least_squares(residuals, theta0, diff_step=0.02, xtol=1e-6)
    if not sol.success:
        raise SimulationError(f"calibrate_paper_preset (joint fit): {sol.message}")
    fitted = _with(plant, sol.x)
    got = np.exp(sol.fun + tgt)
    return CalibrationResult(
        plant=fitted,
        fitted=dict(zip(PARAMETERS, (float(v) for v in np.exp(sol.x)), strict=True)),
        achieved=(float(got[0]), float(got[1]), float(got[2])),
        target=(float(target[0]), float(target[1]), float(target[2])),
        seeds=seeds,
        iterations=int(sol.nfev),
        history=history,
        achieved_table3=(float(got[3]), float(got[4]), float(got[5])),
        target_table3=(float(target3[0]), float(target3[1]), float(target3[2])),
    )


def obstacle_check(plant: PlantParams | None = None) -> pd.DataFrame:
    """Passive ptp over the first 10 s of a 20 s run for every obstacle reading, against
    Table 3 (rows: obstacle presets; columns: ptp and relative error per signal)."""
    p = plant if plant is not None else get_preset("paper")
    rows = []
    for name, spec in OBSTACLE_PRESETS.items():
        w = obstacle_inputs(spec, spec.nominal_speed_mps, 20.0, wheelbase_m=p.sprayer.wheelbase_m)
        r = simulate(p, w)
        row: dict[str, float | str] = {"obstacle": name, "speed_mps": spec.nominal_speed_mps}
        for s, t in zip(BODY_SIGNALS, TABLE3_PASSIVE, strict=True):
            v = r.ptp(s, 0.0, 10.0)
            row[f"{s}_ptp"] = v
            row[f"{s}_err"] = v / t - 1.0
        rows.append(row)
    return pd.DataFrame(rows).set_index("obstacle")
