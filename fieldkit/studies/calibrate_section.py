"""Calibrate the field section's unpublished parameters to Table 6's passive row.

:func:`calibrate_field_section` fits the random surface's Gd(n0), the wheel-track
corrugation's RMS and its left/right correlation so that the mean true RMS of the plan's
passive runs, simulated as the campaign drives them with common random numbers, matches
Table 6 (``fieldkit campaign calibrate``; ``print(result)`` shows the TOML lines to paste).
The section model is :mod:`fieldkit.campaign.section`; the fit: ``docs/studies.md``
("Calibration of the field section")."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from fieldkit.campaign.plan import CampaignPlan, default_plan
from fieldkit.campaign.runs import plan_runs, simulate_run
from fieldkit.core.errors import CalibrationError, ParameterError
from fieldkit.core.paper import TABLE6_PASSIVE
from fieldkit.core.signals import BODY_SIGNALS
from fieldkit.studies.calibrate_plant import FitOutcome, forward_jacobian

PARAMETERS: tuple[str, str, str] = (
    "roughness_gd_n0_m3",
    "corrugation_rms_m",
    "corrugation_left_right_correlation",
)
"""Fitted parameters, in the order of the Newton iteration's unknowns."""
_CORR_LIMIT = 0.98
"""The fitted correlation is kept inside +-0.98 (a fully correlated pair is a limit)."""


def _with(plan: CampaignPlan, theta: np.ndarray) -> CampaignPlan:
    sec = plan.section
    cor = dataclasses.replace(
        sec.corrugation,
        rms_m=float(math.exp(theta[1])),
        left_right_correlation=float(np.clip(theta[2], -_CORR_LIMIT, _CORR_LIMIT)),
    )
    new = dataclasses.replace(sec, roughness_gd_n0_m3=float(math.exp(theta[0])), corrugation=cor)
    return dataclasses.replace(plan, section=new)


def passive_rms(plan: CampaignPlan, n_runs: int) -> tuple[float, float, float]:
    """Mean true RMS body [m/s^2], pitch, roll [rad/s^2] of the plan's first ``n_runs``
    passive runs (faulty runs excluded)."""
    specs = [s for s in plan_runs(plan) if s.controller == "passive" and not s.faults]
    if not specs:
        raise ParameterError(f"{plan.source}: the plan has no fault-free passive run")
    vals = np.array([simulate_run(plan, s).rms() for s in specs[:n_runs]])
    m = vals.mean(axis=0)
    return (float(m[0]), float(m[1]), float(m[2]))


@dataclass(frozen=True, kw_only=True)
class FieldCalibration(FitOutcome):
    """Outcome of :func:`calibrate_field_section`: ``fitted`` holds Gd(n0) [m^3], the
    corrugation RMS [m] and the left/right correlation [-], ``target`` Table 6's passive
    RMS, ``iterations`` the Newton iterations."""

    plan: CampaignPlan
    """The plan with the fitted section."""
    n_runs: int
    """Passive runs averaged."""

    @property
    def relative_error(self) -> tuple[float, float, float]:
        """(achieved - target) / target for body, pitch, roll [-]."""
        e = np.asarray(self.achieved) / np.asarray(self.target) - 1.0
        return (float(e[0]), float(e[1]), float(e[2]))

    def toml_lines(self) -> str:
        """The fitted values as the plan's TOML lines."""
        f = self.fitted
        return (
            f"[section]\nroughness_gd_n0_m3 = {f['roughness_gd_n0_m3']!r}\n"
            f"[section.corrugation]\nrms_m = {f['corrugation_rms_m']!r}\n"
            f"left_right_correlation = {f['corrugation_left_right_correlation']!r}"
        )

    def __str__(self) -> str:
        e, a, t = self.relative_error, self.achieved, self.target
        return (
            f"field section calibration ({self.n_runs} passive runs, {self.iterations} "
            f"iterations)\n"
            f"  RMS body/pitch/roll = {a[0]:.3f} / {a[1]:.3f} / {a[2]:.3f} (target {t[0]} / "
            f"{t[1]} / {t[2]}; error {e[0]:+.1%} / {e[1]:+.1%} / {e[2]:+.1%})\n"
            + "\n".join(f"  {line}" for line in self.toml_lines().splitlines())
        )


def calibrate_field_section(
    plan: CampaignPlan | None = None,
    *,
    n_runs: int = 8,
    target: tuple[float, float, float] = TABLE6_PASSIVE,
    rel_tol: float = 0.01,
    max_iter: int = 8,
) -> FieldCalibration:
    """Fit the section's roughness, corrugation RMS and left/right correlation so that the
    mean true RMS of the plan's passive runs matches ``target``.

    Parameters
    ----------
    plan
        Starting plan (default: the shipped ``paper-field`` plan); its campaign seed fixes
        the passive runs' draws, its section seed the surface.
    n_runs
        Passive runs averaged (the first ``n_runs`` fault-free ones). Runs over one section
        scatter by a few per cent, so 8 runs pin the mean to ~1 %.
    target
        Mean RMS body [m/s^2], pitch, roll [rad/s^2] (Table 6 passive).
    rel_tol
        Stop when every metric is within this relative error [-].
    max_iter
        Newton iterations at most.

    Raises
    ------
    CalibrationError
        No fit within ``rel_tol`` after ``max_iter`` iterations.
    """
    base = plan if plan is not None else default_plan()
    p = base
    if n_runs < 1:
        raise ParameterError(f"calibrate_field_section: n_runs = {n_runs} must be >= 1")
    p = p.with_runs(max(p.runs.runs_per_controller, n_runs + len(p.faults)))
    sec = p.section
    theta = np.array([
        math.log(sec.roughness_gd_n0_m3),
        math.log(max(sec.corrugation.rms_m, 1e-4)),
        float(np.clip(sec.corrugation.left_right_correlation, -_CORR_LIMIT, _CORR_LIMIT)),
    ])  # fmt: skip
    tgt = np.log(np.asarray(target, dtype=float))

    def metrics(th: np.ndarray) -> np.ndarray:
        return np.asarray(np.log(np.asarray(passive_rms(_with(p, th), n_runs))))

    steps = np.array([0.05, 0.05, 0.05])  # log Gd, log rms, correlation
    history: list[dict[str, float]] = []
    m = metrics(theta)
    for it in range(max_iter + 1):
        history.append({
            "iteration": float(it),
            "roughness_gd_n0_m3": math.exp(theta[0]), "corrugation_rms_m": math.exp(theta[1]),
            "corrugation_left_right_correlation": float(theta[2]),
            **{s: float(v) for s, v in zip(BODY_SIGNALS, np.exp(m), strict=True)},
        })  # fmt: skip
        if np.all(np.abs(np.exp(m - tgt) - 1.0) < rel_tol):
            fitted_plan = _with(p, theta)
            fsec = fitted_plan.section
            return FieldCalibration(
                plan=dataclasses.replace(fitted_plan, runs=base.runs, faults=base.faults),
                fitted={
                    "roughness_gd_n0_m3": fsec.roughness_gd_n0_m3,
                    "corrugation_rms_m": fsec.corrugation.rms_m,
                    "corrugation_left_right_correlation": fsec.corrugation.left_right_correlation,
                },
                achieved=(float(np.exp(m[0])), float(np.exp(m[1])), float(np.exp(m[2]))),
                target=(float(target[0]), float(target[1]), float(target[2])),
                n_runs=n_runs,
                iterations=it,
                history=history,
            )
        if it == max_iter:
            break

        def perturb(th: np.ndarray, j: int, base: np.ndarray = theta) -> float:
            th[j] += steps[j] if th[j] + steps[j] <= _CORR_LIMIT or j < 2 else -steps[j]
            return float(th[j] - base[j])

        jac = forward_jacobian(metrics, theta, m, perturb)
        try:
            delta = np.linalg.solve(jac, tgt - m)
        except np.linalg.LinAlgError as err:
            raise CalibrationError(
                f"calibrate_field_section: singular Jacobian at iterate {it} ({err}); the "
                "section parameters do not move the RMS independently"
            ) from err
        delta = np.clip(delta, -0.5, 0.5)  # at most a factor e^0.5 (or 0.5 in correlation)
        theta = theta + delta
        theta[2] = float(np.clip(theta[2], -_CORR_LIMIT, _CORR_LIMIT))
        m = metrics(theta)
    raise CalibrationError(
        f"calibrate_field_section: no fit within {rel_tol:.1%} after {max_iter} iterations "
        f"(last RMS {np.exp(m).round(3).tolist()} against {list(target)}); raise max_iter, "
        "relax rel_tol or change the section model"
    )
