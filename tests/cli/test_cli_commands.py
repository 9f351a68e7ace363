"""The CLI's commands end to end, against independent computations of the same numbers."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fieldkit.cli import main
from fieldkit.plant.road.profile import make_wheel_inputs

REPO = Path(__file__).resolve().parents[2]
SAMPLE = REPO / "recordings" / "sample"


def _printed_rms(text: str) -> dict[str, float]:
    rows = {}
    for line in text.splitlines():
        parts = line.split()
        if parts and parts[0] in ("body_acc", "pitch_acc", "roll_acc"):
            rows[parts[0]] = float(parts[1])
    return rows


def test_simulate_writes_the_contract_columns_and_prints_their_rms(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run.parquet"
    code = main(["simulate", "--road", "class-d", "--speed", "20", "--duration", "5",
                 "--seed", "3", "--out", str(out)])  # fmt: skip
    assert code == 0
    table = pd.read_parquet(out)
    required = {"t", "body_acc", "pitch_acc", "roll_acc"}
    required |= {f"{k}_{c}" for k in ("defl", "tyre_force") for c in ("fl", "fr", "rl", "rr")}
    assert required <= set(table.columns)
    assert table["t"].iloc[0] == 0.0
    assert np.allclose(np.diff(table["t"]), 1e-3)
    printed = _printed_rms(capsys.readouterr().out)
    for name, value in printed.items():
        rms = float(np.sqrt(np.mean(table[name].to_numpy() ** 2)))
        assert value == pytest.approx(rms, abs=5e-5)  # printed with 4 decimals


def test_road_writes_the_wheel_inputs(tmp_path: Path) -> None:
    out = tmp_path / "road.parquet"
    assert main(["road", "--class", "D", "--speed", "20", "--duration", "4", "--seed", "5",
                 "--out", str(out)]) == 0  # fmt: skip
    table = pd.read_parquet(out)
    assert list(table.columns) == ["t", "q_fl", "q_fr", "q_rl", "q_rr"]
    # the paper preset (the default) carries the paper road convention
    ref = make_wheel_inputs("class-d", 20 / 3.6, 4.0, seed=5, convention="paper")
    np.testing.assert_array_equal(table[["q_fl", "q_fr", "q_rl", "q_rr"]].to_numpy(), ref.q_m)
    assert not table.iloc[0, 1:].any()  # the roughness fades in from zero
    raw = tmp_path / "raw.parquet"
    assert main(["road", "--class", "D", "--speed", "20", "--duration", "4", "--seed", "5",
                 "--fade-in", "0", "--out", str(raw)]) == 0  # fmt: skip
    stationary = make_wheel_inputs(
        "class-d", 20 / 3.6, 4.0, seed=5, fade_in_s=0.0, convention="paper"
    )
    np.testing.assert_array_equal(
        pd.read_parquet(raw)[["q_fl", "q_fr", "q_rl", "q_rr"]].to_numpy(), stationary.q_m
    )


def test_a_bad_name_is_one_line_and_exit_2() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "fieldkit", "simulate", "--preset", "nope", "--duration", "1"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 2
    assert done.stderr.strip().count("\n") == 0
    assert "Traceback" not in done.stderr
    assert "unknown plant preset 'nope'; valid names are: ordinary, paper" in done.stderr


def test_ingest_exits_1_on_failed_recordings_and_skips_unchanged(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    campaign = tmp_path / "campaign"
    campaign.mkdir()
    for name in ("passive-00.mcap", "bp-ts-00.mcap"):
        shutil.copy(SAMPLE / name, campaign / name)
    (campaign / "broken.mcap").write_bytes(b"this is not an MCAP file")
    store = tmp_path / "store"
    assert main(["ingest", str(campaign), "--store", str(store), "--workers", "1"]) == 1
    first = capsys.readouterr().out
    assert "2 ok" in first
    assert "1 failed" in first
    assert "broken.mcap" in first
    assert main(["ingest", str(campaign), "--store", str(store), "--workers", "1"]) == 1
    assert "2 skipped" in capsys.readouterr().out


def test_ingest_of_a_missing_directory_is_a_usage_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["ingest", str(tmp_path / "nowhere"), "--store", str(tmp_path / "s")]) == 2
    assert "is not a directory of recordings" in capsys.readouterr().err


@pytest.mark.slow
def test_ingest_on_a_local_dask_cluster_equals_the_local_run(tmp_path: Path) -> None:
    from fieldkit.store import RunStore
    from fieldkit.store.fingerprint import store_fingerprint

    campaign = tmp_path / "campaign"
    campaign.mkdir()
    for name in ("passive-00.mcap", "bp-ts-00.mcap", "afsa-bp-ts-01.mcap"):
        shutil.copy(SAMPLE / name, campaign / name)
    local, dask = tmp_path / "local", tmp_path / "dask"
    assert main(["ingest", str(campaign), "--store", str(local), "--workers", "1"]) == 0
    assert main(["ingest", str(campaign), "--store", str(dask), "--cluster", "local:2"]) == 0
    assert store_fingerprint(RunStore(local)) == store_fingerprint(RunStore(dask))


def test_study_table3_prints_and_writes_the_table_and_its_costs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "t3.csv"
    assert main(["study", "table3", "--actuator", "ideal", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "Table 3" in text
    assert "what each controller costs" in text
    table = pd.read_csv(out, index_col=0)
    cost = pd.read_csv(tmp_path / "t3-cost.csv", index_col=0)
    assert list(table.index) == list(cost.index)
    assert cost.loc["passive", "RMS active force per corner [kN] fieldkit"] == 0.0
    assert cost.loc["lqr", "Peak strut deflection [mm] fieldkit"] > 0.0
    # the obstacle is deterministic: no settled-RMS columns on Table 3
    assert not any("after 2 s" in c for c in cost.columns)


def test_cost_table_is_the_studys_effort_in_display_units() -> None:
    from fieldkit.studies import tables as studies

    study = studies.comparison_study(["skyhook"], actuator="ideal", n_seeds=1, duration_s=4.0)
    cost = study.cost_table("t4-cost").to_pandas()
    eff = study.effort["skyhook"]
    assert cost.loc["skyhook", "RMS active force per corner [kN] fieldkit"] == pytest.approx(
        eff["rms_force_n"] / 1e3
    )
    assert cost.loc["skyhook", "RMS strut deflection [mm] fieldkit"] == pytest.approx(
        eff["rms_defl_m"] * 1e3
    )
    settled = study.settled_improvement_pct()["skyhook"]
    col = "Roll angle acceleration improvement after 2 s RMS [%] fieldkit"
    assert cost.loc["skyhook", col] == pytest.approx(settled[2])
