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
