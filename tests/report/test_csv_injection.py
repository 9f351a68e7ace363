"""Report tables carry strings from recordings (run ids, controller names, operator notes):
in ``tables/*.csv`` none of them may reach a spreadsheet as a formula (issue 11, item 9)."""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

import pandas as pd
import pytest

from fieldkit.analysis.tables import FORMULA_PREFIXES, ComparisonTable, csv_safe
from fieldkit.core.run import Run
from fieldkit.store import RunStore
from tests.analysis.selection_helpers import synthetic_runs

EVIL = '=HYPERLINK("http://evil.example/","click")'


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def test_csv_safe_quotes_formula_strings_and_keeps_numbers() -> None:
    frame = pd.DataFrame(
        {
            "text": [EVIL, "+1+2", "-2+3", "@SUM(A1)", "\tx", "\ry", "-1.5", "plain", None],
            "value": [-1.5, 2.0, -3.0, 0.0, 1.0, -0.0, 7.0, -1e-9, 3.0],
        },
        index=pd.Index(["=a", "b", "c", "d", "e", "f", "g", "h", "i"], name="@run"),
    )
    out = csv_safe(frame)
    assert pd.isna(out["text"].iloc[-1])  # an empty cell stays empty
    assert list(out["text"].iloc[:-1]) == [
        "'" + EVIL,
        "'+1+2",
        "'-2+3",
        "'@SUM(A1)",
        "'\tx",
        "'\ry",
        "-1.5",  # a plain number in a string is harmless
        "plain",
    ]
    assert list(out["value"]) == list(frame["value"])  # numeric cells untouched, negatives too
    assert list(out.index) == ["'=a", *"bcdefghi"]
    assert out.index.name == "'@run"
    assert frame["text"].iloc[0] == EVIL  # the input is not changed


def test_comparison_table_csv_quotes_a_hostile_controller(tmp_path: Path) -> None:
    table = ComparisonTable.build(
        "t",
        "t",
        {"passive": {"body_acc": 1.0}, "=cmd|'/c calc'!A1": {"body_acc": 0.5}},
        paper=None,
    )
    text = table.to_csv(tmp_path / "t.csv").read_text(encoding="utf-8")
    assert "\n'=cmd|" in text
    assert "\n=cmd" not in text


@pytest.fixture(scope="module")
def hostile_store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A store of six runs whose metadata strings begin like spreadsheet formulas."""
    root = tmp_path_factory.mktemp("csv_injection") / "store"
    store = RunStore(root)
    for run in synthetic_runs(n_per_controller=2):
        meta = dataclasses.replace(
            run.meta,
            campaign="=2+5",
            run_id="=2+5/" + run.meta.run_id.split("/", 1)[1],
            extra={"firmware_version": EVIL, "operator_notes": "@SUM(1+1)", "sprayer": "-2+3"},
        )
        store.put(Run(meta, run.data, quality=run.quality))
    return root


def test_cli_report_tables_hold_no_formula(hostile_store: Path, tmp_path: Path) -> None:
    from tests.hostile import fieldkit_capped

    out = tmp_path / "report"
    res = fieldkit_capped("report", hostile_store, "--out", out, timeout_s=300)
    assert res.returncode == 0, res.stderr
    cells = []
    for path in sorted((out / "tables").glob("*.csv")):
        with path.open(encoding="utf-8", newline="") as fh:
            cells += [(path.name, c) for row in csv.reader(fh) for c in row]
    risky = [(name, c) for name, c in cells if c.startswith(FORMULA_PREFIXES) and not _is_number(c)]
    assert not risky, risky[:5]
    assert ("selection_scores.csv", "'=2+5/passive/00") in cells
    negatives = [c for _, c in cells if c.startswith("-") and _is_number(c)]
    assert negatives  # numeric cells keep their sign, unquoted
