"""The paper's published numbers (:mod:`fieldkit.core.paper`) against what they derive from.

The improvement rates of Tables 3, 4 and 6 are checked against the printed values they are
computed from; the four printed rates that do not follow are pinned, with the rate the
printed values give (docs/paper-readings.md). The row and metric keys are checked against
fieldkit's own names, the calibration targets against the printed passive rows.
"""

from __future__ import annotations

import dataclasses

import pytest

from fieldkit.control.registry import NAMES
from fieldkit.control.training.hybrid import METHODS
from fieldkit.core import paper
from fieldkit.core.errors import ParameterError
from fieldkit.core.signals import BODY_SIGNALS

BODY_TABLES = ("table3", "table4", "table6")
ROWS = ("passive", "bp-ts", "afsa-bp-ts")

# (table, row, metric) -> the rate [%] the printed values give, to 0.1 %
INCONSISTENT = {
    ("table3", "afsa-bp-ts", "roll_acc"): 47.0,
    ("table4", "bp-ts", "body_acc"): 18.9,
    ("table4", "afsa-bp-ts", "body_acc"): 27.5,
    ("table6", "bp-ts", "pitch_acc"): 9.9,
}


def _implied_pct(key: str, row: str, metric: str) -> float:
    values = paper.PAPER_VALUES[key].values
    p, a = values["passive"][metric], values[row][metric]
    return (p - a) / p * 100.0


@pytest.mark.parametrize("key", BODY_TABLES)
def test_printed_rates_follow_from_printed_values(key: str) -> None:
    """Every printed rate is (passive - active) / passive of the printed values to the
    0.1 % it is printed to, except the four the paper misprints."""
    table = paper.PAPER_VALUES[key]
    assert set(table.improvement_pct) == {"bp-ts", "afsa-bp-ts"}
    for row, rates in table.improvement_pct.items():
        assert tuple(rates) == BODY_SIGNALS
        for metric, printed in rates.items():
            implied = _implied_pct(key, row, metric)
            if (key, row, metric) in INCONSISTENT:
                assert round(implied, 1) == INCONSISTENT[key, row, metric]
                assert abs(printed - implied) > 0.3, (key, row, metric)
            else:
                # the values carry three decimals: the rate they give is good to ~0.06 %
                assert abs(printed - implied) <= 0.1, (key, row, metric, printed, implied)


def test_exactly_four_printed_rates_do_not_follow() -> None:
    found = {
        (key, row, metric)
        for key in BODY_TABLES
        for row, rates in paper.PAPER_VALUES[key].improvement_pct.items()
        for metric, printed in rates.items()
        if abs(printed - _implied_pct(key, row, metric)) > 0.1
    }
    assert found == set(INCONSISTENT)


@pytest.mark.parametrize("key", BODY_TABLES)
def test_body_tables_are_keyed_by_controller_and_body_signal(key: str) -> None:
    table = paper.PAPER_VALUES[key]
    assert tuple(table.values) == ROWS == paper.PAPER_CONTROLLERS
    assert set(ROWS) <= set(NAMES)  # the rows are fieldkit's controller names
    for row in ROWS:
        assert tuple(table.values[row]) == BODY_SIGNALS
        assert all(v > 0.0 for v in table.values[row].values())
        # every active controller lowers every metric (the paper's claim)
        if row != "passive":
            assert all(table.values[row][m] < table.values["passive"][m] for m in BODY_SIGNALS)


def test_calibration_targets_are_the_printed_passive_rows() -> None:
    # typed from the paper, independently of the tables
    assert paper.TABLE3_PASSIVE == (7.737, 4.322, 2.052)
    assert paper.TABLE4_PASSIVE == (1.471, 1.535, 0.430)
    assert paper.TABLE6_PASSIVE == (1.831, 0.923, 0.358)
    for key, target in (
        ("table3", paper.TABLE3_PASSIVE),
        ("table4", paper.TABLE4_PASSIVE),
        ("table6", paper.TABLE6_PASSIVE),
    ):
        assert paper.paper_table(key).row("passive") == target


def test_fig8_by_method_and_fig5() -> None:
    assert set(paper.FIG8_LABELS) == set(METHODS)
    assert set(paper.FIG8_LABELS.values()) == set(paper.FIG8.values)
    assert dict(paper.PAPER_FINAL_ERROR_RATE_PCT) == {
        "afsa": 18.1,
        "bp": 10.3,
        "pso-bp": 8.5,
        "afsa-bp": 3.9,
    }
    # the paper's ranking: the hybrid AFSA-BP best, AFSA alone worst
    rates = paper.PAPER_FINAL_ERROR_RATE_PCT
    assert sorted(rates, key=rates.__getitem__) == ["afsa-bp", "pso-bp", "bp", "afsa"]
    assert (paper.PAPER_ER_SPRUNG_PCT, paper.PAPER_ER_UNSPRUNG_PCT) == (79.22, 81.62)


def test_tables_are_read_only() -> None:
    with pytest.raises(TypeError):
        paper.TABLE4.values["passive"]["body_acc"] = 1.0  # type: ignore[index]
    with pytest.raises(TypeError):
        paper.PAPER_VALUES["table4"] = paper.TABLE6  # type: ignore[index]
    with pytest.raises(dataclasses.FrozenInstanceError):
        paper.TABLE4.source = "Table 5"  # type: ignore[misc]


def test_paper_table_lookup() -> None:
    assert set(paper.PAPER_VALUES) == {"table3", "table4", "table6", "fig8", "fig5"}
    assert paper.paper_table("table6") is paper.TABLE6
    with pytest.raises(ParameterError, match="valid names are: fig5, fig8, table3"):
        paper.paper_table("table5")


def test_body_row_text() -> None:
    assert paper.body_row_text(paper.TABLE4_PASSIVE) == (
        "1.471 m/s^2, 1.535 rad/s^2, 0.430 rad/s^2"
    )
