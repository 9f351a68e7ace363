"""Checks over every run of a campaign: the Kalman observer, open-loop controller replay,
and the closed-loop prediction over the road reconstructed under the best passive run.

These answer "can I trust the recording and the controller build?" beside the field
tables:

* **Observer** (§2.2.1): the steady-state Kalman observer on each usable run; where the
  campaign holds ground truth (a synthetic campaign's ``truth/``), the tracking index Er of
  Eq. (9) for sprung and unsprung velocity.
* **Open-loop replay**: each active run's recorded sensor streams fed through the
  controller it was logged with, compared with its logged valve commands.
* **Closed-loop replay**: the road under the best-matched passive run reconstructed from
  its strut pressures, deflections and accelerations, every controller replayed over it
  through the plant, the predicted improvement beside the measured one.

One bad run never stops the table: its row holds the error message instead.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import pandas as pd

from fieldkit.core.errors import FieldkitError

if TYPE_CHECKING:
    from fieldkit.core.executor import Executor
    from fieldkit.core.run import Run
    from fieldkit.plant.params import PlantParams
    from fieldkit.store import RunStore

ACTIVE = ("bp-ts", "afsa-bp-ts")
"""Controllers whose logged commands are replayed (the campaign's active ones)."""


@dataclass(frozen=True)
class RunChecks:
    """The three check tables of a campaign."""

    observer: pd.DataFrame
    """One row per run: Er [%] of sprung and unsprung velocity (mean of the corners) where
    truth exists, else the observer's RMS sprung velocity estimate [m/s]."""
    replay: pd.DataFrame
    """One row per active run: agreement of replayed and logged valve commands."""
    closed_loop: pd.DataFrame
    """Predicted against measured improvement over the reconstructed road."""


def truth_files(campaign_dir: Path | None) -> dict[str, Path]:
    """Run id -> truth Parquet of a synthetic campaign (empty for field data)."""
    if campaign_dir is None:
        return {}
    manifest = Path(campaign_dir) / "manifest.json"
    if not manifest.exists():
        return {}
    data = json.loads(manifest.read_text())
    out = {}
    for entry in data.get("runs", []):
        path = Path(campaign_dir) / str(entry.get("truth_file", ""))
        if entry.get("truth_file") and path.exists():
            out[str(entry["run_id"])] = path
    return out


def observer_row(run: Run, plant: PlantParams, truth: Path | None = None) -> dict[str, object]:
    """The observer on one run: Er [%] (mean over the corners) where ``truth`` is given,
    the RMS sprung velocity estimate [m/s]; an ``error`` message instead when it fails."""
    from fieldkit.checks.observe import er_summary, observe_run

    row: dict[str, object] = {"run": run.meta.run_id, "controller": run.meta.controller}
    try:
        res = observe_run(run, plant, truth=truth, gaps="interpolate")
        if truth is not None:
            er = er_summary(res)
            row["er_sprung_pct"] = float(er["sprung_er_pct"].to_numpy()[-1])  # "mean" row
            row["er_unsprung_pct"] = float(er["unsprung_er_pct"].to_numpy()[-1])
        frame = res.to_pandas()
        vs = [c for c in frame.columns if c.startswith("vs_") and not c.endswith("_true")]
        row["rms_sprung_velocity_mps"] = float((frame[vs] ** 2).mean().mean() ** 0.5)
        row["error"] = ""
    except FieldkitError as err:
        row["error"] = str(err)
    return row


def replay_row(run: Run, plant: PlantParams, actuator: str) -> dict[str, object]:
    """Open-loop replay of one active run through the controller it logged: the mean over
    the corners of every agreement figure; an ``error`` message instead when it fails."""
    from fieldkit.checks.replay import replay_open_loop

    row: dict[str, object] = {"run": run.meta.run_id, "controller": run.meta.controller}
    try:
        rep = replay_open_loop(run, run.meta.controller, plant, actuator=actuator)
        agree = rep.agreement()
        for col in agree.columns:
            row[f"mean_{col}"] = float(agree[col].to_numpy()[-1])  # the "mean" row
        row["error"] = ""
    except FieldkitError as err:
        row["error"] = str(err)
    return row


def observer_table(
    runs: Sequence[Run], plant: PlantParams, truth: Mapping[str, Path] | None = None
) -> pd.DataFrame:
    """The observer on every run (see the module docstring)."""
    return pd.DataFrame([observer_row(r, plant, (truth or {}).get(r.meta.run_id)) for r in runs])


def replay_table(runs: Sequence[Run], plant: PlantParams, actuator: str) -> pd.DataFrame:
    """Open-loop replay of every active run through the controller it logged."""
    return pd.DataFrame(
        [replay_row(r, plant, actuator) for r in runs if r.meta.controller in ACTIVE]
    )


def closed_loop_table(
    passive_run: Run,
    measured: Mapping[str, Run],
    plant: PlantParams,
    actuator: str,
) -> pd.DataFrame:
    """Every controller replayed over the road reconstructed under ``passive_run``."""
    from fieldkit.checks.closed_loop import closed_loop_replay
    from fieldkit.checks.road_reconstruction import reconstruct_road

    road = reconstruct_road(passive_run, plant)
    replay = closed_loop_replay(
        road, plant, tuple(measured), actuator=actuator, measured=dict(measured)
    )
    return replay.to_pandas()


def run_checks(
    runs: Sequence[Run],
    selected: Mapping[str, str],
    *,
    plant_preset: str = "paper",
    actuator: str = "valve",
    campaign_dir: Path | None = None,
    executor: Executor | None = None,
    store: RunStore | None = None,
) -> RunChecks:
    """All three checks over a campaign's runs.

    Parameters
    ----------
    runs
        The campaign's runs.
    selected
        Controller -> run id of the best-matched run (from the selection).
    plant_preset
        Plant the observer and replays are built on.
    actuator
        The sprayer's actuator model (the campaign plan states it).
    campaign_dir
        Campaign directory; its ``manifest.json`` points at truth files when synthetic.
    executor, store
        With both: the per-run observer and replay checks run as one task per run on the
        executor (a process pool or a Dask cluster, :mod:`fieldkit.cluster`), each task
        reading its run from the store; the tables are the same as the local ones.
    """
    from fieldkit.plant.params import get_preset

    plant = get_preset(plant_preset)
    usable = [r for r in runs if r.usable]
    truth = truth_files(campaign_dir)
    if executor is not None and store is not None:
        from fieldkit.checks.tasks import checks_on

        observer, replay = checks_on(
            executor,
            store,
            [r.meta.run_id for r in usable],
            [r.meta.run_id for r in usable if r.meta.controller in ACTIVE],
            plant_preset=plant_preset,
            actuator=actuator,
            truth={k: str(v) for k, v in truth.items()},
        )
    else:
        observer = observer_table(usable, plant, truth)
        replay = replay_table(usable, plant, actuator)
    by_id = {r.meta.run_id: r for r in runs}
    best = {c: by_id[i] for c, i in selected.items() if i in by_id}
    if "passive" in best:
        try:
            closed = closed_loop_table(best["passive"], best, plant, actuator)
        except FieldkitError as err:
            closed = pd.DataFrame({"error": [str(err)]})
    else:
        closed = pd.DataFrame({"error": ["no best-matched passive run to reconstruct from"]})
    return RunChecks(observer, replay, closed)
