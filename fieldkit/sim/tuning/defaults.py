"""Build the shipped fuzzy controllers (``fieldkit/data/controllers/<name>_<actuator>.json``).

:func:`build_defaults` tunes the fixed-universe controller in both consequent structures,
keeps the one with the lower training J, tunes its classic variable universe, trains the
FNN with BP and with AFSA-BP and writes ``ts-fixed``, ``vu-ts``, ``bp-ts``, ``afsa-bp-ts``
(and the paper's two-input ``afsa-bp-ts-2in`` when the full-state structure wins). Each
build is deterministic. The pipeline and the structures the shipped files hold:
``docs/sim.md`` ("The shipped fuzzy controllers")."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fieldkit.control import model_io
from fieldkit.control.fuzzy_controller import FuzzyController
from fieldkit.control.registry import TWO_INPUT
from fieldkit.control.training.hybrid import TrainHyper, TrainingResult, train
from fieldkit.control.training.target import ERROR_RATE_DEFINITION, TrainingData
from fieldkit.sim.tuning.fuzzy import (
    STRUCTURES,
    TuningSetup,
    make_training_data,
    tune_alpha,
    tune_fuzzy,
)


@dataclass(frozen=True, eq=False)
class Pipeline:
    """Everything one build produced (for studies and provenance)."""

    setup: TuningSetup
    fixed: FuzzyController
    j_fixed: float
    vu: FuzzyController
    j_vu: float
    data: TrainingData


def tune_structures(actuator: str) -> dict[str, tuple[FuzzyController, float]]:
    """ts-fixed tuned in each structure for ``actuator``: ``{structure: (controller, J)}``."""
    return {s: tune_fuzzy(TuningSetup(actuator=actuator, structure=s)) for s in STRUCTURES}


def best_structure(tuned: dict[str, tuple[FuzzyController, float]]) -> str:
    """The structure with the lowest training J (ties: the paper's two-input form)."""
    return min(STRUCTURES, key=lambda s: (tuned[s][1], STRUCTURES.index(s)))


def tune_pipeline(
    actuator: str,
    structure: str | None = None,
    fixed: tuple[FuzzyController, float] | None = None,
) -> Pipeline:
    """Tune ts-fixed (unless given) and vu-ts for ``actuator`` and log the FNN's training
    record. ``structure`` None: both are tuned and the one with the lower J is kept."""
    if structure is None:
        tuned = tune_structures(actuator)
        structure = best_structure(tuned)
        fixed = tuned[structure]
    setup = TuningSetup(actuator=actuator, structure=structure)
    ctrl, j_fixed = fixed if fixed is not None else tune_fuzzy(setup)
    alpha, j_vu = tune_alpha(setup, ctrl)
    vu = ctrl.with_(universe="classic", alpha=alpha, label="vu-ts")
    data = make_training_data(setup, vu)
    return Pipeline(setup, ctrl, j_fixed, vu, j_vu, data)


def fnn_controller(pipe: Pipeline, result: TrainingResult, label: str) -> FuzzyController:
    """The variable-universe controller driven by a trained FNN."""
    return pipe.vu.with_(universe="fnn", fnn_theta=result.theta, label=label)


def provenance(
    pipe: Pipeline,
    result: TrainingResult | None = None,
    structure_j: dict[str, float] | None = None,
) -> dict[str, Any]:
    """Provenance block of a model file (``structure_j``: training J of ts-fixed per
    structure, when both were tuned)."""
    prov: dict[str, Any] = {
        "tuning": pipe.setup.to_dict(),
        "j_fixed": pipe.j_fixed,
        "j_vu": pipe.j_vu,
        "data": pipe.data.description,
    }
    if structure_j is not None:
        prov["structure_j"] = structure_j
    if result is not None:
        prov.update(
            method=result.method,
            seed=result.seed,
            hyper=result.hyper,
            final_error_rate=result.final_error_rate,
            train_error_rate=result.train_error_rate,
            error_rate_definition=ERROR_RATE_DEFINITION,
            train_wall_s=result.wall_s,
        )
    return prov


def build_defaults(
    actuator: str, out_dir: str | Path, *, seed: int = 0, hyper: TrainHyper | None = None
) -> dict[str, Path]:
    """Write the four shipped fuzzy controllers for ``actuator`` into ``out_dir`` (and
    ``afsa-bp-ts-2in`` when the full-state structure wins)."""
    out = Path(out_dir)
    tuned = tune_structures(actuator)
    structure_j = {s: tuned[s][1] for s in STRUCTURES}
    best = best_structure(tuned)
    pipe = tune_pipeline(actuator, best, tuned[best])
    prov = provenance(pipe, None, structure_j)
    paths = {
        name: model_io.save(ctrl, out / f"{name}_{actuator}.json", prov)
        for name, ctrl in (("ts-fixed", pipe.fixed), ("vu-ts", pipe.vu))
    }
    for method, name in (("bp", "bp-ts"), ("afsa-bp", "afsa-bp-ts")):
        res = train(method, seed, pipe.data, hyper)
        ctrl = fnn_controller(pipe, res, name)
        path = out / f"{name}_{actuator}.json"
        paths[name] = model_io.save(ctrl, path, provenance(pipe, res, structure_j))
    two_input = out / f"{TWO_INPUT}_{actuator}.json"
    if best == "two-input":
        two_input.unlink(missing_ok=True)  # the default is the two-input form itself
    else:
        pipe2 = tune_pipeline(actuator, "two-input", tuned["two-input"])
        res = train("afsa-bp", seed, pipe2.data, hyper)
        ctrl = fnn_controller(pipe2, res, TWO_INPUT)
        paths[TWO_INPUT] = model_io.save(ctrl, two_input, provenance(pipe2, res, structure_j))
    return paths
