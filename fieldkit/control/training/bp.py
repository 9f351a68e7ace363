"""Back-propagation training of the FNN: gradient descent of Eq. (16) on the cost of Eq. (15).

``theta(k+1) = theta(k) - v * dE/dtheta`` with the analytic gradient of
:func:`fieldkit.control.fnn.loss_and_grad` (full batch). ``momentum`` adds the classical
heavy-ball term ``mu * (theta(k) - theta(k-1))``; ``momentum = 0`` is Eq. (16) exactly.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from fieldkit.control import fnn
from fieldkit.core.errors import TrainingError


@dataclass(frozen=True)
class BpHyper:
    """Gradient-descent hyper-parameters.

    Attributes
    ----------
    iterations
        Gradient steps.
    learning_rate
        v of Eq. (16), > 0.
    momentum
        Heavy-ball coefficient in [0, 1); 0 is the literal Eq. (16).
    """

    iterations: int = 1500
    learning_rate: float = 0.5
    momentum: float = 0.9

    def __post_init__(self) -> None:
        if self.iterations < 1 or self.learning_rate <= 0.0 or not (0.0 <= self.momentum < 1.0):
            raise TrainingError(
                "BpHyper needs iterations >= 1, learning_rate > 0 and 0 <= momentum < 1; "
                f"got {self}"
            )

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (for provenance)."""
        return asdict(self)


def bp_train(
    theta0: np.ndarray,
    x: np.ndarray,
    t: np.ndarray,
    hyper: BpHyper,
    callback: Callable[[int, np.ndarray], None] | None = None,
) -> np.ndarray:
    """Run ``hyper.iterations`` gradient steps from ``theta0``; returns the final vector.

    ``callback(k, theta)`` is called after every step (for the error-rate history).
    Raises :class:`~fieldkit.core.errors.TrainingError` if the cost becomes non-finite (learning
    rate too large).
    """
    theta = np.array(theta0, dtype=float)
    prev = theta.copy()
    for k in range(hyper.iterations):
        val, grad = fnn.loss_and_grad(theta, x, t)
        if not (np.isfinite(val) and np.all(np.isfinite(grad)) and np.all(np.abs(theta) < 1e12)):
            raise TrainingError(
                f"BP diverged at step {k} (cost {val}); lower learning_rate "
                f"(now {hyper.learning_rate})"
            )
        step = -hyper.learning_rate * grad + hyper.momentum * (theta - prev)
        prev = theta
        theta = theta + step
        if callback is not None:
            callback(k, theta)
    return theta
