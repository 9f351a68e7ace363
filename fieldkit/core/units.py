"""Units as people read them: ``"m/s^2"`` shown as ``"m/s²"`` and axis labels
``"Quantity [unit]"``, for every figure and table of fieldkit."""

from __future__ import annotations

import re

KMH = 1.0 / 3.6
"""One km/h in m/s: speeds given in km/h, as test engineers say them, times ``KMH``."""

_SUPERSCRIPT = str.maketrans("0123456789.-", "⁰¹²³⁴⁵⁶⁷⁸⁹·⁻")


def pretty_unit(unit: str) -> str:
    """``"m/s^2"`` -> ``"m/s²"``, ``"(m/s^2)^2/Hz"`` -> ``"(m/s²)²/Hz"``."""
    return re.sub(r"\^(-?[0-9.]+)", lambda m: m.group(1).translate(_SUPERSCRIPT), unit)


def axis_label(quantity: str, unit: str) -> str:
    """Axis label ``"Quantity [unit]"``; a dimensionless quantity gives ``"Quantity [-]"``."""
    return f"{quantity} [{pretty_unit(unit) if unit else '-'}]"


SI_UNITS: dict[str, tuple[str, float, float]] = {
    # acceleration
    "m/s^2": ("m/s^2", 1.0, 0.0),
    "m/s²": ("m/s^2", 1.0, 0.0),
    "m/s2": ("m/s^2", 1.0, 0.0),
    "g": ("m/s^2", 9.80665, 0.0),
    "mg": ("m/s^2", 9.80665e-3, 0.0),
    "ft/s^2": ("m/s^2", 0.3048, 0.0),
    # length
    "m": ("m", 1.0, 0.0),
    "cm": ("m", 1e-2, 0.0),
    "mm": ("m", 1e-3, 0.0),
    "um": ("m", 1e-6, 0.0),
    "µm": ("m", 1e-6, 0.0),
    "in": ("m", 0.0254, 0.0),
    "ft": ("m", 0.3048, 0.0),
    # pressure
    "Pa": ("Pa", 1.0, 0.0),
    "hPa": ("Pa", 1e2, 0.0),
    "kPa": ("Pa", 1e3, 0.0),
    "MPa": ("Pa", 1e6, 0.0),
    "mbar": ("Pa", 1e2, 0.0),
    "bar": ("Pa", 1e5, 0.0),
    "psi": ("Pa", 6894.757293168361, 0.0),
    # angle and angular rate
    "rad": ("rad", 1.0, 0.0),
    "deg": ("rad", 0.017453292519943295, 0.0),
    "°": ("rad", 0.017453292519943295, 0.0),
    "rad/s": ("rad/s", 1.0, 0.0),
    "deg/s": ("rad/s", 0.017453292519943295, 0.0),
    "°/s": ("rad/s", 0.017453292519943295, 0.0),
    "rpm": ("rad/s", 0.10471975511965977, 0.0),
    # speed
    "m/s": ("m/s", 1.0, 0.0),
    "km/h": ("m/s", KMH, 0.0),
    "kph": ("m/s", KMH, 0.0),
    "mph": ("m/s", 0.44704, 0.0),
    "kn": ("m/s", 1852.0 / 3600.0, 0.0),
    # force, voltage, current, magnetic flux density, time
    "N": ("N", 1.0, 0.0),
    "kN": ("N", 1e3, 0.0),
    "V": ("V", 1.0, 0.0),
    "mV": ("V", 1e-3, 0.0),
    "A": ("A", 1.0, 0.0),
    "mA": ("A", 1e-3, 0.0),
    "T": ("T", 1.0, 0.0),
    "mT": ("T", 1e-3, 0.0),
    "uT": ("T", 1e-6, 0.0),
    "µT": ("T", 1e-6, 0.0),
    "G": ("T", 1e-4, 0.0),
    "Gauss": ("T", 1e-4, 0.0),
    "s": ("s", 1.0, 0.0),
    "ms": ("s", 1e-3, 0.0),
    # temperature: degC as sensor_msgs/msg/Temperature holds it
    "degC": ("degC", 1.0, 0.0),
    "°C": ("degC", 1.0, 0.0),
    "C": ("degC", 1.0, 0.0),
    "K": ("degC", 1.0, -273.15),
    "degF": ("degC", 5.0 / 9.0, -32.0 * 5.0 / 9.0),
    "°F": ("degC", 5.0 / 9.0, -32.0 * 5.0 / 9.0),
    # dimensionless
    "": ("", 1.0, 0.0),
    "-": ("", 1.0, 0.0),
    "1": ("", 1.0, 0.0),
    "%": ("%", 1.0, 0.0),
}
"""A file's unit -> ``(SI unit, factor, offset)``: ``value_si = factor * value + offset``.
Channel maps convert foreign channels with it and export names the units it writes; the
factors are exact by definition (g = 9.80665 m/s^2, psi = 6894.757... Pa, knot = 1852 m/h).
Temperatures stay in degC, the unit of ``sensor_msgs/msg/Temperature``."""


def si_conversion(unit: str) -> tuple[str, float, float] | None:
    """``(SI unit, factor, offset)`` of ``unit`` (see :data:`SI_UNITS`; surrounding blanks
    are ignored, case is not: ``mPa`` is not ``MPa``), None for an unknown unit."""
    return SI_UNITS.get(unit.strip())
