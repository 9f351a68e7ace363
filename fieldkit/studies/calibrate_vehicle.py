"""Calibrate the field vehicle and its section to Table 6's passive and AFSA-BP&T-S rows.

:func:`calibrate_field_vehicle` fits unpublished magnitudes to Table 6's six figures: the
section's random roughness Gd(n0), its wheel-track corrugation RMS and left/right
correlation, and the field effects the design model leaves out that the plan switches on
among :data:`FITTED_EFFECTS` (pump shortfall, valve latency, tyre stiffness, valve
deadband), so that the passive runs' mean RMS and AFSA-BP&T-S's mean improvement match
Table 6 together. The corrugation's wavelength is one of the wheelbase's harmonics
``wheelbase / k`` (:data:`CORRUGATION_HARMONICS`), at which the rear wheels repeat what the
front ones did (the pitch null Table 6's passive pitch/body ratio asks for); it is a
discrete unknown, so each harmonic gets its own continuous fit and the one that misses
least is kept.
Every effect stays inside its stated physical range (:data:`fieldkit.plant.field.EFFECTS`):
a bounded least-squares fit (``scipy.optimize.least_squares``, trust region reflective) on
the mean true RMS of the plan's runs, simulated as the campaign drives them with common
random numbers. The payload and the seal friction stay at the plan's stated (assumed)
values: they act on the passive runs as much as on the active ones, and six figures cannot
separate them from the section. The
controllers are never retuned: they are the design model's. ``fieldkit campaign
calibrate`` runs it; the fit and its outcome: ``docs/field.md``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy.optimize import least_squares

from fieldkit.campaign.plan import CampaignPlan, default_plan
from fieldkit.campaign.runs import plan_runs, simulate_run
from fieldkit.core.errors import ParameterError
from fieldkit.core.paper import TABLE6
from fieldkit.core.signals import BODY_SIGNALS
from fieldkit.plant.field import effect_info
from fieldkit.plant.params import get_preset

ACTIVE = "afsa-bp-ts"
"""The controller whose Table 6 row is the active target."""
FITTED_EFFECTS: tuple[str, ...] = (
    "pump_shortfall",
    "valve_latency",
    "tyre_stiffness",
    "valve_deadband",
)
"""Effects the calibration may fit to the active row: those of them the plan switches on."""


def fitted_effects(plan: CampaignPlan) -> tuple[str, ...]:
    """The effects of :data:`FITTED_EFFECTS` that ``plan`` switches on, in that order."""
    return tuple(n for n in FITTED_EFFECTS if n in plan.field_vehicle.on)


CORRUGATION_HARMONICS: tuple[int, ...] = (1, 2, 3, 4)
"""Harmonics k of the corrugation's wavelength ``wheelbase / k`` [m] the calibration tries
(4.6, 2.3, 1.53 and 1.15 m on the paper sprayer: 0.9-3.6 Hz at 15 km/h, the band of the
body modes a track's corrugation prints at)."""
SECTION_PARAMETERS: tuple[str, str, str] = (
    "roughness_gd_n0_m3",
    "corrugation_rms_m",
    "corrugation_left_right_correlation",
)
"""Section parameters fitted to the passive row."""
_CORR_LIMIT = 0.98
"""The fitted left/right correlation stays inside +-0.98."""
_SCALE = {
    "pump_shortfall": 1.0,
    "valve_latency": 0.01,
    "tyre_stiffness": 1.0,
    "valve_deadband": 0.1,
}
"""Unit of each effect's unknown in the solver [effect unit]: every unknown is O(1)."""
PASSIVE_TOLERANCE = 0.02
"""Relative passive RMS error that weighs as much as one point of improvement [-]."""


def _targets() -> tuple[np.ndarray, np.ndarray]:
    passive = np.array(TABLE6.row("passive"))
    active = np.array([TABLE6.improvement_pct[ACTIVE][s] for s in BODY_SIGNALS])
    return passive, active


def _with(plan: CampaignPlan, x: np.ndarray, names: tuple[str, ...]) -> CampaignPlan:
    """``plan`` with the unknowns ``x`` (log Gd, log corrugation RMS, correlation, then the
    scaled effects) applied and the fitted effects switched on."""
    sec = plan.section
    cor = dataclasses.replace(
        sec.corrugation,
        rms_m=float(math.exp(x[1])),
        left_right_correlation=float(np.clip(x[2], -_CORR_LIMIT, _CORR_LIMIT)),
    )
    new_sec = dataclasses.replace(sec, roughness_gd_n0_m3=float(math.exp(x[0])), corrugation=cor)
    fv = plan.field_vehicle
    changes: dict[str, float] = {}
    for j, name in enumerate(names):
        lo, hi = effect_info(name).range
        changes[effect_info(name).attribute] = float(np.clip(x[3 + j] * _SCALE[name], lo, hi))
    new_fv = dataclasses.replace(fv, **changes)  # type: ignore[arg-type]
    return dataclasses.replace(plan, section=new_sec, field_vehicle=new_fv)


def mean_rms(plan: CampaignPlan, controller: str, n_runs: int) -> np.ndarray:
    """Mean true RMS body [m/s^2], pitch, roll [rad/s^2] of the first ``n_runs`` fault-free
    runs of ``controller``."""
    specs = [s for s in plan_runs(plan) if s.controller == controller and not s.faults]
    if not specs:
        raise ParameterError(f"{plan.source}: the plan has no fault-free {controller} run")
    return np.asarray(np.mean([simulate_run(plan, s).rms() for s in specs[:n_runs]], axis=0))


@dataclass(frozen=True)
class VehicleCalibration:
    """Outcome of :func:`calibrate_field_vehicle`."""

    plan: CampaignPlan
    """The plan with the fitted section and field vehicle."""
    fitted: dict[str, float]
    """Fitted magnitudes by name [SI units]."""
    ranges: dict[str, tuple[float, float]]
    """Physical range of each fitted magnitude [its unit] (the section's: not bounded)."""
    passive: tuple[float, float, float]
    """Mean passive RMS achieved: body [m/s^2], pitch, roll [rad/s^2]."""
    passive_target: tuple[float, float, float]
    """Table 6's passive row."""
    improvement: tuple[float, float, float]
    """AFSA-BP&T-S improvement achieved, body, pitch, roll [%]."""
    improvement_target: tuple[float, float, float]
    """Table 6's AFSA-BP&T-S row [%]."""
    n_runs: int
    """Runs of each controller averaged."""
    tolerance_points: float
    """Largest miss of an active figure the fit accepts [points] (passive: 5 %)."""
    evaluations: int
    """Objective evaluations made, the Jacobians' included."""
    history: list[dict[str, float]] = field(default_factory=list)
    """Harmonic, unknowns and figures at every evaluation of every harmonic's fit."""
    harmonic: int = 3
    """Harmonic k of the wheelbase the corrugation's wavelength is (``wheelbase / k``)."""
    harmonic_costs: dict[int, float] = field(default_factory=dict)
    """Least-squares cost (half the sum of squared residuals) of each harmonic's best fit."""

    @property
    def misses(self) -> list[str]:
        """The figures outside the tolerance, e.g. ``"AFSA-BP&T-S roll +9.1 points"``."""
        out = []
        for s, v, t in zip(BODY_SIGNALS, self.passive, self.passive_target, strict=False):
            if abs(v / t - 1.0) > 0.05:
                out.append(f"passive {s} {v / t - 1.0:+.1%}")
        for s, v, t in zip(BODY_SIGNALS, self.improvement, self.improvement_target, strict=False):
            if abs(v - t) > self.tolerance_points:
                out.append(f"AFSA-BP&T-S {s} {v - t:+.1f} points")
        return out

    def to_pandas(self) -> pd.DataFrame:
        """The evaluation history as a table."""
        return pd.DataFrame(self.history)

    def toml_lines(self) -> str:
        """The fitted values as the plan's TOML lines."""
        f = self.fitted
        return (
            f"[section]\nroughness_gd_n0_m3 = {f['roughness_gd_n0_m3']!r}\n"
            f"[section.corrugation]\nwavelength_m = {f['corrugation_wavelength_m']!r}\n"
            f"rms_m = {f['corrugation_rms_m']!r}\n"
            f"left_right_correlation = {f['corrugation_left_right_correlation']!r}\n"
            "[field_vehicle]\n"
            + "\n".join(f"{effect_info(n).attribute} = {f[n]!r}" for n in FITTED_EFFECTS if n in f)
        )

    def __str__(self) -> str:
        p, pt = self.passive, self.passive_target
        a, at = self.improvement, self.improvement_target
        lines = [
            (
                f"field vehicle calibration ({self.n_runs} runs per controller, "
                f"{self.evaluations} evaluations)"
            ),
            "  passive RMS body/pitch/roll = "
            + " / ".join(f"{v:.3f}" for v in p)
            + " (Table 6: "
            + " / ".join(f"{v:g}" for v in pt)
            + "; error "
            + " / ".join(f"{v / t - 1.0:+.1%}" for v, t in zip(p, pt, strict=True))
            + ")",
            "  AFSA-BP&T-S improvement body/pitch/roll = "
            + " / ".join(f"{v:.1f}" for v in a)
            + " % (Table 6: "
            + " / ".join(f"{v:g}" for v in at)
            + " %; "
            + " / ".join(f"{v - t:+.1f}" for v, t in zip(a, at, strict=True))
            + " points)",
            "  corrugation wavelength: wheelbase / k, least-squares cost by k: "
            + ", ".join(
                f"{k}: {c:.3g}" + (" (kept)" if k == self.harmonic else "")
                for k, c in sorted(self.harmonic_costs.items())
            ),
            "  fitted magnitudes (physical range):",
        ]
        for name, value in self.fitted.items():
            lo, hi = self.ranges.get(name, (-math.inf, math.inf))
            unit = effect_info(name).unit if name in FITTED_EFFECTS else ""
            rng = f"[{lo:g}, {hi:g}] {unit}" if math.isfinite(lo) else "unbounded"
            lines.append(f"    {name} = {value:.6g} {unit} (range {rng})")
        return "\n".join(lines + [f"  {line}" for line in self.toml_lines().splitlines()])


def calibrate_field_vehicle(
    plan: CampaignPlan | None = None,
    *,
    n_runs: int = 4,
    max_evaluations: int = 80,
    tolerance_points: float = 3.0,
    harmonics: tuple[int, ...] = CORRUGATION_HARMONICS,
) -> VehicleCalibration:
    """Fit the section and the valve-side field effects to Table 6's passive and
    AFSA-BP&T-S rows (module docstring).

    Parameters
    ----------
    plan
        Starting plan (default: the shipped ``paper-field`` plan); its other field effects
        (payload, seal friction) stay as stated.
    n_runs
        Fault-free runs of each controller averaged, with common random numbers.
    max_evaluations
        The solver's evaluations of the objective at most, not counting its
        finite-difference Jacobians (one evaluation per unknown each); each evaluation
        simulates ``2 n_runs`` runs.
    tolerance_points
        The fit must reach every active figure within this many points and every
        passive figure within 5 % [points].
    harmonics
        Harmonics k of the corrugation's wavelength ``wheelbase / k`` tried, one fit each
        (:data:`CORRUGATION_HARMONICS`); the fit of least cost is returned.

    Returns
    -------
    VehicleCalibration
        The best fit inside the ranges; ``misses`` lists the figures it leaves outside the
        tolerance (the physics may not reach every figure: that is a finding, not tuned
        away).
    """
    base = plan if plan is not None else default_plan()
    if n_runs < 1:
        raise ParameterError(f"calibrate_field_vehicle: n_runs = {n_runs} must be >= 1")
    if ACTIVE not in base.runs.controllers or "passive" not in base.runs.controllers:
        raise ParameterError(
            f"{base.source}: [runs] controllers must include 'passive' and {ACTIVE!r} to "
            "calibrate against Table 6"
        )
    if not harmonics or any(int(k) != k or k < 1 for k in harmonics):
        raise ParameterError(
            f"calibrate_field_vehicle: harmonics = {harmonics!r}; give whole numbers >= 1 "
            "(the corrugation's wavelength is wheelbase / k)"
        )
    wheelbase = get_preset(base.sprayer.preset).sprayer.wheelbase_m
    fits = []
    for k in sorted(set(harmonics)):
        sec = base.section
        cor = dataclasses.replace(sec.corrugation, wavelength_m=wheelbase / k)
        trial = dataclasses.replace(base, section=dataclasses.replace(sec, corrugation=cor))
        fits.append(_calibrate(trial, base, k, n_runs, max_evaluations, tolerance_points))
    best = min(fits, key=lambda c: c.harmonic_costs[c.harmonic])
    costs = {c.harmonic: c.harmonic_costs[c.harmonic] for c in fits}
    return dataclasses.replace(
        best,
        harmonic_costs=costs,
        evaluations=sum(c.evaluations for c in fits),
        history=[row for c in fits for row in c.history],
    )


def _calibrate(
    start: CampaignPlan,
    base: CampaignPlan,
    harmonic: int,
    n_runs: int,
    max_evaluations: int,
    tolerance_points: float,
) -> VehicleCalibration:
    """One continuous fit of :func:`calibrate_field_vehicle` from ``start`` (the plan with
    the corrugation at ``wheelbase / harmonic``); ``base`` gives the runs and faults of
    the returned plan."""
    p = start.with_runs(max(start.runs.runs_per_controller, n_runs + len(start.faults)))
    sec, fv = p.section, p.field_vehicle
    x0 = [
        math.log(sec.roughness_gd_n0_m3),
        math.log(max(sec.corrugation.rms_m, 1e-4)),
        float(np.clip(sec.corrugation.left_right_correlation, -0.9, 0.9)),
    ]
    lo = [-math.inf, -math.inf, -_CORR_LIMIT]
    hi = [math.inf, math.inf, _CORR_LIMIT]
    names = fitted_effects(p)
    if not names:
        raise ParameterError(
            f"{start.source}: [field_vehicle] on switches none of {', '.join(FITTED_EFFECTS)} "
            "on; the calibration fits those of them the plan switches on"
        )
    for name in names:
        info = effect_info(name)
        r_lo, r_hi = info.range
        now = float(getattr(fv, info.attribute))
        mid = r_lo + 0.3 * (r_hi - r_lo)
        x0.append((now if now > r_lo else mid) / _SCALE[name])
        lo.append(r_lo / _SCALE[name])
        hi.append(r_hi / _SCALE[name])
    passive_t, active_t = _targets()
    history: list[dict[str, float]] = []
    cache: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}

    def figures(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        key = np.asarray(x, dtype=np.float64).tobytes()
        if key not in cache:
            trial = _with(p, x, names)
            rp = mean_rms(trial, "passive", n_runs)
            ra = mean_rms(trial, ACTIVE, n_runs)
            imp = 100.0 * (1.0 - ra / rp)
            cache[key] = (rp, imp)
            row = {"harmonic": float(harmonic)} | {f"x{j}": float(v) for j, v in enumerate(x)}
            row |= {f"passive_{s}": float(v) for s, v in zip(BODY_SIGNALS, rp, strict=False)}
            row |= {f"improvement_{s}": float(v) for s, v in zip(BODY_SIGNALS, imp, strict=False)}
            history.append(row)
        return cache[key]

    def residual(x: np.ndarray) -> np.ndarray:
        rp, imp = figures(x)
        return np.concatenate([np.log(rp / passive_t) / PASSIVE_TOLERANCE, imp - active_t])

    sol = least_squares(
        residual,
        np.asarray(x0),
        bounds=(np.asarray(lo), np.asarray(hi)),
        diff_step=0.05,
        x_scale=1.0,
        max_nfev=max_evaluations,
        xtol=1e-4,
        ftol=1e-4,
    )
    best = _with(p, sol.x, names)
    rp, imp = figures(sol.x)
    fitted = {
        "corrugation_wavelength_m": best.section.corrugation.wavelength_m,
        "roughness_gd_n0_m3": best.section.roughness_gd_n0_m3,
        "corrugation_rms_m": best.section.corrugation.rms_m,
        "corrugation_left_right_correlation": best.section.corrugation.left_right_correlation,
    }
    ranges: dict[str, tuple[float, float]] = {}
    for name in names:
        info = effect_info(name)
        fitted[name] = float(getattr(best.field_vehicle, info.attribute))
        ranges[name] = info.range
    return VehicleCalibration(
        plan=dataclasses.replace(best, runs=base.runs, faults=base.faults),
        fitted=fitted,
        ranges=ranges,
        passive=(float(rp[0]), float(rp[1]), float(rp[2])),
        passive_target=(float(passive_t[0]), float(passive_t[1]), float(passive_t[2])),
        improvement=(float(imp[0]), float(imp[1]), float(imp[2])),
        improvement_target=(float(active_t[0]), float(active_t[1]), float(active_t[2])),
        n_runs=n_runs,
        tolerance_points=tolerance_points,
        evaluations=len(history),
        history=history,
        harmonic=harmonic,
        harmonic_costs={harmonic: float(sol.cost)},
    )
