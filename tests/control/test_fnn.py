"""Tests of the fuzzy neural network of Eq. (13) (fieldkit.control.fnn)."""

from __future__ import annotations

import numpy as np
import pytest

from fieldkit.control import fnn
from fieldkit.core.errors import ParameterError

RNG = np.random.default_rng(11)


def _batch(n: int = 40) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    theta = fnn.random_vector(RNG)
    x = RNG.uniform(-5, 5, (n, 2))
    t = RNG.uniform(0.1, 1.2, (n, 2))
    return theta, x, t


def test_normalised_rule_layer_sums_to_one() -> None:
    theta, x, _ = _batch()
    d = fnn._layers(theta, x)[7]
    np.testing.assert_allclose(d.sum(axis=1), 1.0, rtol=1e-12)


def test_constant_weights_give_constant_output() -> None:
    """Because the d_j sum to 1, equal rule weights give exactly that weight."""
    theta = fnn.grid_params(0.7).to_vector()
    out = fnn.forward(theta, RNG.uniform(-6, 6, (50, 2)))
    np.testing.assert_allclose(out, 0.7, rtol=1e-12)


def test_forward_matches_a_direct_loop_over_rules() -> None:
    theta, x, _ = _batch(5)
    p = fnn.FnnParams.from_vector(theta)
    for xi, got in zip(x, fnn.forward(theta, x), strict=True):
        b = np.exp(-((xi[:, None] - p.centres) ** 2) / p.widths**2)
        c = np.array([b[0, i] * b[1, j] for i in range(7) for j in range(7)])
        np.testing.assert_allclose(got, p.weights @ (c / c.sum()), rtol=1e-12)


def test_analytic_gradient_matches_central_differences() -> None:
    """Eq. (16) gradients vs central differences; h = 1e-6 gives truncation ~h^2 and
    round-off ~1e-16/h, so 1e-6 relative agreement is the right tolerance."""
    theta, x, t = _batch()
    _, g = fnn.loss_and_grad(theta, x, t)
    h = 1e-6
    num = np.empty_like(theta)
    for k in range(len(theta)):
        tp, tm = theta.copy(), theta.copy()
        tp[k] += h
        tm[k] -= h
        num[k] = (fnn.loss(tp, x, t) - fnn.loss(tm, x, t)) / (2 * h)
    np.testing.assert_allclose(g, num, rtol=1e-5, atol=1e-9)
    assert fnn.loss_and_grad(theta, x, t)[0] == pytest.approx(fnn.loss(theta, x, t))


def test_compiled_eval_matches_batch_forward() -> None:
    theta, x, _ = _batch(30)
    ref = np.clip(fnn.forward(theta, x), fnn.ALPHA_MIN, fnn.ALPHA_MAX)
    p = np.concatenate([[99.0, 98.0], theta])
    work = np.full(fnn.FNN_WORK, np.nan)  # scratch: the result must not depend on it
    for xi, r in zip(x, ref, strict=True):
        np.testing.assert_allclose(fnn.fnn_eval(p, 2, xi[0], xi[1], work), r, rtol=1e-12)


def test_vector_round_trip_and_shape_errors() -> None:
    theta, _, _ = _batch()
    theta[14:28] = np.abs(theta[14:28])
    np.testing.assert_array_equal(fnn.FnnParams.from_vector(theta).to_vector(), theta)
    with pytest.raises(ParameterError, match=r"shape \(3,\), need \(126,\)"):
        fnn.FnnParams.from_vector(np.zeros(3))
    with pytest.raises(ParameterError, match="widths must all be > 0"):
        fnn.FnnParams(np.zeros((2, 7)), np.zeros((2, 7)), np.zeros((2, 49)))
