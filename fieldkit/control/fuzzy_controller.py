"""The T-S fuzzy controller on the sprayer: fixed, classic variable or FNN-driven universe.

:class:`FuzzyController` covers the paper's three fuzzy variants (``universe="fixed"``,
``"classic"``, ``"fnn"``, the last driven by the FNN of Eq. 13) with a Kalman observer,
body-mode or corner allocation, a passive-damper compensation ``gamma`` and an optional
full-state consequent (``state_gain``, the LQR peer's ``-K x_hat`` added to every rule).
The compiled step is :func:`fieldkit.control.fuzzy_kernel.fuzzy_step` (parameter layout
there). Why each choice: ``docs/control.md`` ("The fuzzy controller on the sprayer")."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from fieldkit.control.base import Controller
from fieldkit.control.fnn import FNN_WORK
from fieldkit.control.fnn import N_PARAMS as FNN_N_PARAMS
from fieldkit.control.fuzzy import N_RULES, UNIVERSE_C, UNIVERSE_E, ClassicAlpha, RuleBase
from fieldkit.control.fuzzy_kernel import (
    P_ALLOC,
    P_ALPHA,
    P_C,
    P_CEQ,
    P_CONS,
    P_E,
    P_F_MAX,
    P_FNN,
    P_GAMMA,
    P_NCH,
    P_OBS,
    P_OBS_LEN,
    P_SCALE,
    P_SPLIT,
    P_STATE_K,
    P_UNIVERSE,
    force_split,
)
from fieldkit.control.kernels import KIND_FUZZY
from fieldkit.control.observer_kernel import observer_state_size, repack
from fieldkit.core.errors import ParameterError

UNIVERSES: tuple[str, ...] = ("fixed", "classic", "fnn")
"""Valid ``universe`` choices."""
ALLOCATIONS: tuple[str, ...] = ("body", "corner")
"""Valid ``allocation`` choices."""


@dataclass(frozen=True)
class ChannelScales:
    """Physical ranges of one fuzzy channel (the value at the universe edge).

    Attributes
    ----------
    acc
        Acceleration at ``x_n = E``: [m/s^2] (heave, corner) or [rad/s^2] (pitch, roll).
    vel
        Velocity at ``x_n = E``: [m/s] or [rad/s].
    force
        Output at ``y = C``: force [N] (heave, corner) or moment [N m] (pitch, roll).
    """

    acc: float
    vel: float
    force: float

    def __post_init__(self) -> None:
        for name in ("acc", "vel", "force"):
            v = getattr(self, name)
            if not np.isfinite(v) or v <= 0.0:
                raise ParameterError(f"ChannelScales.{name} = {v!r} must be finite and > 0")


@dataclass(frozen=True, eq=False)
class FuzzyController(Controller):
    """Fixed / variable-universe T-S fuzzy controller (Eqs. 10-13) with a Kalman observer.

    Attributes
    ----------
    observer
        Packed steady-state observer (``fieldkit.control.observer.observer_pack``); its
        velocity and deflection-rate estimates feed the controller.
    geometry
        ``(a_m, b_m, track_m)`` [m]: centre of mass to front/rear axle, track width.
    c_eq_nspm
        Linear-equivalent strut damping per corner [N s/m] (for the compensation term).
    scales
        One :class:`ChannelScales` per channel: 3 (heave, pitch, roll) for ``"body"``,
        1 (shared by the four corners) for ``"corner"``.
    rules
        The T-S rule base (consequents).
    universe
        ``"fixed"``, ``"classic"`` or ``"fnn"``.
    alpha
        Classic expansion-factor parameters (used when ``universe="classic"``).
    fnn_theta
        Flat FNN parameter vector (126, used when ``universe="fnn"``).
    allocation
        ``"body"`` (three body-mode channels, least-norm split to the corners) or
        ``"corner"`` (four identical corner controllers).
    gamma
        Passive-damper compensation fraction, dimensionless (0 = the literal controller).
    label
        Name shown in tables (``name``).
    rate_hz
        Control rate [Hz].
    f_max_n
        Own saturation of each corner command [N] (inf: only the actuator limits); the
        shipped controllers take the peers' start-up guard
        (:func:`fieldkit.control.gains.force_limit`).
    state_gain
        Optional full-state term of the consequents, shape (4, n) with ``n`` the observer's
        state count [N per state unit]: every corner command gets ``-state_gain @ x_hat``
        (``docs/control.md``, "Full-state consequent"). None: the paper's two-input
        controller.
    """

    observer: np.ndarray
    geometry: tuple[float, float, float]
    c_eq_nspm: float
    scales: tuple[ChannelScales, ...]
    rules: RuleBase = field(default_factory=RuleBase)
    universe: str = "fixed"
    alpha: ClassicAlpha = field(default_factory=ClassicAlpha)
    fnn_theta: np.ndarray | None = None
    allocation: str = "body"
    gamma: float = 0.0
    label: str = "ts-fixed"
    rate_hz: float = 1000.0
    f_max_n: float = math.inf
    state_gain: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.universe not in UNIVERSES:
            raise ParameterError(
                f"unknown fuzzy universe {self.universe!r}; valid: {', '.join(UNIVERSES)}"
            )
        if self.allocation not in ALLOCATIONS:
            raise ParameterError(
                f"unknown allocation {self.allocation!r}; valid: {', '.join(ALLOCATIONS)}"
            )
        want = 3 if self.allocation == "body" else 1
        if len(self.scales) != want:
            raise ParameterError(
                f"allocation {self.allocation!r} needs {want} ChannelScales, got {len(self.scales)}"
            )
        if self.universe == "fnn":
            if self.fnn_theta is None or np.shape(self.fnn_theta) != (FNN_N_PARAMS,):
                raise ParameterError(
                    f"universe 'fnn' needs fnn_theta of length {FNN_N_PARAMS} "
                    "(train one with fieldkit.control.training.train)"
                )
            object.__setattr__(self, "fnn_theta", np.asarray(self.fnn_theta, dtype=float))
        if not (self.f_max_n > 0.0):
            raise ParameterError(f"f_max_n = {self.f_max_n!r} must be > 0 [N] (inf: no limit)")
        if not (0.0 <= self.gamma <= 1.5):
            raise ParameterError(f"gamma = {self.gamma!r} must lie in [0, 1.5]")
        if not np.isfinite(self.c_eq_nspm) or self.c_eq_nspm < 0.0:
            raise ParameterError(f"c_eq_nspm = {self.c_eq_nspm!r} must be finite and >= 0")
        # re-packed: a model file may carry the observer layout without the fused recursion
        object.__setattr__(self, "observer", repack(np.asarray(self.observer, dtype=float)))
        if self.state_gain is not None:
            k = np.asarray(self.state_gain, dtype=float)
            n = int(self.observer[0])
            if k.shape != (4, n) or not np.all(np.isfinite(k)):
                raise ParameterError(
                    f"state_gain must be a finite (4, {n}) array for this observer "
                    f"({n} states), got shape {k.shape}"
                )
            object.__setattr__(self, "state_gain", k)
        object.__setattr__(self, "name", self.label)

    @property
    def structure(self) -> str:
        """``"full-state"`` with a state gain, else ``"two-input"`` (the paper's form)."""
        return "two-input" if self.state_gain is None else "full-state"

    @property
    def kind(self) -> int:
        """Kernel kind code."""
        return KIND_FUZZY

    def with_(self, **changes: Any) -> FuzzyController:
        """A copy with some fields changed (``dataclasses.replace``)."""
        return replace(self, **changes)

    def pack(self) -> np.ndarray:
        """Kernel parameter vector (layout ``P_*``)."""
        obs = self.observer
        n_k = 0 if self.state_gain is None else self.state_gain.size
        p = np.zeros(P_OBS + len(obs) + n_k)
        p[P_UNIVERSE] = float(UNIVERSES.index(self.universe))
        p[P_ALLOC] = 1.0 if self.allocation == "body" else 0.0  # kernel: 0 corner, 1 body
        p[P_E] = UNIVERSE_E
        p[P_C] = UNIVERSE_C
        p[P_ALPHA : P_ALPHA + 4] = [
            self.alpha.tau1,
            self.alpha.eps1,
            self.alpha.tau2,
            self.alpha.eps2,
        ]
        p[P_GAMMA] = self.gamma
        p[P_F_MAX] = 1e300 if math.isinf(self.f_max_n) else float(self.f_max_n)
        p[P_OBS_LEN] = float(observer_state_size(obs))
        nch = 3 if self.allocation == "body" else 4
        p[P_NCH] = float(nch)
        for ch in range(nch):
            sc = self.scales[min(ch, len(self.scales) - 1)]
            p[P_SCALE + 3 * ch : P_SCALE + 3 * ch + 3] = [sc.acc, sc.vel, sc.force]
        p[P_CEQ : P_CEQ + 4] = self.c_eq_nspm
        p[P_SPLIT : P_SPLIT + 12] = force_split(*self.geometry).ravel()
        p[P_CONS : P_CONS + 3 * N_RULES] = self.rules.consequents().ravel()
        if self.fnn_theta is not None:
            p[P_FNN : P_FNN + FNN_N_PARAMS] = self.fnn_theta
        p[P_OBS : P_OBS + len(obs)] = obs
        if self.state_gain is not None:
            p[P_STATE_K] = float(P_OBS + len(obs))
            p[P_OBS + len(obs) :] = self.state_gain.ravel()
        return p

    def initial_state(self) -> np.ndarray:
        """Kernel state: the observer's slice (from rest), the tick counter, the FNN's
        scratch."""
        return np.zeros(observer_state_size(self.observer) + 1 + FNN_WORK)

    def describe(self) -> dict[str, Any]:
        """JSON-able description (parameters without the packed observer)."""
        return {
            "name": self.label,
            "type": "fuzzy",
            "rate_hz": self.rate_hz,
            "universe": self.universe,
            "allocation": self.allocation,
            "gamma": self.gamma,
            "f_max_n": None if math.isinf(self.f_max_n) else self.f_max_n,
            "state_gain": None if self.state_gain is None else self.state_gain.tolist(),
            "c_eq_nspm": self.c_eq_nspm,
            "geometry_m": list(self.geometry),
            "scales": [{"acc": s.acc, "vel": s.vel, "force": s.force} for s in self.scales],
            "rules": {
                "k_acc": self.rules.k_acc,
                "k_vel": self.rules.k_vel,
                "s_acc": self.rules.s_acc,
                "s_vel": self.rules.s_vel,
            },
            "alpha": {
                "tau1": self.alpha.tau1,
                "eps1": self.alpha.eps1,
                "tau2": self.alpha.tau2,
                "eps2": self.alpha.eps2,
            },
        }
