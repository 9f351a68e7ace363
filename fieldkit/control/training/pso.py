"""Particle swarm optimisation (the PSO of the PSO-BP baseline, §3.1), a seeded minimiser.

Global-best PSO with the constriction-equivalent inertia ``w = 0.729`` and
``c1 = c2 = 1.494`` (Clerc and Kennedy, 2002), velocities clamped to ``vmax`` of the range
per coordinate, positions clipped to the box. Like :mod:`.afsa` it runs in coordinates
normalised to the box.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from fieldkit.control.training.afsa import OptimiserResult
from fieldkit.core.errors import TrainingError


@dataclass(frozen=True)
class PsoHyper:
    """PSO hyper-parameters.

    Attributes
    ----------
    particles
        Swarm size.
    iterations
        Iterations.
    inertia
        Inertia weight w.
    c1, c2
        Cognitive and social acceleration coefficients.
    vmax
        Velocity clamp, fraction of each coordinate's range per iteration.
    """

    particles: int = 30
    iterations: int = 100
    inertia: float = 0.729
    c1: float = 1.494
    c2: float = 1.494
    vmax: float = 0.2

    def __post_init__(self) -> None:
        if self.particles < 2 or self.iterations < 1:
            raise TrainingError(f"PsoHyper needs particles >= 2 and iterations >= 1; got {self}")
        if not (0.0 < self.vmax <= 1.0):
            raise TrainingError(f"PsoHyper.vmax = {self.vmax!r} must lie in (0, 1]")

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (for provenance)."""
        return asdict(self)


def pso_minimise(
    cost: Callable[[np.ndarray], float],
    lo: np.ndarray,
    hi: np.ndarray,
    hyper: PsoHyper,
    rng: np.random.Generator,
) -> OptimiserResult:
    """Minimise ``cost`` over the box ``[lo, hi]`` with global-best PSO."""
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    span = hi - lo
    if lo.shape != hi.shape or lo.ndim != 1 or np.any(span <= 0):
        raise TrainingError("PSO box: lo and hi must be 1-D, equal length, hi > lo")
    dim = len(lo)
    n_eval = 0

    def f(u: np.ndarray) -> float:
        nonlocal n_eval
        n_eval += 1
        return float(cost(lo + u * span))

    pos = rng.random((hyper.particles, dim))
    vel = (2.0 * rng.random((hyper.particles, dim)) - 1.0) * hyper.vmax
    fit = np.array([f(u) for u in pos])
    pbest, pfit = pos.copy(), fit.copy()
    ig = int(np.argmin(pfit))
    gbest, gfit = pbest[ig].copy(), float(pfit[ig])
    hist_x = np.empty((hyper.iterations, dim))
    hist_f = np.empty(hyper.iterations)
    for it in range(hyper.iterations):
        r1 = rng.random((hyper.particles, dim))
        r2 = rng.random((hyper.particles, dim))
        vel = (
            hyper.inertia * vel
            + hyper.c1 * r1 * (pbest - pos)
            + hyper.c2 * r2 * (gbest[None, :] - pos)
        )
        vel = np.clip(vel, -hyper.vmax, hyper.vmax)
        pos = np.clip(pos + vel, 0.0, 1.0)
        fit = np.array([f(u) for u in pos])
        better = fit < pfit
        pbest[better], pfit[better] = pos[better], fit[better]
        ig = int(np.argmin(pfit))
        if pfit[ig] < gfit:
            gbest, gfit = pbest[ig].copy(), float(pfit[ig])
        hist_x[it] = lo + gbest * span
        hist_f[it] = gfit
    return OptimiserResult(lo + gbest * span, gfit, hist_x, hist_f, n_eval)
