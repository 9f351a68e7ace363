"""Training of the FNN of Eq. (13): AFSA, BP, PSO-BP and AFSA-BP (Eqs. 14-16, Figs. 7-8).

Front door: :func:`train`. Target and error rate: :mod:`.target`. Command line (writes a
trained controller file): ``fieldkit train --method afsa-bp --seed 0 --out model.json``.
The methods and the training target: ``docs/control.md`` ("Training")."""

from fieldkit.control.training.afsa import AfsaHyper, OptimiserResult, afsa_minimise
from fieldkit.control.training.bp import BpHyper, bp_train
from fieldkit.control.training.hybrid import (
    METHODS,
    TrainHyper,
    TrainingResult,
    train,
)
from fieldkit.control.training.pso import PsoHyper, pso_minimise
from fieldkit.control.training.target import (
    ERROR_RATE_DEFINITION,
    TrainingData,
    error_rate,
)

__all__ = [
    "ERROR_RATE_DEFINITION",
    "METHODS",
    "AfsaHyper",
    "BpHyper",
    "OptimiserResult",
    "PsoHyper",
    "TrainHyper",
    "TrainingData",
    "TrainingResult",
    "afsa_minimise",
    "bp_train",
    "error_rate",
    "pso_minimise",
    "train",
]
