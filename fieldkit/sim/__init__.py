"""The simulation layer, above the plant and the controllers: the compiled engine with the
controller inside its loop (:mod:`.engine`), its result (:mod:`.result`), an independent
``solve_ivp`` implementation to check it against (:mod:`.reference`), runs by name
(:mod:`.scenario`) and the tuning of the shipped controllers (:mod:`.tuning`). Equations
and choices: ``docs/sim.md``.
"""

from fieldkit.sim.engine import simulate
from fieldkit.sim.reference import ReferenceResult, simulate_reference
from fieldkit.sim.result import UNITS, SimulationResult
from fieldkit.sim.scenario import (
    SimulationOutcome,
    road_convention,
    road_profile,
    run_simulation,
    write_parquet_atomic,
)

__all__ = [
    "UNITS",
    "ReferenceResult",
    "SimulationOutcome",
    "SimulationResult",
    "road_convention",
    "road_profile",
    "run_simulation",
    "simulate",
    "simulate_reference",
    "write_parquet_atomic",
]
