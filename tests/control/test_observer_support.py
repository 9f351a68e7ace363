"""Checks of the hand-built linear 7-DOF model of :mod:`tests.control.sevendof_helpers`:
sane on its own, and equal to the plant's ``linearise``."""

from __future__ import annotations

import numpy as np
import pytest

from tests.control.sevendof_helpers import sevendof


def test_sevendof_static_and_modes() -> None:
    """Sanity of the helper itself: stable, and a pure heave force gives pure heave."""
    mdl = sevendof()
    assert np.all(np.linalg.eigvals(mdl.a).real < 0.0)
    # a unit active force per corner acts between body and wheel: the tyres carry nothing
    # extra, so the wheels stay put and the body rises by 1 / k_s (closed form)
    x = np.linalg.solve(mdl.a, -mdl.b @ np.ones(4))
    assert x[0] == pytest.approx(1.0 / 84.9e3, rel=1e-12)
    np.testing.assert_allclose(x[3:7], 0.0, atol=1e-18)
    assert abs(x[1]) < 1e-15
    assert abs(x[2]) < 1e-15


def test_sevendof_equals_the_plant_linearisation() -> None:
    """Two implementations of the linear 7-DOF model agree (the observer and the linear
    controllers are designed on the plant's; the tests use this one)."""
    from fieldkit.plant.linear import corner_matrix, linearise
    from fieldkit.plant.params import get_preset

    plant = get_preset("paper")
    lin = linearise(plant)
    s = plant.sprayer
    mine = sevendof(
        m_b=s.body_mass_kg,
        jp=s.pitch_inertia_kgm2,
        jr=s.roll_inertia_kgm2,
        m_u=s.unsprung_mass_kg,
        k_s=lin.strut_stiffness_npm,
        c_s=lin.strut_damping_Nspm,
        k_t=s.tyre_stiffness_npm,
        c_t=s.tyre_damping_Nspm,
        a_m=s.front_axle_m,
        b_m=s.rear_axle_m,
        l_m=s.track_m,
    )
    np.testing.assert_allclose(lin.A, mine.a, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(lin.B, mine.b, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(lin.E[:, :4], mine.e_q, rtol=1e-12)
    np.testing.assert_allclose(lin.E[:, 4:], mine.e_qd, rtol=1e-12)
    t = corner_matrix(plant)
    np.testing.assert_allclose(t[:, 1], mine.cx)
    np.testing.assert_allclose(t[:, 2], mine.cy)
