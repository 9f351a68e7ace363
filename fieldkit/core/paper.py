"""The numbers the paper publishes, in one place.

Display only: tables and figures show them beside fieldkit's own results, and the
calibrations that fit unpublished parameters to them name them as their targets
(:data:`TABLE3_PASSIVE`, :data:`TABLE4_PASSIVE`, :data:`TABLE6_PASSIVE`). Nothing is tuned
toward them.

Each table is a :class:`PaperTable` keyed by row, then by metric:

* Tables 3, 4 and 6: rows are fieldkit's controller names (``passive``, ``bp-ts``,
  ``afsa-bp-ts``), metrics the body signals of :data:`fieldkit.core.signals.BODY_SIGNALS`
  (body [m/s^2], pitch and roll [rad/s^2]); Table 3 is peak-to-peak, Tables 4 and 6 RMS;
* Fig. 8: rows are the paper's training-method labels (:data:`FIG8_LABELS`), the metric
  ``error_rate`` [%];
* Fig. 5: rows ``sprung`` and ``unsprung`` (mass velocity), the metric ``er``, the tracking
  index Er of Eq. (9) [%].

The values and rates are as printed. Four printed improvement rates do not follow from
the printed values; they are kept as printed (docs/paper-readings.md).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType

from fieldkit.core.errors import unknown_name
from fieldkit.core.signals import BODY_SIGNALS


@dataclass(frozen=True)
class PaperTable:
    """Numbers as the paper publishes them (reference only, never used in computation)."""

    source: str
    """Where in the paper, e.g. ``"Table 6"``."""
    values: Mapping[str, Mapping[str, float]]
    """Row -> metric key -> value, in the metric's unit."""
    improvement_pct: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    """Row -> metric key -> improvement rate [%] as printed, in fieldkit's sign convention
    (positive = lower than the baseline = better)."""
    note: str = ""

    def row(self, name: str, metrics: Sequence[str] = BODY_SIGNALS) -> tuple[float, ...]:
        """The values of row ``name`` for ``metrics``, in that order.

        Raises
        ------
        KeyError
            The table has no such row or metric.
        """
        per = self.values[name]
        return tuple(per[m] for m in metrics)


def _frozen(d: Mapping[str, Mapping[str, float]]) -> Mapping[str, Mapping[str, float]]:
    return MappingProxyType({k: MappingProxyType(dict(v)) for k, v in d.items()})


PAPER_CONTROLLERS: tuple[str, str, str] = ("passive", "bp-ts", "afsa-bp-ts")
"""The controllers the paper compares, by fieldkit's registry names: the rows of Tables 3,
4 and 6, drawn in its Figs. 9-12."""

_B, _P, _R = BODY_SIGNALS

TABLE3 = PaperTable(
    "Table 3",
    _frozen(
        {
            "passive": {_B: 7.737, _P: 4.322, _R: 2.052},
            "bp-ts": {_B: 6.188, _P: 4.083, _R: 1.218},
            "afsa-bp-ts": {_B: 6.001, _P: 3.889, _R: 1.088},
        }
    ),
    _frozen(
        {
            "bp-ts": {_B: 20.0, _P: 5.5, _R: 40.6},
            "afsa-bp-ts": {_B: 22.4, _P: 10.0, _R: 50.4},
        }
    ),
    "obstacle excitation; ptp [m/s^2, rad/s^2]; printed rates are relative changes",
)
"""Table 3: obstacle test, peak-to-peak over the first 10 s of a 20 s run [m/s^2, rad/s^2].
The paper prints the rates as relative changes (-20.0 % for a 20 % reduction); they are
stored with fieldkit's sign (+20.0 = 20 % lower than passive)."""

TABLE4 = PaperTable(
    "Table 4",
    _frozen(
        {
            "passive": {_B: 1.471, _P: 1.535, _R: 0.430},
            "bp-ts": {_B: 1.193, _P: 1.275, _R: 0.097},
            "afsa-bp-ts": {_B: 1.066, _P: 1.203, _R: 0.091},
        }
    ),
    _frozen(
        {
            "bp-ts": {_B: 19.9, _P: 16.9, _R: 77.4},
            "afsa-bp-ts": {_B: 28.5, _P: 21.6, _R: 78.8},
        }
    ),
    "class D road, 20 km/h, simulation; RMS",
)
"""Table 4: simulation on a class-D random road at 20 km/h, RMS [m/s^2, rad/s^2]."""

TABLE6 = PaperTable(
    "Table 6",
    _frozen(
        {
            "passive": {_B: 1.831, _P: 0.923, _R: 0.358},
            "bp-ts": {_B: 1.667, _P: 0.832, _R: 0.275},
            "afsa-bp-ts": {_B: 1.496, _P: 0.708, _R: 0.259},
        }
    ),
    _frozen(
        {
            "bp-ts": {_B: 9.0, _P: 9.5, _R: 23.2},
            "afsa-bp-ts": {_B: 18.3, _P: 23.3, _R: 27.7},
        }
    ),
    "field test, 15 km/h, one best-matched run per controller; RMS",
)
"""Table 6: field test at 15 km/h, one best-matched run per controller, RMS
[m/s^2, rad/s^2]."""

FIG8 = PaperTable(
    "Fig. 8",
    _frozen(
        {
            "AFSA": {"error_rate": 18.1},
            "BP": {"error_rate": 10.3},
            "PSO-BP": {"error_rate": 8.5},
            "AFSA-BP": {"error_rate": 3.9},
        }
    ),
    note="final training error rate of the FNN; the paper does not define the target",
)
"""Fig. 8 (text of section 2.3.3): final FNN training error rate by method [%]."""

FIG5 = PaperTable(
    "Fig. 5",
    _frozen({"sprung": {"er": 79.22}, "unsprung": {"er": 81.62}}),
    note="Er of Eq. (9), sprung and unsprung mass velocity",
)
"""Fig. 5 (text of section 2.2.1): observer tracking index Er of Eq. (9) [%]."""

PAPER_VALUES: Mapping[str, PaperTable] = MappingProxyType(
    {"table3": TABLE3, "table4": TABLE4, "table6": TABLE6, "fig8": FIG8, "fig5": FIG5}
)
"""Every table above by key (``table3``, ``table4``, ``table6``, ``fig8``, ``fig5``)."""


def paper_table(key: str) -> PaperTable:
    """One of :data:`PAPER_VALUES` by key.

    Raises
    ------
    ParameterError
        ``key`` is not one of them.
    """
    if key not in PAPER_VALUES:
        raise unknown_name("paper table", key, list(PAPER_VALUES))
    return PAPER_VALUES[key]


# --- calibration targets and views by fieldkit's names ---------------------------------
TABLE3_PASSIVE: tuple[float, float, float] = (
    TABLE3.values["passive"][_B],
    TABLE3.values["passive"][_P],
    TABLE3.values["passive"][_R],
)
"""Calibration target: Table 3, passive ptp over the first 10 s: body [m/s^2], pitch, roll
[rad/s^2]."""
TABLE4_PASSIVE: tuple[float, float, float] = (
    TABLE4.values["passive"][_B],
    TABLE4.values["passive"][_P],
    TABLE4.values["passive"][_R],
)
"""Calibration target: Table 4, passive RMS: body [m/s^2], pitch, roll [rad/s^2]."""
TABLE6_PASSIVE: tuple[float, float, float] = (
    TABLE6.values["passive"][_B],
    TABLE6.values["passive"][_P],
    TABLE6.values["passive"][_R],
)
"""Calibration target: Table 6, passive field RMS: body [m/s^2], pitch, roll [rad/s^2]."""

FIG8_LABELS: Mapping[str, str] = MappingProxyType(
    {"afsa": "AFSA", "bp": "BP", "pso-bp": "PSO-BP", "afsa-bp": "AFSA-BP"}
)
"""fieldkit's training method -> the row of :data:`FIG8`."""
PAPER_FINAL_ERROR_RATE_PCT: Mapping[str, float] = MappingProxyType(
    {m: FIG8.values[label]["error_rate"] for m, label in FIG8_LABELS.items()}
)
"""Fig. 8's final error rate by fieldkit's training method [%]; the paper defines neither
its target e' nor its error rate."""

PAPER_ER_SPRUNG_PCT: float = FIG5.values["sprung"]["er"]
"""Er of the sprung mass velocity estimate reported with Fig. 5 [%]."""
PAPER_ER_UNSPRUNG_PCT: float = FIG5.values["unsprung"]["er"]
"""Er of the unsprung mass velocity estimate reported with Fig. 5 [%]."""


def body_row_text(values: Sequence[float]) -> str:
    """A body/pitch/roll triple as the paper prints it, with units:
    ``"1.471 m/s^2, 1.535 rad/s^2, 0.430 rad/s^2"``."""
    b, p, r = values
    return f"{b:.3f} m/s^2, {p:.3f} rad/s^2, {r:.3f} rad/s^2"
