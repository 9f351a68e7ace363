"""Training front door: ``train(method, seed, data, hyper) -> TrainingResult``.

Methods (§3.1, Fig. 8): ``"bp"`` (Eq. 16 from a random start), ``"afsa"`` (Eq. 14 alone),
``"pso-bp"`` and ``"afsa-bp"`` (a global phase, then BP; the paper's method, Fig. 7). The
global phases evaluate the cost on a fixed, seeded subsample of the training set; the
history is the held-out error rate (:mod:`fieldkit.control.training.target`) after every
iteration (``docs/control.md``, "Methods")."""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from fieldkit.control import fnn
from fieldkit.control.training.afsa import AfsaHyper, afsa_minimise
from fieldkit.control.training.bp import BpHyper, bp_train
from fieldkit.control.training.pso import PsoHyper, pso_minimise
from fieldkit.control.training.target import ERROR_RATE_DEFINITION, TrainingData, error_rate
from fieldkit.core.errors import ParameterError, TrainingError, unknown_name

METHODS: tuple[str, ...] = ("bp", "afsa", "pso-bp", "afsa-bp")
"""Training methods accepted by :func:`train`."""


@dataclass(frozen=True)
class TrainHyper:
    """All training hyper-parameters.

    Attributes
    ----------
    afsa, pso, bp
        Hyper-parameters of each phase.
    batch
        Training samples the global phases evaluate the cost on.
    w_low, w_high
        Box of the rule weights for random starts and the global phases when ``w_box`` is
        ``"fixed"``.
    w_box
        ``"data"`` (default): the box is ``[0, 2 * max(e')]`` over the training targets
        (capped at the network's output limit), so every method starts and searches where
        the ideal expansion factors are; ``"fixed"``: ``[w_low, w_high]``, which suits
        factors near 1 only (``docs/control.md``, "Methods").
    """

    afsa: AfsaHyper = field(default_factory=AfsaHyper)
    pso: PsoHyper = field(default_factory=PsoHyper)
    bp: BpHyper = field(default_factory=BpHyper)
    batch: int = 400
    w_low: float = 0.0
    w_high: float = 2.0
    w_box: str = "data"

    def __post_init__(self) -> None:
        if self.w_box not in ("data", "fixed"):
            raise ParameterError(f"TrainHyper.w_box = {self.w_box!r}: valid are data, fixed")

    def weight_box(self, targets: np.ndarray) -> tuple[float, float]:
        """The rule-weight box for training targets ``targets`` (see ``w_box``)."""
        if self.w_box == "fixed":
            return self.w_low, self.w_high
        return 0.0, float(min(2.0 * float(np.max(targets)), fnn.ALPHA_MAX))

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict (for provenance)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrainHyper:
        """Inverse of :meth:`to_dict` (missing keys take their defaults)."""
        return cls(
            afsa=AfsaHyper(**d.get("afsa", {})),
            pso=PsoHyper(**d.get("pso", {})),
            bp=BpHyper(**d.get("bp", {})),
            batch=int(d.get("batch", 400)),
            w_low=float(d.get("w_low", 0.0)),
            w_high=float(d.get("w_high", 2.0)),
            w_box=str(d.get("w_box", "fixed")),  # provenance without w_box: the fixed box
        )


@dataclass(frozen=True, eq=False)
class TrainingResult:
    """Outcome of :func:`train`.

    Attributes
    ----------
    method, seed
        What ran.
    theta
        Trained flat FNN parameter vector (126).
    phase
        Phase of each history entry (``"afsa"``, ``"pso"`` or ``"bp"``).
    error_rate_pct
        Held-out error rate [%] after each iteration (Fig. 8's curve).
    final_error_rate
        Held-out error rate of ``theta`` [%].
    train_error_rate
        Training-set error rate of ``theta`` [%].
    hyper
        Hyper-parameters used (nested dict).
    data_description
        Provenance of the training data.
    n_evaluations
        Cost evaluations of the global phase (0 for BP).
    wall_s
        Wall time [s].
    """

    method: str
    seed: int
    theta: np.ndarray
    phase: tuple[str, ...]
    error_rate_pct: np.ndarray
    final_error_rate: float
    train_error_rate: float
    hyper: dict[str, Any]
    data_description: dict[str, Any]
    n_evaluations: int
    wall_s: float
    error_rate_definition: str = ERROR_RATE_DEFINITION

    def to_pandas(self) -> pd.DataFrame:
        """History: ``iteration``, ``phase``, ``error_rate_pct``."""
        return pd.DataFrame(
            {
                "iteration": np.arange(1, len(self.error_rate_pct) + 1),
                "phase": list(self.phase),
                "error_rate_pct": self.error_rate_pct,
            }
        )


def train(
    method: str,
    seed: int,
    data: TrainingData,
    hyper: TrainHyper | None = None,
) -> TrainingResult:
    """Train the FNN of Eq. (13) on ``data`` with ``method``, seeded.

    Parameters
    ----------
    method
        One of :data:`METHODS`.
    seed
        Seed of the one :func:`numpy.random.default_rng` used; same seed, same result.
    data
        Training and held-out samples (:mod:`.target`).
    hyper
        Hyper-parameters; defaults if None.

    Raises
    ------
    ParameterError
        Unknown ``method`` (the message lists the valid ones).
    TrainingError
        Training diverged or the data are unusable.
    """
    if method not in METHODS:
        raise unknown_name("training method", method, METHODS)
    hyper = hyper or TrainHyper()
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    w_low, w_high = hyper.weight_box(data.t_train)
    lo, hi = fnn.parameter_bounds(w_low, w_high)
    nb = min(hyper.batch, len(data.x_train))
    idx = rng.choice(len(data.x_train), size=nb, replace=False)
    xb, tb = data.x_train[idx], data.t_train[idx]

    def held_out(theta: np.ndarray) -> float:
        return error_rate(fnn.forward(theta, data.x_test), data.t_test)

    def cost(theta: np.ndarray) -> float:
        return fnn.loss(theta, xb, tb)

    phases: list[str] = []
    hist: list[float] = []
    n_eval = 0
    if method == "bp":
        theta = fnn.random_vector(rng, w_low, w_high)
    elif method in ("afsa", "afsa-bp"):
        res = afsa_minimise(cost, lo, hi, hyper.afsa, rng)
        theta, n_eval = res.x_best, res.n_evaluations
        phases += ["afsa"] * len(res.history_f)
        hist += [held_out(x) for x in res.history_x]
    else:
        res = pso_minimise(cost, lo, hi, hyper.pso, rng)
        theta, n_eval = res.x_best, res.n_evaluations
        phases += ["pso"] * len(res.history_f)
        hist += [held_out(x) for x in res.history_x]
    if method != "afsa":

        def record(_k: int, th: np.ndarray) -> None:
            phases.append("bp")
            hist.append(held_out(th))

        theta = bp_train(theta, data.x_train, data.t_train, hyper.bp, record)
    final = held_out(theta)
    if not np.isfinite(final):
        raise TrainingError(f"training {method!r} seed {seed} ended with a non-finite error")
    return TrainingResult(
        method=method,
        seed=seed,
        theta=fnn.FnnParams.from_vector(theta).to_vector(),
        phase=tuple(phases),
        error_rate_pct=np.asarray(hist, dtype=float),
        final_error_rate=final,
        train_error_rate=error_rate(fnn.forward(theta, data.x_train), data.t_train),
        hyper=hyper.to_dict(),
        data_description=dict(data.description),
        n_evaluations=n_eval,
        wall_s=time.perf_counter() - t0,
    )
