"""Tuning of the shipped controllers on training roads only (seeds >= 1000): the linear
peers' gain search (:mod:`.linear`), the fuzzy controllers' closed-loop tuning and the
FNN's training record (:mod:`.fuzzy`), and the build of the shipped fuzzy controller files
(:mod:`.defaults`). Method and choices: ``docs/sim.md``.
"""

from fieldkit.sim.tuning.defaults import (
    Pipeline,
    build_defaults,
    fnn_controller,
    provenance,
    tune_pipeline,
)
from fieldkit.sim.tuning.fuzzy import (
    STRUCTURES,
    TRAINING_SEEDS,
    TuningSetup,
    make_training_data,
    setup_from_dict,
    tune_alpha,
    tune_fuzzy,
)
from fieldkit.sim.tuning.linear import TRAINING_SEED, build_gains, eq12_cost, tune_lqr, tune_skyhook

__all__ = [
    "STRUCTURES",
    "TRAINING_SEED",
    "TRAINING_SEEDS",
    "Pipeline",
    "TuningSetup",
    "build_defaults",
    "build_gains",
    "eq12_cost",
    "fnn_controller",
    "make_training_data",
    "provenance",
    "setup_from_dict",
    "tune_alpha",
    "tune_fuzzy",
    "tune_lqr",
    "tune_pipeline",
    "tune_skyhook",
]
