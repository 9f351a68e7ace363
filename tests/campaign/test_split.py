"""The split-logger campaign: same bytes for the same seed, every clock recovered from the
files within 1 ms and 10 ppm, and Table 6 from it equal to the single-file campaign's."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from fieldkit.analysis import select_best_runs
from fieldkit.analysis.field import analyse_field
from fieldkit.campaign.plan import default_plan, write_plan
from fieldkit.campaign.runs import plan_runs
from fieldkit.campaign.split import write_split
from fieldkit.campaign.synth import run_one
from fieldkit.cli import main
from fieldkit.recording import open_recording
from fieldkit.recording.channelmap import ChannelMap
from fieldkit.store import RunStore
from fieldkit.store.runstore import runs_from_store

SEED, RUNS, DURATION_S = 3, 2, 30.0


def test_same_seed_same_bytes(tmp_path: Path) -> None:
    plan = default_plan().with_runs(1)
    plan = dataclasses.replace(plan, runs=dataclasses.replace(plan.runs, duration_s=12.0))
    spec = plan_runs(plan)[0]
    a, b = tmp_path / "a", tmp_path / "b"
    ea, eb = run_one(plan, spec, a, write=write_split), run_one(plan, spec, b, write=write_split)
    assert ea == eb
    names = sorted(p.name for p in a.iterdir() if p.is_file())
    assert names == sorted(p.name for p in b.iterdir() if p.is_file())
    assert {".tdms", ".mcap", ".blf", ".toml", ".dbc"} <= {Path(n).suffix for n in names}
    for n in names:
        assert (a / n).read_bytes() == (b / n).read_bytes(), n
    # each file on its own clock, as the entry says
    stem = Path(ea["file"]).name.split(".", 1)[0]
    imu = open_recording(a / f"{stem}.imu.mcap").messages("/imu")
    daq = open_recording(a / f"{stem}.daq.tdms").analog()
    clock = ea["clocks"]["imu"]
    expected = daq.stamp_ns[0] + round(clock["offset_s"] * 1e9)
    assert abs(int(imu.stamp_ns[0]) - expected) < 1000
    can = open_recording(a / f"{stem}.can.blf", ChannelMap.load(a / "can.toml"))
    assert {"/can/GnssTime", "/vehicle/speed"} <= set(can.streams)
    assert 0.1 <= abs(ea["clocks"]["can"]["offset_s"]) <= 2.0


@pytest.fixture(scope="module")
def campaigns(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The same campaign (seed 3, 2 runs x 3 controllers of 30 s) as one file per run and as split
    loggers, each ingested with ``fieldkit ingest DIR --store STORE`` and nothing more."""
    root = tmp_path_factory.mktemp("split-campaign")
    plan = default_plan().with_runs(RUNS)  # the planned faults are on later runs
    plan = dataclasses.replace(plan, runs=dataclasses.replace(plan.runs, duration_s=DURATION_S))
    write_plan(plan, root / "plan.toml")
    out: dict[str, Path] = {}
    for kind, extra in (("single", []), ("split", ["--split-loggers"])):
        d, store = root / kind, root / f"{kind}-store"
        args = ["campaign", "simulate", "--out", str(d), "--seed", str(SEED)]
        args += ["--plan", str(root / "plan.toml")]
        assert main([*args, "--runs", str(RUNS), *extra]) == 0
        assert main(["ingest", str(d), "--store", str(store)]) == 0
        out[kind], out[f"{kind}-store"] = d, store
    return out


def _table6(store: Path) -> dict[str, dict[str, float]]:
    runs = runs_from_store(RunStore(store), None)
    return {
        k: dict(v) for k, v in analyse_field(runs, select_best_runs(runs)).table6().values.items()
    }


@pytest.mark.slow
def test_every_clock_is_recovered(campaigns: dict[str, Path]) -> None:
    manifest = json.loads((campaigns["split"] / "manifest.json").read_text())
    store = RunStore(campaigns["split-store"])
    errors: list[tuple[str, str, float, float]] = []
    for entry in manifest["runs"]:
        run = store.get(entry["run_id"])
        alignment: dict[str, Any] = run.meta.extra["alignment"]
        assert len(alignment) == 2
        for path, fit in alignment.items():
            key = "imu" if path.endswith(".imu.mcap") else "can"
            truth = entry["clocks"][key]
            assert fit["quality"] != "failed", (path, fit["reason"])
            errors.append(
                (entry["run_id"], key, fit["offset_s"] - truth["offset_s"],
                 fit["drift_ppm"] - truth["drift_ppm"])
            )  # fmt: skip
    off = np.array([e[2] for e in errors])
    drift = np.array([e[3] for e in errors])
    assert len(errors) == 2 * 3 * RUNS
    assert np.max(np.abs(off)) < 1e-3, errors
    assert np.max(np.abs(drift)) < 10.0, errors


@pytest.mark.slow
def test_table6_of_split_and_single_file_campaigns_agree(campaigns: dict[str, Path]) -> None:
    single, split = _table6(campaigns["single-store"]), _table6(campaigns["split-store"])
    assert single.keys() == split.keys()
    assert len(single) == 3
    for ctrl, row in single.items():
        for metric, value in row.items():
            assert split[ctrl][metric] == pytest.approx(value, rel=1e-3), (ctrl, metric)


@pytest.mark.slow
def test_split_files_are_not_ingested_alone(campaigns: dict[str, Path]) -> None:
    rows = RunStore(campaigns["split-store"]).catalog.rows(status="ok")
    assert len(rows) == 3 * RUNS
    assert all(r.source_file.endswith(".run.toml") for r in rows)
