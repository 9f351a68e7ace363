"""Takagi-Sugeno fuzzy inference with a fixed or a variable universe (Eqs. 10-11).

Two inputs (a body acceleration and its velocity estimate, normalised to the universe
``(-E, E) = (-5, 5)``), seven triangular sets per input, 49 first-order rules, the output
universe ``(-beta C, beta C)`` with ``beta = sqrt(alpha_1 alpha_2)``. The inference is
numba-compiled for the closed-loop kernel; :class:`RuleBase` and :class:`ClassicAlpha`
describe a rule base and the classic expansion factor. The controller that runs it on the
sprayer is :mod:`fieldkit.control.fuzzy_controller`. Readings where the paper is silent:
``docs/control.md`` ("T-S fuzzy inference")."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from fieldkit.core.errors import ParameterError

N_SETS = 7
"""Fuzzy sets per input (NB, NM, NS, ZO, PS, PM, PB)."""
N_RULES = N_SETS * N_SETS
"""Rules of the two-input rule base."""
SET_NAMES: tuple[str, ...] = ("NB", "NM", "NS", "ZO", "PS", "PM", "PB")
"""Linguistic labels, in order of their centres."""
UNIVERSE_E = 5.0
"""Half-width of the initial input universe ``(-E, E)`` (§2.2.2), dimensionless."""
UNIVERSE_C = 5.0
"""Half-width of the initial output universe ``(-C, C)``, dimensionless."""


def set_centres(e: float = UNIVERSE_E) -> np.ndarray:
    """Centres of the seven sets on ``[-e, e]``, evenly spaced (shape (7,))."""
    return np.linspace(-e, e, N_SETS)


@njit(cache=True)
def tri_locate(x: float, e: float) -> tuple[int, float]:
    """Locate ``x`` among the seven triangular sets on ``[-e, e]``.

    Returns ``(k, f)``: set ``k`` has membership ``1 - f`` and set ``k + 1`` membership
    ``f`` (``0 <= f <= 1``, ``0 <= k <= 5``); every other set has membership 0. Inputs
    outside the universe saturate at the outer sets (shoulders).
    """
    h = 2.0 * e / (N_SETS - 1)
    pos = (x + e) / h
    if pos <= 0.0:
        return 0, 0.0
    if pos >= N_SETS - 1:
        return N_SETS - 2, 1.0
    k = int(pos)
    if k > N_SETS - 2:
        k = N_SETS - 2
    return k, pos - k


@njit(cache=True)
def classic_alpha(x_n: float, e: float, tau: float, eps: float) -> float:
    """Classic expansion factor ``alpha(x) = (|x| / E) ** tau + eps`` (dimensionless).

    ``x_n`` is the normalised input; ``|x_n|`` is clipped to ``E`` so ``alpha`` lies in
    ``[eps, 1 + eps]``.
    """
    ax = abs(x_n)
    if ax > e:
        ax = e
    return float((ax / e) ** tau + eps)


@njit(cache=True)
def ts_infer(
    x1_n: float,
    x2_n: float,
    alpha1: float,
    alpha2: float,
    beta: float,
    cons: np.ndarray,
    e: float,
    c: float,
) -> float:
    """Variable-universe T-S output for one sample (Eqs. 10-11), in ``[-beta C, beta C]``.

    Parameters
    ----------
    x1_n, x2_n
        Normalised inputs (acceleration, velocity), universe units.
    alpha1, alpha2, beta
        Expansion factors of the two inputs and of the output (1 = fixed universe).
    cons
        Consequents, shape (49, 3): ``a_r0, a_r1, a_r2`` for rule ``r = 7 i + j``.
    e, c
        Half-widths of the initial input and output universes.
    """
    u1 = x1_n / alpha1
    u2 = x2_n / alpha2
    if u1 > e:
        u1 = e
    elif u1 < -e:
        u1 = -e
    if u2 > e:
        u2 = e
    elif u2 < -e:
        u2 = -e
    k1, f1 = tri_locate(u1, e)
    k2, f2 = tri_locate(u2, e)
    y = 0.0
    for a in range(2):
        m1 = f1 if a == 1 else 1.0 - f1
        if m1 == 0.0:
            continue
        for b in range(2):
            m2 = f2 if b == 1 else 1.0 - f2
            if m2 == 0.0:
                continue
            r = (k1 + a) * N_SETS + (k2 + b)
            # Eq. (11): weighted sum of first-order rule outputs; the weights m1*m2 sum to 1.
            y += m1 * m2 * (cons[r, 0] + cons[r, 1] * u1 + cons[r, 2] * u2)
    lim = beta * c
    y *= beta
    if y > lim:
        y = lim
    elif y < -lim:
        y = -lim
    return y


def ts_infer_reference(
    x1_n: float,
    x2_n: float,
    alpha1: float,
    alpha2: float,
    beta: float,
    cons: np.ndarray,
    e: float = UNIVERSE_E,
    c: float = UNIVERSE_C,
) -> float:
    """Plain-Python second implementation of :func:`ts_infer` (all 49 rules evaluated).

    Used by the tests as the independent reference of the compiled, four-rule version.
    """
    centres = set_centres(e)
    h = centres[1] - centres[0]
    u = [float(np.clip(x1_n / alpha1, -e, e)), float(np.clip(x2_n / alpha2, -e, e))]
    mu = [np.clip(1.0 - np.abs(ui - centres) / h, 0.0, 1.0) for ui in u]
    num = 0.0
    den = 0.0
    for i in range(N_SETS):
        for j in range(N_SETS):
            w = float(mu[0][i] * mu[1][j])
            r = i * N_SETS + j
            num += w * (cons[r, 0] + cons[r, 1] * u[0] + cons[r, 2] * u[1])
            den += w
    return float(np.clip(beta * num / den, -beta * c, beta * c))


@dataclass(frozen=True)
class RuleBase:
    """The 49 first-order T-S consequents, built from four shape numbers: rule ``7 i + j``
    has ``a_r1 = -k_acc (1 + s_acc |p_i| / E)``, ``a_r2 = -k_vel (1 + s_vel |q_j| / E)``,
    ``a_r0 = 0`` (``p_i``, ``q_j`` the set centres).

    Attributes
    ----------
    k_acc
        Local gain on the normalised acceleration at ZO, universe units per universe unit.
    k_vel
        Local gain on the normalised velocity at ZO.
    s_acc
        Relative growth of the acceleration gain from ZO to NB/PB (0 = linear surface).
    s_vel
        Relative growth of the velocity gain from ZO to NB/PB.
    """

    k_acc: float = 0.5
    k_vel: float = 1.0
    s_acc: float = 0.0
    s_vel: float = 0.0

    def __post_init__(self) -> None:
        for name in ("k_acc", "k_vel", "s_acc", "s_vel"):
            v = getattr(self, name)
            if not np.isfinite(v) or v < 0.0:
                raise ParameterError(
                    f"RuleBase.{name} = {v!r} is invalid; it must be finite and >= 0 "
                    "(the sign convention already makes the force oppose the motion)"
                )

    def consequents(self, e: float = UNIVERSE_E) -> np.ndarray:
        """Consequent array ``a_r0, a_r1, a_r2`` of shape (49, 3), float64."""
        centres = set_centres(e)
        cons = np.zeros((N_RULES, 3))
        for i, p in enumerate(centres):
            for j, q in enumerate(centres):
                r = i * N_SETS + j
                cons[r, 1] = -self.k_acc * (1.0 + self.s_acc * abs(p) / e)
                cons[r, 2] = -self.k_vel * (1.0 + self.s_vel * abs(q) / e)
        return cons


@dataclass(frozen=True)
class ClassicAlpha:
    """Parameters of the classic expansion factor ``alpha = (|x|/E)^tau + eps`` per input.

    Attributes
    ----------
    tau1, eps1
        Exponent and floor for input 1 (acceleration), dimensionless.
    tau2, eps2
        Exponent and floor for input 2 (velocity), dimensionless.
    """

    tau1: float = 0.5
    eps1: float = 0.1
    tau2: float = 0.5
    eps2: float = 0.1

    def __post_init__(self) -> None:
        for name in ("tau1", "tau2"):
            v = getattr(self, name)
            if not (0.0 < v <= 2.0):
                raise ParameterError(f"ClassicAlpha.{name} = {v!r} must lie in (0, 2]")
        for name in ("eps1", "eps2"):
            v = getattr(self, name)
            if not (0.0 < v <= 1.0):
                raise ParameterError(f"ClassicAlpha.{name} = {v!r} must lie in (0, 1]")

    def __call__(self, x1_n: np.ndarray, x2_n: np.ndarray) -> np.ndarray:
        """Expansion factors for normalised inputs; returns shape (n, 2)."""
        a1 = (np.minimum(np.abs(x1_n), UNIVERSE_E) / UNIVERSE_E) ** self.tau1 + self.eps1
        a2 = (np.minimum(np.abs(x2_n), UNIVERSE_E) / UNIVERSE_E) ** self.tau2 + self.eps2
        return np.column_stack([a1, a2])


def fuzzy_surface(
    rules: RuleBase,
    x1_n: np.ndarray,
    x2_n: np.ndarray,
    alpha: ClassicAlpha | None = None,
) -> np.ndarray:
    """Controller output (universe units) on a grid of normalised inputs.

    ``alpha=None`` is the fixed universe; otherwise the classic variable universe with
    ``beta = sqrt(alpha_1 alpha_2)``. Returns an array of shape ``(len(x1_n), len(x2_n))``;
    useful for plotting the control surface and for tests.
    """
    cons = rules.consequents()
    out = np.empty((len(x1_n), len(x2_n)))
    for i, a in enumerate(np.asarray(x1_n, dtype=float)):
        for j, b in enumerate(np.asarray(x2_n, dtype=float)):
            if alpha is None:
                a1 = a2 = 1.0
            else:
                a1, a2 = (float(v) for v in alpha(np.array([a]), np.array([b]))[0])
            out[i, j] = ts_infer(
                float(a), float(b), a1, a2, float(np.sqrt(a1 * a2)), cons, UNIVERSE_E, UNIVERSE_C
            )
    return out
