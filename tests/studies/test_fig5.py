"""Fig. 5 study: the nonlinear observer beside the linear one on the simulated plant."""

from __future__ import annotations

import pandas as pd
import pytest

from fieldkit.core.errors import FieldkitError
from fieldkit.studies.fig5 import fig5_lines, fig5_table


@pytest.fixture(scope="module")
def table() -> pd.DataFrame:
    return fig5_table(1, scenarios=("passive",), duration_s=10.0)


def test_nonlinear_observer_reaches_90_on_every_corner(table: pd.DataFrame) -> None:
    part = table.loc["passive"]
    for q in ("sprung velocity", "unsprung velocity"):
        assert float(part["er_min_pct"].to_dict()[q]) > 90.0
        assert float(part["er_pct"].to_dict()[q]) > float(part["linear_er_pct"].to_dict()[q])
    assert float(part["paper_er_pct"].to_dict()["sprung velocity"]) == pytest.approx(79.22)


def test_printed_lines_start_with_the_quantity(table: pd.DataFrame) -> None:
    lines = fig5_lines(table)
    row = next(line for line in lines if line.startswith("unsprung velocity"))
    first = float(row.removeprefix("unsprung velocity").split()[0])
    want = float(table["er_pct"].to_dict()[("passive", "unsprung velocity")])
    assert first == pytest.approx(want, abs=0.01)


def test_unknown_observer_is_refused() -> None:
    with pytest.raises(FieldkitError, match="observer"):
        fig5_table(1, observer="magic")
