"""Tests of the T-S inference with fixed and variable universe (fieldkit.control.fuzzy)."""

from __future__ import annotations

import numpy as np
import pytest

from fieldkit.control.fuzzy import (
    N_RULES,
    UNIVERSE_C,
    UNIVERSE_E,
    ClassicAlpha,
    RuleBase,
    classic_alpha,
    fuzzy_surface,
    set_centres,
    tri_locate,
    ts_infer,
    ts_infer_reference,
)
from fieldkit.core.errors import ParameterError

RNG = np.random.default_rng(7)


def test_triangles_are_a_partition_of_unity() -> None:
    """Memberships of the seven triangles sum to 1 everywhere (so the rule weights do)."""
    centres = set_centres()
    h = centres[1] - centres[0]
    for x in np.linspace(-7.0, 7.0, 301):
        xc = float(np.clip(x, -UNIVERSE_E, UNIVERSE_E))
        mu = np.clip(1.0 - np.abs(xc - centres) / h, 0.0, 1.0)
        assert mu.sum() == pytest.approx(1.0, abs=1e-12)
        k, f = tri_locate(float(x), UNIVERSE_E)
        assert mu[k] == pytest.approx(1.0 - f, abs=1e-12)
        if k + 1 < len(mu):
            assert mu[k + 1] == pytest.approx(f, abs=1e-12)


def test_compiled_inference_matches_all_rule_reference() -> None:
    """The four-rule compiled inference equals the plain 49-rule evaluation."""
    cons = RNG.normal(size=(N_RULES, 3))
    for _ in range(200):
        x1, x2 = RNG.uniform(-8, 8, 2)
        a1, a2 = RNG.uniform(0.05, 1.5, 2)
        beta = RNG.uniform(0.1, 1.5)
        got = ts_infer(x1, x2, a1, a2, beta, cons, UNIVERSE_E, UNIVERSE_C)
        ref = ts_infer_reference(x1, x2, a1, a2, beta, cons)
        assert got == pytest.approx(ref, abs=1e-12)


def test_fixed_universe_equals_variable_universe_with_alpha_one() -> None:
    """Eq. (10) with alpha = beta = 1 is the fixed universe."""
    rules = RuleBase(k_acc=0.7, k_vel=1.3, s_acc=0.5, s_vel=1.0)
    x = np.linspace(-6, 6, 25)
    fixed = fuzzy_surface(rules, x, x)
    cons = rules.consequents()
    vu = np.array([[ts_infer(a, b, 1.0, 1.0, 1.0, cons, 5.0, 5.0) for b in x] for a in x])
    np.testing.assert_array_equal(fixed, vu)


def test_linear_rule_base_gives_linear_surface_inside_universe() -> None:
    """With s_acc = s_vel = 0 every rule is the same plane, so the T-S output is that plane
    (clipped to the output universe)."""
    rules = RuleBase(k_acc=0.4, k_vel=0.6)
    x = np.linspace(-4, 4, 9)
    surf = fuzzy_surface(rules, x, x)
    plane = np.clip(-(0.4 * x[:, None] + 0.6 * x[None, :]), -UNIVERSE_C, UNIVERSE_C)
    np.testing.assert_allclose(surf, plane, atol=1e-12)


@pytest.mark.parametrize("alpha", [None, ClassicAlpha(0.4, 0.05, 0.7, 0.2)])
def test_surface_is_odd_symmetric(alpha: ClassicAlpha | None) -> None:
    """Odd rules (a_r0 = 0, gains even in the set centre) give u(-x) = -u(x)."""
    rules = RuleBase(k_acc=0.9, k_vel=1.7, s_acc=1.5, s_vel=0.8)
    x = np.linspace(-6, 6, 31)
    surf = fuzzy_surface(rules, x, x, alpha)
    np.testing.assert_allclose(surf, -surf[::-1, ::-1], atol=1e-12)
    assert surf[0, 0] > 0 > surf[-1, -1]  # opposes the motion


def test_classic_alpha_range_and_formula() -> None:
    assert classic_alpha(0.0, 5.0, 0.5, 0.1) == pytest.approx(0.1)
    assert classic_alpha(5.0, 5.0, 0.5, 0.1) == pytest.approx(1.1)
    assert classic_alpha(-9.0, 5.0, 0.5, 0.1) == pytest.approx(1.1)  # clipped to E
    assert classic_alpha(1.25, 5.0, 0.5, 0.1) == pytest.approx(0.25**0.5 + 0.1)
    got = ClassicAlpha(0.5, 0.1, 0.3, 0.2)(np.array([1.25]), np.array([-2.5]))
    np.testing.assert_allclose(got, [[0.6, 0.5**0.3 + 0.2]])


def test_variable_universe_raises_small_signal_gain() -> None:
    """Contracting the universe for small inputs raises the gain near zero: at a small
    input the VU controller (beta = sqrt(a1 a2) but alpha < 1) commands more than the fixed
    one on a stiffening rule base."""
    rules = RuleBase(k_acc=0.5, k_vel=0.5, s_acc=2.0, s_vel=2.0)
    alpha = ClassicAlpha(0.5, 0.05, 0.5, 0.05)
    x = np.array([0.5])
    fixed = fuzzy_surface(rules, x, x)[0, 0]
    vu = fuzzy_surface(rules, x, x, alpha)[0, 0]
    assert abs(vu) > abs(fixed)


def test_invalid_parameters_are_rejected() -> None:
    with pytest.raises(ParameterError, match=r"RuleBase.k_vel = -1.0"):
        RuleBase(k_vel=-1.0)
    with pytest.raises(ParameterError, match=r"ClassicAlpha.eps1"):
        ClassicAlpha(eps1=0.0)
