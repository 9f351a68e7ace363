"""Artificial fish swarm algorithm (AFSA, §2.2.3, Eq. 14), a seeded minimiser.

Prey, swarm and follow behaviours per fish and iteration (Li Xiaolei's AFSA as the paper
lists it), a bulletin board of the best fish, in coordinates normalised to the box
``[lo, hi]`` so one visual range and one step serve parameters of different units. The
behaviours in detail: ``docs/control.md`` ("AFSA, Eq. (14)")."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from fieldkit.core.errors import TrainingError


@dataclass(frozen=True)
class AfsaHyper:
    """AFSA hyper-parameters (unpublished in the paper; these are fieldkit's defaults).

    Attributes
    ----------
    population
        Number of fish N.
    iterations
        Sweeps of the school.
    visual
        Visual range V, fraction of each coordinate's range.
    step
        Step length, fraction of each coordinate's range.
    crowding
        Crowding factor delta in (0, 1]: a neighbourhood holding more than
        ``delta * N`` fish is crowded.
    try_number
        Tries of the prey behaviour.
    """

    population: int = 30
    iterations: int = 100
    visual: float = 0.25
    step: float = 0.08
    crowding: float = 0.6
    try_number: int = 5

    def __post_init__(self) -> None:
        if self.population < 2 or self.iterations < 1 or self.try_number < 1:
            raise TrainingError(
                f"AfsaHyper needs population >= 2, iterations >= 1, try_number >= 1; got {self}"
            )
        for name in ("visual", "step", "crowding"):
            v = getattr(self, name)
            if not (0.0 < v <= 1.0):
                raise TrainingError(f"AfsaHyper.{name} = {v!r} must lie in (0, 1]")

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (for provenance)."""
        return asdict(self)


@dataclass(frozen=True, eq=False)
class OptimiserResult:
    """Outcome of a population optimiser.

    Attributes
    ----------
    x_best
        Best point found (original coordinates).
    f_best
        Its cost.
    history_x
        Best point after each iteration, shape (iterations, D).
    history_f
        Best cost after each iteration.
    n_evaluations
        Cost evaluations spent.
    """

    x_best: np.ndarray
    f_best: float
    history_x: np.ndarray
    history_f: np.ndarray
    n_evaluations: int


def afsa_minimise(
    cost: Callable[[np.ndarray], float],
    lo: np.ndarray,
    hi: np.ndarray,
    hyper: AfsaHyper,
    rng: np.random.Generator,
    x0: np.ndarray | None = None,
) -> OptimiserResult:
    """Minimise ``cost`` over the box ``[lo, hi]`` with AFSA.

    Parameters
    ----------
    cost
        Function of a point (original coordinates) returning a float.
    lo, hi
        Box bounds, shape (D,).
    hyper
        Hyper-parameters.
    rng
        Seeded generator; the only source of randomness.
    x0
        Optional point placed in the initial school (the rest is uniform in the box).
    """
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    span = hi - lo
    if lo.shape != hi.shape or lo.ndim != 1 or np.any(span <= 0):
        raise TrainingError("AFSA box: lo and hi must be 1-D, equal length, hi > lo")
    dim = len(lo)
    n = hyper.population
    radius = hyper.visual * np.sqrt(dim)
    n_eval = 0

    def f(u: np.ndarray) -> float:
        nonlocal n_eval
        n_eval += 1
        return float(cost(lo + u * span))

    def toward(ui: np.ndarray, target: np.ndarray) -> np.ndarray:
        # Eq. (14), rows 1-3: unit direction times step * rand(0, 1), in normalised units;
        # the move is capped at the distance to the target (no overshoot past it), the usual
        # refinement that lets the school settle on a minimum finer than one step
        delta = target - ui
        norm = float(np.linalg.norm(delta))
        if norm == 0.0:
            return ui.copy()
        out = ui + delta / norm * min(hyper.step * np.sqrt(dim) * rng.random(), norm)
        return np.asarray(np.clip(out, 0.0, 1.0))

    def random_move(ui: np.ndarray) -> np.ndarray:
        # Eq. (14), row 4: (2 rand - 1) * V
        return np.asarray(np.clip(ui + (2.0 * rng.random(dim) - 1.0) * hyper.visual, 0.0, 1.0))

    def prey(ui: np.ndarray, fi: float) -> tuple[np.ndarray, float]:
        for _ in range(hyper.try_number):
            uj = np.clip(ui + (2.0 * rng.random(dim) - 1.0) * hyper.visual, 0.0, 1.0)
            if f(uj) < fi:
                un = toward(ui, uj)
                return un, f(un)
        un = random_move(ui)
        return un, f(un)

    school = rng.random((n, dim))
    if x0 is not None:
        school[0] = np.clip((np.asarray(x0, dtype=float) - lo) / span, 0.0, 1.0)
    fit = np.array([f(u) for u in school])
    ib = int(np.argmin(fit))
    best_u, best_f = school[ib].copy(), float(fit[ib])
    hist_x = np.empty((hyper.iterations, dim))
    hist_f = np.empty(hyper.iterations)
    for it in range(hyper.iterations):
        for i in range(n):
            ui, fi = school[i], fit[i]
            dist = np.linalg.norm(school - ui, axis=1)
            nb = np.flatnonzero((dist < radius) & (dist > 0.0))
            cands: list[tuple[np.ndarray, float]] = []
            not_crowded = len(nb) / n < hyper.crowding
            if len(nb) > 0 and not_crowded:
                uc = school[nb].mean(axis=0)  # swarm
                if f(uc) < fi:
                    un = toward(ui, uc)
                    cands.append((un, f(un)))
                jm = nb[int(np.argmin(fit[nb]))]  # follow
                if fit[jm] < fi:
                    un = toward(ui, school[jm])
                    cands.append((un, f(un)))
            improved = [c for c in cands if c[1] < fi]
            if improved:
                un, fn = min(improved, key=lambda c: c[1])
            else:
                un, fn = prey(ui, fi)
            school[i], fit[i] = un, fn
            if fn < best_f:
                best_u, best_f = un.copy(), fn
        hist_x[it] = lo + best_u * span
        hist_f[it] = best_f
    return OptimiserResult(lo + best_u * span, best_f, hist_x, hist_f, n_eval)
