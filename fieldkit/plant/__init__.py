"""The sprayer plant, physics only: parameters (Tables 1-2, 5), the HPS strut (Eq. 1), the
oil-charging valve actuator (Eqs. 6-7) and the 7-DOF model linearised about static
equilibrium (Eqs. 1-5). Roads are the subpackage :mod:`fieldkit.plant.road`; the compiled
loop that integrates the plant is :mod:`fieldkit.sim.engine`. Derivations and readings of
the paper: ``docs/plant.md``.
"""

from fieldkit.plant.actuator import actuator_kind, driver_command_np, valve_flow_np
from fieldkit.plant.linear import (
    STATE_NAMES,
    DiscreteLinearModel,
    LinearModel,
    Mode,
    corner_matrix,
    linearise,
)
from fieldkit.plant.params import (
    G_MPS2,
    INJECTION_SIDES,
    PRESETS,
    ActuatorParams,
    HpsParams,
    PlantParams,
    SprayerParams,
    get_preset,
)
from fieldkit.plant.strut import strut_force, strut_force_linear

__all__ = [
    "G_MPS2",
    "INJECTION_SIDES",
    "PRESETS",
    "STATE_NAMES",
    "ActuatorParams",
    "DiscreteLinearModel",
    "HpsParams",
    "LinearModel",
    "Mode",
    "PlantParams",
    "SprayerParams",
    "actuator_kind",
    "corner_matrix",
    "driver_command_np",
    "get_preset",
    "linearise",
    "strut_force",
    "strut_force_linear",
    "valve_flow_np",
]
