"""Checks over every run of a campaign: the Kalman observer (Er of Eq. 9 where the campaign
holds truth), open-loop controller replay, and the closed-loop prediction over the road
reconstructed under the best passive run, one table each (:class:`RunChecks`).

One bad run never stops a table: its row holds the error message instead. What each check
answers: ``docs/checks.md``.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import pandas as pd

from fieldkit.core.errors import FieldkitError
from fieldkit.core.executor import map_runs
from fieldkit.core.run import VALVE_LOG_KEY
from fieldkit.plant.field import FieldEffects, apply_effects
from fieldkit.plant.params import get_preset
from fieldkit.store.runstore import RunStore, worker_store

if TYPE_CHECKING:
    from fieldkit.core.executor import Executor
    from fieldkit.core.run import Run
    from fieldkit.plant.params import PlantParams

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
    observer_detail: pd.DataFrame = field(default_factory=pd.DataFrame)
    """One row per run and estimated quantity where truth exists: Er [%] per corner, the
    corners' mean and worst, band-limited (body 0.5-4 Hz, wheel hop 5-15 Hz)."""


def _truth_files(campaign_dir: Path | None) -> dict[str, Path]:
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


def observer_row(
    run: Run, plant: PlantParams, truth: Path | None = None, observer: str = "auto"
) -> dict[str, object]:
    """The observer on one run: which observer and sensors, Er [%] (Eq. 9, the corners' mean
    and the worst corner; band-limited in the body band for the sprung and the wheel-hop
    band for the unsprung velocity) where ``truth`` is given, the RMS sprung velocity
    estimate [m/s]; an ``error`` message instead when it fails. The per-corner, per-quantity
    figures ride along under ``"detail"`` (a list of rows, :func:`observer_detail`)."""
    from fieldkit.checks.observe import observe_run

    row: dict[str, object] = {
        "run": run.meta.run_id,
        "controller": run.meta.controller,
        "observer": "",
    }
    try:
        res = observe_run(run, plant, truth=truth, gaps="interpolate", observer=observer)
        row["observer"] = str(res.meta.get("observer", observer))
        if truth is not None:
            rep = res.er_report(float(res.t_s[0]) + OBSERVER_SKIP_S)
            vals: dict[str, dict[str, float]] = {
                str(q): {str(k): float(v) for k, v in cols.items()}
                for q, cols in rep.to_dict(orient="index").items()
            }
            for key, quantity in (("sprung", "sprung velocity"), ("unsprung", "unsprung velocity")):
                row[f"er_{key}_pct"] = vals[quantity]["er_pct"]
                row[f"er_{key}_min_pct"] = vals[quantity]["er_min_pct"]
            row["er_sprung_body_band_pct"] = vals["sprung velocity"]["body_band_er_pct"]
            row["er_unsprung_wheel_band_pct"] = vals["unsprung velocity"]["wheel_band_er_pct"]
            row["detail"] = observer_detail(run, rep)
        frame = res.to_pandas()
        vs = [c for c in frame.columns if c.startswith("vs_") and not c.endswith("_true")]
        row["rms_sprung_velocity_mps"] = float((frame[vs] ** 2).mean().mean() ** 0.5)
        row["error"] = ""
    except FieldkitError as err:
        row["error"] = str(err)
    return row


OBSERVER_SKIP_S = 1.0
"""Start-up time of each run left out of the observer's Er [s]."""


def observer_detail(run: Run, report: pd.DataFrame) -> list[dict[str, object]]:
    """Rows (run, controller, quantity, then the columns of
    :meth:`~fieldkit.control.observer_result.ObserverResult.er_report`) of one run."""
    return [
        {
            "run": run.meta.run_id,
            "controller": run.meta.controller,
            "quantity": str(q),
            **{str(k): v for k, v in vals.items()},
        }
        for q, vals in report.to_dict(orient="index").items()
    ]


def replay_row(run: Run, plant: PlantParams, actuator: str) -> dict[str, object]:
    """Open-loop replay of one active run through the controller it logged: the mean over
    the corners of every agreement figure; an ``error`` message instead when it fails."""
    from fieldkit.checks.replay import replay_open_loop

    row: dict[str, object] = {"run": run.meta.run_id, "controller": run.meta.controller}
    try:
        logged = str(run.meta.extra.get(VALVE_LOG_KEY, "spool"))
        rep = replay_open_loop(run, run.meta.controller, plant, actuator=actuator, logged=logged)
        agree = rep.agreement()
        for col in agree.columns:
            row[f"mean_{col}"] = float(agree[col].to_numpy()[-1])  # the "mean" row
        row["error"] = ""
    except FieldkitError as err:
        row["error"] = str(err)
    return row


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


@dataclass(frozen=True)
class CheckItem:
    """One per-run check: a run (held, or read from the
    store at ``store_root`` by ``run_id``), which check (``"observer"`` or ``"replay"``),
    the plant preset, the actuator and the truth file."""

    store_root: str | None
    run_id: str
    check: str
    plant_preset: str = "paper"
    actuator: str = "valve"
    truth: str | None = None
    run: Run | None = None
    observer: str = "auto"
    """Observer of the observer check (``fieldkit.checks.observe.OBSERVERS``)."""
    vehicle: FieldEffects | None = None
    """Field effects the observer's plant carries (identified from the recordings,
    :mod:`fieldkit.checks.identify`); None: the design model."""

    def __str__(self) -> str:
        return f"{self.check} check of run {self.run_id}"


def check_task(item: CheckItem) -> dict[str, object]:
    """Run one check (:func:`observer_row` or
    :func:`replay_row`) on a run."""
    run = item.run if item.run is not None else worker_store(str(item.store_root)).get(item.run_id)
    plant = get_preset(item.plant_preset)
    if item.check == "observer":
        obs_plant = plant if item.vehicle is None else apply_effects(plant, item.vehicle)
        row = observer_row(run, obs_plant, Path(item.truth) if item.truth else None, item.observer)
        row["observer_plant"] = (
            "design model" if item.vehicle is None else "design model + identified field effects"
        )
        return row
    return replay_row(run, plant, item.actuator)


def checks_on(
    executor: Executor | None,
    source: RunStore | Sequence[Run],
    observer_ids: Sequence[str],
    replay_ids: Sequence[str],
    *,
    plant_preset: str = "paper",
    actuator: str = "valve",
    truth: dict[str, str] | None = None,
    observer: str = "auto",
    vehicle: FieldEffects | None = None,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The report's observer and open-loop replay checks, one task per run, in run order:
    the observer table and the replay table of :func:`run_checks`.

    ``source`` is the store each task reads its run from (the workers must reach its
    path), or the runs themselves, handed to the tasks.
    """
    if isinstance(source, RunStore):
        root: str | None = str(source.root.absolute())
        held: dict[str, Run] = {}
    else:
        root, held = None, {r.meta.run_id: r for r in source}

    def item(run_id: str, check: str, truth_file: str | None) -> CheckItem:
        return CheckItem(
            root,
            run_id,
            check,
            plant_preset,
            actuator,
            truth_file,
            held.get(run_id),
            observer,
            vehicle,
        )

    items = [item(r, "observer", (truth or {}).get(r)) for r in observer_ids]
    items += [item(r, "replay", None) for r in replay_ids]
    rows = map_runs(executor, check_task, items)
    n = len(observer_ids)
    table = pd.DataFrame([{k: v for k, v in r.items() if k != "detail"} for r in rows[:n]])
    table.attrs["detail"] = split_detail(rows[:n])  # per run and quantity: observer_detail
    return table, pd.DataFrame(rows[n:])


def split_detail(rows: Sequence[dict[str, object]]) -> pd.DataFrame:
    """The per-quantity detail rows the observer rows carry, as one table."""
    out: list[dict[str, object]] = []
    for r in rows:
        detail = r.get("detail")
        if isinstance(detail, list):
            out.extend(detail)
    return pd.DataFrame(out)


def run_checks(
    runs: Sequence[Run],
    selected: Mapping[str, str],
    *,
    plant_preset: str = "paper",
    actuator: str = "valve",
    campaign_dir: Path | None = None,
    executor: Executor | None = None,
    store: RunStore | None = None,
    observer: str = "auto",
    vehicle: FieldEffects | None = None,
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
    executor
        Where the per-run observer and replay checks run, one task per run
        (:func:`checks_on`; None: this process); the tables do not
        depend on it.
    store
        The store ``runs`` come from, which each task then reads its run from (the workers
        must reach its path); None hands the runs themselves to the tasks.
    observer
        Observer of the observer check: ``"linear"``, ``"nonlinear"`` or ``"auto"`` (the
        best each run's sensors support, stated per row; ``fieldkit.checks.observe``).
    vehicle
        Field effects identified from the recordings that the observer's plant carries
        (:func:`fieldkit.checks.identify.identify_effects`); None: the design model.
    """
    plant = get_preset(plant_preset)
    usable = [r for r in runs if r.usable]
    truth = _truth_files(campaign_dir)
    obs_table, replay = checks_on(
        executor,
        store if store is not None else usable,
        [r.meta.run_id for r in usable],
        [r.meta.run_id for r in usable if r.meta.controller in ACTIVE],
        plant_preset=plant_preset,
        actuator=actuator,
        truth={k: str(v) for k, v in truth.items()},
        observer=observer,
        vehicle=vehicle,
    )
    detail = obs_table.attrs.pop("detail", pd.DataFrame())
    by_id = {r.meta.run_id: r for r in runs}
    best = {c: by_id[i] for c, i in selected.items() if i in by_id}
    if "passive" in best:
        try:
            closed = closed_loop_table(best["passive"], best, plant, actuator)
        except FieldkitError as err:
            closed = pd.DataFrame({"error": [str(err)]})
    else:
        closed = pd.DataFrame({"error": ["no best-matched passive run to reconstruct from"]})
    return RunChecks(obs_table, replay, closed, detail)
