"""The FNN training target and the error rate (Eq. 15; the paper never defines ``e'``).

``e'`` are the ideal expansion factors of the variable universe optimised in closed loop
for J (Eq. 12) on a training road (:mod:`fieldkit.sim.tuning.fuzzy`); :class:`TrainingData`
holds the time-split samples, :func:`error_rate` the error rate
``100 * ||e - e'||_2 / ||e'||_2`` [%] (:data:`ERROR_RATE_DEFINITION`). The reading:
``docs/control.md`` ("The target and the error rate")."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fieldkit.core.errors import TrainingError

ERROR_RATE_DEFINITION = (
    "error rate = 100 * ||e - e'||_2 / ||e'||_2 over the held-out samples and both outputs "
    "(alpha_1, alpha_2); e' = ideal expansion factors of the variable universe optimised in "
    "closed loop for J (Eq. 12) on a training road, e = FNN output"
)
"""One-line definition printed beside every error-rate figure."""


def error_rate(pred: np.ndarray, target: np.ndarray) -> float:
    """Relative error of predicted expansion factors [%]: ``100 * ||e - e'||_2 / ||e'||_2``
    over all samples and both outputs."""
    pred = np.asarray(pred, dtype=float)
    target = np.asarray(target, dtype=float)
    if pred.shape != target.shape:
        raise TrainingError(f"prediction shape {pred.shape} != target shape {target.shape}")
    den = float(np.linalg.norm(target))
    if den == 0.0:
        raise TrainingError("error rate undefined: the target expansion factors are all zero")
    return 100.0 * float(np.linalg.norm(pred - target)) / den


@dataclass(frozen=True, eq=False)
class TrainingData:
    """Samples the FNN learns from.

    Attributes
    ----------
    x_train, t_train
        Training inputs (n, 2) [universe units] and target factors (n, 2).
    x_test, t_test
        Held-out inputs and targets.
    description
        Where the data came from (road, seed, plant, actuator, ideal map parameters...);
        written into the model file's provenance.
    """

    x_train: np.ndarray
    t_train: np.ndarray
    x_test: np.ndarray
    t_test: np.ndarray
    description: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("x_train", "t_train", "x_test", "t_test"):
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.ndim != 2 or arr.shape[1] != 2 or len(arr) == 0:
                raise TrainingError(
                    f"TrainingData.{name} must have shape (n > 0, 2), got {arr.shape}"
                )
            if not np.all(np.isfinite(arr)):
                raise TrainingError(f"TrainingData.{name} holds non-finite values")
            object.__setattr__(self, name, arr)
        if len(self.x_train) != len(self.t_train) or len(self.x_test) != len(self.t_test):
            raise TrainingError("TrainingData inputs and targets differ in length")

    @classmethod
    def from_samples(
        cls,
        x: np.ndarray,
        t: np.ndarray,
        *,
        train_fraction: float = 0.7,
        description: dict[str, Any] | None = None,
    ) -> TrainingData:
        """Split time-ordered samples: the first ``train_fraction`` trains, the rest tests."""
        if not (0.0 < train_fraction < 1.0):
            raise TrainingError(f"train_fraction = {train_fraction!r} must lie in (0, 1)")
        x = np.asarray(x, dtype=float)
        t = np.asarray(t, dtype=float)
        n = len(x)
        k = round(train_fraction * n)
        if k < 1 or k >= n:
            raise TrainingError(f"{n} samples are too few to split at {train_fraction}")
        desc = dict(description or {})
        desc.setdefault("train_fraction", train_fraction)
        desc.setdefault("n_train", k)
        desc.setdefault("n_test", n - k)
        return cls(x[:k], t[:k], x[k:], t[k:], desc)
