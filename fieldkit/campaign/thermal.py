"""Oil heating over a campaign, and what the oil temperature changes in the plant.

The oil, tank and lines are one lumped heat capacity C [J/K] heated at a constant P [W]
per trial phase (run, drive back, rest, controller change) and cooled by G (T - T_amb)
[W], so the temperature relaxes exponentially with tau = C / G [s] (:func:`relax`); the
schedule is computed in closed form before any run (:func:`schedule`). At a temperature
[degC], :func:`plant_at_temperature` scales the accumulator precharge (ideal gas), the oil
density and the viscosity of Eq. (1) from the preset's reference. The model and the
scalings: ``docs/campaign.md``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from fieldkit.campaign.plan import CampaignPlan, ThermalPlan
from fieldkit.core.errors import ParameterError
from fieldkit.plant.params import PlantParams

ABSOLUTE_ZERO_DEGC = -273.15
"""0 K in degC."""
OIL_EXPANSION_PER_K = 7.0e-4
"""Volumetric thermal expansion of mineral hydraulic oil [1/K]."""
VISCOSITY_COEFF_PER_K = math.log(46.0 / 6.8) / 60.0
"""Exponential viscosity-temperature coefficient b [1/K] of ISO VG 46 oil (46 mm^2/s at
40 degC, 6.8 mm^2/s at 100 degC; Reynolds' exponential law through the two points)."""


def heat_of(plan: ThermalPlan, controller: str) -> float:
    """Heat flow into the oil while driving a run with ``controller`` [W]."""
    return plan.heat_passive_w if controller == "passive" else plan.heat_active_w


def relax(plan: ThermalPlan, start_degc: float, heat_w: float, duration_s: float) -> float:
    """Oil temperature [degC] after ``duration_s`` [s] at heat flow ``heat_w`` [W]."""
    return float(temperature_curve(plan, start_degc, heat_w, np.array([duration_s]))[0])


def temperature_curve(
    plan: ThermalPlan, start_degc: float, heat_w: float, t_s: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Oil temperature [degC] at times ``t_s`` [s] into a phase of constant heat flow."""
    t_eq = plan.ambient_degc + heat_w / plan.conductance_w_per_k
    tau = plan.capacity_j_per_k / plan.conductance_w_per_k
    return np.asarray(t_eq + (start_degc - t_eq) * np.exp(-np.asarray(t_s, dtype=float) / tau))


@dataclass(frozen=True)
class RunSlot:
    """When a run is driven and how warm the oil is."""

    controller: str
    """Controller name."""
    index: int
    """Run index within the controller's series."""
    sequence: int
    """Position in the trial order, from 0."""
    start_s: float
    """Start of the logged window after the campaign's start [s]."""
    oil_start_degc: float
    """Oil temperature at the start of the logged window [degC]."""
    oil_end_degc: float
    """Oil temperature at its end [degC]."""
    heat_w: float
    """Heat flow into the oil during the run [W]."""

    @property
    def oil_mean_degc(self) -> float:
        """Mean oil temperature over the run [degC] (the plant is evaluated at it)."""
        return 0.5 * (self.oil_start_degc + self.oil_end_degc)


def trial_order(plan: CampaignPlan) -> list[tuple[str, int]]:
    """(controller, index) of every run in the order they are driven."""
    ctrls, n = plan.runs.controllers, plan.runs.runs_per_controller
    if plan.campaign.order == "blocked":
        return [(c, i) for c in ctrls for i in range(n)]
    return [(c, i) for i in range(n) for c in ctrls]


def schedule(plan: CampaignPlan) -> list[RunSlot]:
    """Start time and oil temperature of every run, in trial order.

    Before each run the machine drives its lead-in (at the run's heat flow); after it, it
    drives back (``return_s``) and rests (``rest_s``); a change of controller adds
    ``controller_change_s`` of rest.
    """
    th, r = plan.thermal, plan.runs
    temp = th.start_degc
    clock = 0.0
    slots: list[RunSlot] = []
    previous: str | None = None
    for seq, (ctrl, idx) in enumerate(trial_order(plan)):
        if previous is not None:
            temp = relax(th, temp, th.heat_return_w, r.return_s)
            temp = relax(th, temp, th.heat_rest_w, r.rest_s)
            clock += r.return_s + r.rest_s
            if ctrl != previous:
                temp = relax(th, temp, th.heat_rest_w, r.controller_change_s)
                clock += r.controller_change_s
        heat = heat_of(th, ctrl)
        temp = relax(th, temp, heat, r.lead_in_s)
        clock += r.lead_in_s
        end = relax(th, temp, heat, r.duration_s)
        slots.append(RunSlot(ctrl, idx, seq, clock, temp, end, heat))
        clock += r.duration_s
        temp = end
        previous = ctrl
    return slots


def plant_at_temperature(
    plant: PlantParams, temperature_degc: float, reference_degc: float = 40.0
) -> PlantParams:
    """The plant with its oil and gas at ``temperature_degc`` (scalings: ``docs/campaign.md``).

    Raises
    ------
    ParameterError
        A temperature at or below absolute zero, or one where the density model breaks.
    """
    if not (temperature_degc > ABSOLUTE_ZERO_DEGC and reference_degc > ABSOLUTE_ZERO_DEGC):
        raise ParameterError(
            f"oil temperature {temperature_degc!r} degC / reference {reference_degc!r} degC "
            "must be above absolute zero"
        )
    d = temperature_degc - reference_degc
    if not 1.0 + OIL_EXPANSION_PER_K * d > 0.5:
        raise ParameterError(f"oil temperature {temperature_degc} degC is outside the oil model")
    hps = plant.hps
    gas = (temperature_degc - ABSOLUTE_ZERO_DEGC) / (reference_degc - ABSOLUTE_ZERO_DEGC)
    new = dataclasses.replace(
        hps,
        gas_pressure_pa=hps.gas_pressure_pa * gas,
        oil_density_kgpm3=hps.oil_density_kgpm3 / (1.0 + OIL_EXPANSION_PER_K * d),
        reynolds_number=hps.reynolds_number * math.exp(VISCOSITY_COEFF_PER_K * d),
    )
    return plant.with_(hps=new, name=f"{plant.name}@{temperature_degc:.1f}degC")
