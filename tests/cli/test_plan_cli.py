"""``fieldkit plan STORE``: the runs per controller the next trial needs, checked against
statsmodels' TTestIndPower within 1 run; its one-line errors."""

from __future__ import annotations

import contextlib
import io
import math
from pathlib import Path

import pandas as pd
import pytest
from statsmodels.stats.power import TTestIndPower

from fieldkit.analysis.planning import PlanSettings, plan_campaign
from fieldkit.analysis.selection import select_best_runs
from fieldkit.cli import main
from fieldkit.store import RunStore
from tests.analysis.selection_helpers import synthetic_runs


@pytest.fixture(scope="module")
def store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A store of the 5-run test campaign (3 runs excluded by the selection's gates)."""
    root = tmp_path_factory.mktemp("plan") / "store"
    st = RunStore(root)
    for run in synthetic_runs(n_per_controller=5):
        st.put(run)
    return root


@pytest.fixture(scope="module")
def default_out(store: Path) -> str:
    """What ``fieldkit plan STORE --half-width 2 --difference 5 --power 0.8`` prints."""
    buf = io.StringIO()
    args = ["plan", str(store), "--half-width", "2", "--difference", "5", "--power", "0.8"]
    with contextlib.redirect_stdout(buf):
        assert main(args) == 0
    return buf.getvalue()


@pytest.fixture(scope="module")
def plan(store: Path) -> pd.DataFrame:
    """The library's plan of the same store."""
    st = RunStore(store)
    runs = [st.get(m.run_id) for m in st.runs()]
    assert len(runs) == 15
    return plan_campaign(runs, select_best_runs(runs), settings=PlanSettings())


def _rows(out: str) -> list[list[str]]:
    lines = out.splitlines()
    assert lines[0].startswith("controller")
    assert set(lines[1]) <= {"-", " "}
    body = []
    for line in lines[2:]:
        if not line[:1].isalpha() or line.startswith("runs per controller"):
            break
        body.append(line.split())
    return body


def test_plan_prints_runs_needed(default_out: str, plan: pd.DataFrame) -> None:
    rows = _rows(default_out)
    assert len(rows) == 6  # 2 active controllers x 3 axes
    assert [r[0] for r in rows[::3]] == ["BP&T-S", "AFSA-BP&T-S"]  # the paper's order
    assert [r[1] for r in rows[:3]] == ["sprung-mass", "pitch", "roll"]
    # the printed numbers are the library's, and the power answer is statsmodels' within 1
    for printed, row in zip(rows, plan.itertuples(), strict=True):
        assert printed[2:5] == [str(row.n_baseline), "+", str(row.n_controller)]
        assert int(printed[-1]) == row.runs_for_power
        assert int(printed[-3]) == row.runs_for_half_width
        sd_b, sd_c = float(row.sd_baseline), float(row.sd_controller)
        d = float(row.difference) / math.sqrt((sd_b**2 + sd_c**2) / 2)
        ref = TTestIndPower().solve_power(effect_size=d, alpha=0.05, power=0.8, ratio=1.0)
        assert abs(int(printed[-1]) - float(ref)) <= 1.0


def test_plan_targets_change_the_answer(
    store: Path, default_out: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["plan", str(store), "--half-width", "4", "--power", "0.9"]) == 0
    out = capsys.readouterr().out
    assert "runs for +-4 pts" in out
    assert "runs for 90% power at 5 pts" in out
    wider, default = _rows(out), _rows(default_out)
    assert all(int(w[-3]) <= int(d[-3]) for w, d in zip(wider, default, strict=True))
    assert all(int(w[-1]) >= int(d[-1]) for w, d in zip(wider, default, strict=True))


def test_unknown_campaign_is_one_line(store: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plan", str(store), "--campaign", "nope"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "no campaign 'nope'" in err
    assert "synthetic" in err


def test_not_a_store(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plan", str(tmp_path)]) == 2
    assert "is not a run store" in capsys.readouterr().err


def test_too_few_runs_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    st = RunStore(tmp_path / "small")
    for run in synthetic_runs(n_per_controller=4):
        # passive: runs 2 and 3, of which 3 carries an error flag: one valid run
        if run.meta.controller != "passive" or run.meta.run_index >= 2:
            st.put(run)
    assert main(["plan", str(tmp_path / "small")]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "at least 2 valid runs per controller" in err
    assert "passive: 1" in err


def test_bad_power_is_usage_error(store: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["plan", str(store), "--power", "1.5"])
    assert exc.value.code == 2
    assert "between 0 and 1" in capsys.readouterr().err
