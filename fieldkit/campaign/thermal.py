"""Oil heating over a campaign, and what the oil temperature changes in the plant.

Thermal model
-------------
The oil, tank and lines are one lumped heat capacity ``C`` [J/K] that receives a heat flow
``P`` [W] and rejects ``G (T - T_amb)`` [W] (tank walls, cooler)::

    C dT/dt = P - G (T - T_amb)   =>   T(t) = T_eq + (T_0 - T_eq) exp(-t / tau),
    T_eq = T_amb + P / G,  tau = C / G

``P`` is constant within each phase of the trial: a run (passive: pump standby and the
struts' damping; active: plus the proportional valves throttling the pump flow), the drive
back to the start, the 60 s rest, the pause when the controller is changed. The paper rests
60 s after each run "to minimise the impact of hydraulic system heating"; with the plan's
defaults (``tau`` = 1600 s) a rest takes off only part of a run's heating, so the oil still
warms over a block of runs. All figures are assumptions stated in the plan
(:class:`fieldkit.campaign.plan.ThermalPlan`); the schedule is computed in closed form
before any run is simulated, so runs can be simulated in parallel.

What temperature changes in the plant (reference: the preset's values hold at
``reference_degc``)
------------------------------------------------------------------------------------
* Accumulator gas: the precharged gas takes the oil's temperature at the precharge
  volume, so ``pa0 ∝ T_abs`` (ideal gas, fixed volume and mass); the gas spring of
  Eq. (1) softens as the oil warms (``k = r F0^2 / (pa0 Va0)``).
* Oil density: ``rho(T) = rho_ref / (1 + beta (T - T_ref))``, ``beta`` = 7e-4 1/K
  (mineral hydraulic oil). The orifice and port losses of Eq. (1) scale with ``rho``.
* Viscosity: ``nu(T) = nu_ref exp(-b (T - T_ref))``, ``b`` = ln(46 / 6.8) / 60 1/K
  (ISO VG 46: 46 mm^2/s at 40 degC, 6.8 at 100 degC). Eq. (1) holds the pipe flow at a
  fixed ``Re``; at the same flow ``Re ∝ 1/nu``, so ``Re(T) = Re_ref nu_ref / nu(T)`` and the
  laminar pipe loss (``75 / Re``) scales with the viscosity.

At 40 degC the orifice term is ~94 % of the strut's damping, so warming mostly acts through
the density (-0.7 % damping per 10 K) and the gas (-3 % stiffness per 10 K).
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
    """The plant with its oil and gas at ``temperature_degc`` (see the module docstring).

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
