"""The SI unit table against the units' definitions."""

from __future__ import annotations

import math

import pytest

from fieldkit.core.units import SI_UNITS, si_conversion

G = 9.80665  # standard gravity, m/s^2 (CGPM 1901)
POUND_KG = 0.45359237  # international pound (1959)
INCH_M = 0.0254  # international inch (1959)


@pytest.mark.parametrize(
    ("unit", "si", "factor", "offset"),
    [
        ("g", "m/s^2", G, 0.0),
        ("mm", "m", 1e-3, 0.0),
        ("bar", "Pa", 1e5, 0.0),
        ("MPa", "Pa", 1e6, 0.0),
        ("psi", "Pa", POUND_KG * G / INCH_M**2, 0.0),
        ("deg", "rad", math.pi / 180, 0.0),
        ("deg/s", "rad/s", math.pi / 180, 0.0),
        ("rpm", "rad/s", 2 * math.pi / 60, 0.0),
        ("km/h", "m/s", 1000 / 3600, 0.0),
        ("mph", "m/s", 1609.344 / 3600, 0.0),
        ("uT", "T", 1e-6, 0.0),
        ("K", "degC", 1.0, -273.15),
        ("degF", "degC", 5 / 9, -32 * 5 / 9),
    ],
)
def test_factors_follow_the_definitions(unit: str, si: str, factor: float, offset: float) -> None:
    conv = si_conversion(f" {unit} ")
    assert conv is not None
    assert conv[0] == si
    assert conv[1] == pytest.approx(factor, rel=1e-12)
    assert conv[2] == pytest.approx(offset, abs=1e-12)


def test_unknown_and_miscased_units_are_none() -> None:
    assert si_conversion("furlong") is None
    assert si_conversion("mPa") is None  # millipascal, not megapascal
    assert all(si_conversion(si) is not None for si, _, _ in SI_UNITS.values())
