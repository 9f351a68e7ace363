"""The fuzzy neural network of Eq. (13) (Fig. 6) that outputs the expansion factors.

Input ``x = [a_b, v_b]`` (normalised, universe units), 7 Gaussian sets per input, 49 rule
nodes, normalisation, two outputs ``alpha_1, alpha_2``. The 126 parameters are one flat
vector ``[c (2x7), sigma (2x7), w (2x49)]`` row-major, the same for every optimiser;
:func:`loss_and_grad` gives the cost of Eq. (15) and its analytic gradient (Eq. 16). The
membership is ``exp(-(x - c)^2 / sigma^2)``: Eq. (13) misprints the sign
(``docs/control.md``, "The FNN")."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from fieldkit.control.fuzzy import N_RULES, N_SETS, UNIVERSE_E
from fieldkit.core.errors import ParameterError

N_IN = 2
"""Network inputs: normalised sprung acceleration and velocity."""
N_OUT = 2
"""Network outputs: the expansion factors alpha_1, alpha_2."""
N_PARAMS = 2 * N_IN * N_SETS + N_OUT * N_RULES
"""Length of the flat parameter vector (126)."""
_SL_C = slice(0, N_IN * N_SETS)
_SL_S = slice(N_IN * N_SETS, 2 * N_IN * N_SETS)
_SL_W = slice(2 * N_IN * N_SETS, N_PARAMS)
SIGMA_MIN = 1e-3
"""Smallest width the optimisers may produce [universe units]; keeps ``b_ij`` finite."""
ALPHA_MIN = 0.02
"""Lower clamp on an expansion factor in the control loop (a zero or negative alpha would
make the universe vanish); training never sees the clamp."""
ALPHA_MAX = 3.0
"""Upper clamp on an expansion factor in the control loop."""


@dataclass(frozen=True)
class FnnParams:
    """The network's unknowns (Eq. 13).

    Attributes
    ----------
    centres
        ``c_ij``, shape (2, 7), universe units.
    widths
        ``sigma_ij``, shape (2, 7), universe units, > 0.
    weights
        ``w_oj``, shape (2, 49), dimensionless (outputs are expansion factors).
    """

    centres: np.ndarray
    widths: np.ndarray
    weights: np.ndarray

    def __post_init__(self) -> None:
        shapes = {
            "centres": (N_IN, N_SETS),
            "widths": (N_IN, N_SETS),
            "weights": (N_OUT, N_RULES),
        }
        for name, shape in shapes.items():
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.shape != shape:
                raise ParameterError(f"FnnParams.{name} has shape {arr.shape}, expected {shape}")
            if not np.all(np.isfinite(arr)):
                raise ParameterError(f"FnnParams.{name} holds non-finite values")
            object.__setattr__(self, name, arr)
        if np.any(self.widths <= 0.0):
            raise ParameterError("FnnParams.widths must all be > 0")

    def to_vector(self) -> np.ndarray:
        """Flat parameter vector of length :data:`N_PARAMS`."""
        return np.concatenate([self.centres.ravel(), self.widths.ravel(), self.weights.ravel()])

    @classmethod
    def from_vector(cls, theta: np.ndarray) -> FnnParams:
        """Inverse of :meth:`to_vector` (widths floored at :data:`SIGMA_MIN`)."""
        theta = np.asarray(theta, dtype=float)
        if theta.shape != (N_PARAMS,):
            raise ParameterError(
                f"FNN parameter vector has shape {theta.shape}, need ({N_PARAMS},)"
            )
        return cls(
            centres=theta[_SL_C].reshape(N_IN, N_SETS).copy(),
            widths=np.maximum(np.abs(theta[_SL_S]), SIGMA_MIN).reshape(N_IN, N_SETS),
            weights=theta[_SL_W].reshape(N_OUT, N_RULES).copy(),
        )


def grid_params(weight: float = 1.0) -> FnnParams:
    """The 'physically meaningful' start: centres evenly over the universe, widths equal to
    the spacing, every rule weight ``weight`` (so the network starts as a constant)."""
    c = np.tile(np.linspace(-UNIVERSE_E, UNIVERSE_E, N_SETS), (N_IN, 1))
    s = np.full((N_IN, N_SETS), 2.0 * UNIVERSE_E / (N_SETS - 1))
    return FnnParams(c, s, np.full((N_OUT, N_RULES), weight))


def random_vector(rng: np.random.Generator, w_low: float = 0.0, w_high: float = 2.0) -> np.ndarray:
    """A random parameter vector: centres uniform on the universe, widths uniform in
    ``[0.3, 3]`` universe units, weights uniform in ``[w_low, w_high]``."""
    c = rng.uniform(-UNIVERSE_E, UNIVERSE_E, N_IN * N_SETS)
    s = rng.uniform(0.3, 3.0, N_IN * N_SETS)
    w = rng.uniform(w_low, w_high, N_OUT * N_RULES)
    return np.concatenate([c, s, w])


def parameter_bounds(w_low: float = 0.0, w_high: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    """Search box used by AFSA and PSO: centres on ``[-E, E]``, widths ``[0.1, 2E]``,
    weights ``[w_low, w_high]``."""
    lo = np.concatenate(
        [
            np.full(N_IN * N_SETS, -UNIVERSE_E),
            np.full(N_IN * N_SETS, 0.1),
            np.full(N_OUT * N_RULES, w_low),
        ]
    )
    hi = np.concatenate(
        [
            np.full(N_IN * N_SETS, UNIVERSE_E),
            np.full(N_IN * N_SETS, 2.0 * UNIVERSE_E),
            np.full(N_OUT * N_RULES, w_high),
        ]
    )
    return lo, hi


def _layers(theta: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, ...]:
    """Forward pass on a batch ``x`` (n, 2); returns every layer for the gradient."""
    c = theta[_SL_C].reshape(N_IN, N_SETS)
    s = np.maximum(np.abs(theta[_SL_S]), SIGMA_MIN).reshape(N_IN, N_SETS)
    w = theta[_SL_W].reshape(N_OUT, N_RULES)
    diff = x[:, :, None] - c[None, :, :]  # (n, 2, 7)
    b = np.exp(-(diff**2) / s[None] ** 2)  # Eq. (13), layer 2 (sign corrected)
    rule = b[:, 0, :, None] * b[:, 1, None, :]  # (n, 7, 7), layer 3: c_j
    rule = rule.reshape(len(x), N_RULES)
    tot = rule.sum(axis=1)
    tot = np.maximum(tot, 1e-300)
    d = rule / tot[:, None]  # layer 4: d_j
    e = d @ w.T  # layer 5: e_o
    return c, s, w, diff, b, rule, tot, d, e


def forward(theta: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Network outputs ``(alpha_1, alpha_2)`` for a batch of normalised inputs.

    Parameters
    ----------
    theta
        Flat parameter vector (:data:`N_PARAMS`).
    x
        Inputs, shape (n, 2), universe units.

    Returns
    -------
    numpy.ndarray
        Shape (n, 2).
    """
    return _layers(np.asarray(theta, dtype=float), np.atleast_2d(np.asarray(x, dtype=float)))[-1]


def loss(theta: np.ndarray, x: np.ndarray, t: np.ndarray) -> float:
    """Cost of Eq. (15), ``E = 1/2 (e' - e)^2`` summed over outputs, averaged over samples."""
    e = forward(theta, x)
    return float(0.5 * np.mean(np.sum((t - e) ** 2, axis=1)))


def loss_and_grad(theta: np.ndarray, x: np.ndarray, t: np.ndarray) -> tuple[float, np.ndarray]:
    """Cost of Eq. (15) and its analytic gradient with respect to ``theta`` (Eq. 16).

    Chain rule through the layers (o outputs, r rules, i inputs, k sets), per sample:
    ``dE/dw_or = (e_o - e'_o) d_r``;
    ``dE/dd_r = sum_o (e_o - e'_o) w_or = g_r``;
    ``dE/dc_r = (g_r - sum_s g_s d_s) / sum c``;
    ``db_ik/dc_ik = b_ik 2 (x_i - c_ik) / sigma_ik^2``;
    ``db_ik/dsigma_ik = b_ik 2 (x_i - c_ik)^2 / sigma_ik^3``; averaged over the samples.
    Compiled (one pass over the samples); checked against finite differences in the tests.
    """
    theta = np.ascontiguousarray(theta, dtype=np.float64)
    x = np.ascontiguousarray(np.atleast_2d(x), dtype=np.float64)
    t = np.ascontiguousarray(np.atleast_2d(t), dtype=np.float64)
    grad = np.zeros(N_PARAMS)
    val = _loss_grad_kernel(theta, x, t, grad)
    return float(val), grad


@njit(cache=True)
def _loss_grad_kernel(theta: np.ndarray, x: np.ndarray, t: np.ndarray, grad: np.ndarray) -> float:
    n = x.shape[0]
    oc = 0
    os_ = N_IN * N_SETS
    ow = 2 * N_IN * N_SETS
    b = np.empty((N_IN, N_SETS))
    dif = np.empty((N_IN, N_SETS))
    sig = np.empty((N_IN, N_SETS))
    d = np.empty(N_RULES)
    g = np.empty(N_RULES)
    gb = np.zeros((N_IN, N_SETS))
    for i in range(N_IN):
        for k in range(N_SETS):
            sig[i, k] = max(abs(theta[os_ + i * N_SETS + k]), SIGMA_MIN)
    total = 0.0
    for m in range(n):
        for i in range(N_IN):
            for k in range(N_SETS):
                df = x[m, i] - theta[oc + i * N_SETS + k]
                dif[i, k] = df
                b[i, k] = np.exp(-df * df / (sig[i, k] * sig[i, k]))
        tot = 0.0
        for k in range(N_SETS):
            for q in range(N_SETS):
                c = b[0, k] * b[1, q]
                d[k * N_SETS + q] = c
                tot += c
        if tot < 1e-300:
            tot = 1e-300
        r0 = 0.0
        r1 = 0.0
        for r in range(N_RULES):
            d[r] /= tot
            r0 += theta[ow + r] * d[r]
            r1 += theta[ow + N_RULES + r] * d[r]
        r0 -= t[m, 0]
        r1 -= t[m, 1]
        total += 0.5 * (r0 * r0 + r1 * r1)
        gd = 0.0
        for r in range(N_RULES):
            grad[ow + r] += r0 * d[r]
            grad[ow + N_RULES + r] += r1 * d[r]
            g[r] = r0 * theta[ow + r] + r1 * theta[ow + N_RULES + r]
            gd += g[r] * d[r]
        for i in range(N_IN):
            for k in range(N_SETS):
                gb[i, k] = 0.0
        for k in range(N_SETS):
            for q in range(N_SETS):
                r = k * N_SETS + q
                gr = (g[r] - gd) / tot  # dE / d(rule firing c_r)
                gb[0, k] += gr * b[1, q]
                gb[1, q] += gr * b[0, k]
        for i in range(N_IN):
            for k in range(N_SETS):
                s = sig[i, k]
                v = gb[i, k] * b[i, k]
                grad[oc + i * N_SETS + k] += v * 2.0 * dif[i, k] / (s * s)
                raw = theta[os_ + i * N_SETS + k]
                if abs(raw) >= SIGMA_MIN:
                    sgn = -1.0 if raw < 0.0 else 1.0
                    grad[os_ + i * N_SETS + k] += sgn * v * 2.0 * dif[i, k] ** 2 / (s * s * s)
    for j in range(N_PARAMS):
        grad[j] /= n
    return float(total / n)


FNN_WORK = 2 * N_SETS
"""Length of the scratch array :func:`fnn_eval` needs."""


# No value-changing fastmath: a fresh compile and numba's cache must give the same bits.
@njit(cache=True, fastmath=False)
def fnn_eval(
    p: np.ndarray, off: int, x1: float, x2: float, work: np.ndarray
) -> tuple[float, float]:
    """Compiled single-sample forward pass used inside the control loop.

    ``p[off : off + N_PARAMS]`` holds the flat parameter vector; ``work`` is a scratch
    array of at least :data:`FNN_WORK` floats (the caller's, so that the control loop
    allocates nothing). Outputs are clamped to ``[ALPHA_MIN, ALPHA_MAX]``.
    """
    for k in range(N_SETS):
        s0 = max(abs(p[off + N_IN * N_SETS + k]), SIGMA_MIN)
        s1 = max(abs(p[off + N_IN * N_SETS + N_SETS + k]), SIGMA_MIN)
        d0 = x1 - p[off + k]
        d1 = x2 - p[off + N_SETS + k]
        work[k] = np.exp(-d0 * d0 / (s0 * s0))  # Eq. (13), layer 2
        work[N_SETS + k] = np.exp(-d1 * d1 / (s1 * s1))
    w_off = off + 2 * N_IN * N_SETS
    tot = 0.0
    e1 = 0.0
    e2 = 0.0
    for k in range(N_SETS):
        for m in range(N_SETS):
            c = work[k] * work[N_SETS + m]  # layer 3: rule firing
            r = k * N_SETS + m
            tot += c
            e1 += c * p[w_off + r]
            e2 += c * p[w_off + N_RULES + r]
    if tot < 1e-300:
        tot = 1e-300
    e1 /= tot  # layers 4-5: normalised, weighted sum
    e2 /= tot
    e1 = min(max(e1, ALPHA_MIN), ALPHA_MAX)
    e2 = min(max(e2, ALPHA_MIN), ALPHA_MAX)
    return e1, e2
