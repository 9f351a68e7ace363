"""The gap between simulation and field: a waterfall from the design model's promise to the
measured improvement, through each identified field effect.

:func:`field_gap` reconstructs the road under every usable run
(:func:`~fieldkit.checks.road_reconstruction.reconstruct_road`), replays the run's own
controller over it (:func:`~fieldkit.checks.closed_loop.closed_loop_replay`) first on the
design model (step ``model``), then with the identified field effects
(:func:`fieldkit.checks.identify.identify_effects`) added cumulatively in the order of
:data:`fieldkit.plant.field.EFFECT_NAMES`, and sets the all-runs improvement of each step
beside the measured one of Table 6's all-runs row
(:meth:`fieldkit.analysis.field.FieldResults.all_runs_table`). Improvements in % (RMS of
body [m/s^2], pitch and roll [rad/s^2] acceleration against passive). Method, window and
measured figures: ``docs/field.md``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
import pandas as pd

from fieldkit.checks.road_reconstruction import RoadReconstructionSettings
from fieldkit.core.errors import AnalysisError, ParameterError
from fieldkit.core.executor import Executor, executor_from_options, map_runs
from fieldkit.core.signals import BODY_SIGNALS
from fieldkit.plant.field import EFFECT_NAMES, FieldEffects, apply_effects, without_valve_side
from fieldkit.plant.params import PlantParams
from fieldkit.store.runstore import RunStore, worker_store

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from fieldkit.control.base import Controller

AXES: Mapping[str, str] = {"body_acc": "body", "pitch_acc": "pitch", "roll_acc": "roll"}
"""Axis name of each ride channel in the waterfall (``waterfall.csv``'s ``axis``)."""
MODEL_STEP = "model"
"""The design model's replay on the reconstructed roads."""
MEASURED_STEP = "measured"
"""Table 6's all-runs improvement of the recorded runs."""
WATERFALL_COLUMNS = ("controller", "axis", "step", "improvement_pct")
"""Columns of :attr:`FieldGap.waterfall` (and ``waterfall.csv``)."""
EFFECTS_COLUMNS = ("effect", "value", "unit", "uncertainty")
"""Leading columns of :attr:`FieldGap.effects` (and ``effects.csv``)."""
BASELINE = "passive"
"""Controller the improvements refer to."""


class _Estimate(Protocol):
    """What the gap reads of one identified effect (``fieldkit.checks.identify``)."""

    @property
    def name(self) -> str: ...
    @property
    def value(self) -> float: ...
    @property
    def identifiable(self) -> bool: ...
    @property
    def reason(self) -> str: ...


class IdentifiedEffects(Protocol):
    """What the gap reads of an identification (``IdentifiedVehicle``)."""

    @property
    def effects(self) -> Mapping[str, _Estimate]: ...
    @property
    def per_run_payload_kg(self) -> Mapping[str, float]: ...
    def field_effects(self, names: Sequence[str]) -> FieldEffects: ...
    def table(self) -> pd.DataFrame: ...


@dataclass(frozen=True)
class GapSettings:
    """How :func:`field_gap` replays.

    Attributes
    ----------
    road
        The road reconstruction. Its low-pass sits at 25 Hz, not the reconstruction's 15 Hz
        default: the ride RMS the replay predicts is broadband, and what an active
        controller leaves of it lies largely above 10 Hz, so a road cut at 15 Hz
        underpredicts the active RMS (5-15 %) more than the passive; above ~25 Hz the
        deflection sensor's noise, amplified by ``m_u d''``, adds more than the road
        (measured against the replay on the true road: ``docs/field.md``).
    fs_hz
        Simulation rate [Hz] (the controllers' rate must divide it).
    ramp_s, settle_s
        Fade-in of the road and settling before the metric window [s]
        (:func:`~fieldkit.checks.closed_loop.closed_loop_replay`).
    runs_per_controller
        Replay a seeded subset of this many usable runs per controller (None: every usable
        run); the measured step always uses every usable run.
    seed
        Seed of that subset.
    """

    road: RoadReconstructionSettings = field(
        default_factory=lambda: RoadReconstructionSettings(lowpass_hz=25.0)
    )
    fs_hz: float = 1000.0
    ramp_s: float = 2.0
    settle_s: float = 1.0
    runs_per_controller: int | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        if self.runs_per_controller is not None and self.runs_per_controller < 2:
            raise ParameterError(
                f"GapSettings.runs_per_controller = {self.runs_per_controller!r} must be >= 2 "
                "(or None: every usable run)"
            )


@dataclass(frozen=True)
class ReplayItem:
    """One run's replay task: the run by store root and id, its controller and actuator,
    the design plant, the plant the road is reconstructed with (the design plant with the
    identified tyre) and the field effects of each step (None: the design model)."""

    store_root: str
    run_id: str
    controller: str
    actuator: str
    plant: PlantParams
    road_plant: PlantParams
    steps: tuple[tuple[str, FieldEffects | None], ...]
    settings: GapSettings


_CONTROLLERS: dict[tuple[str, str, str], Controller | None] = {}


def _controller(name: str, actuator: str, plant: PlantParams) -> Controller | None:
    """The named controller as designed on ``plant`` (built once per process)."""
    key = (name, actuator, plant.name)
    if key not in _CONTROLLERS:
        from fieldkit.control.registry import get_controller

        if len(_CONTROLLERS) > 8:
            _CONTROLLERS.clear()
        _CONTROLLERS[key] = (
            None if name == BASELINE else get_controller(name, actuator=actuator, plant=plant)
        )
    return _CONTROLLERS[key]


def replay_task(item: ReplayItem) -> dict[str, Any]:
    """Reconstruct the road under one stored run and replay its controller over it once per
    step; predicted RMS [m/s^2, rad/s^2] by step, and the metric window [s]. A run whose road
    cannot be reconstructed (a channel missing) gives ``error``, the reason."""
    from fieldkit.checks.closed_loop import closed_loop_replay
    from fieldkit.checks.road_reconstruction import reconstruct_road

    run = worker_store(item.store_root).get(item.run_id)
    st = item.settings
    try:
        road = reconstruct_road(run, item.road_plant, st.road)
    except AnalysisError as err:
        return {"run_id": item.run_id, "controller": item.controller, "error": str(err)}
    ctrl = _controller(item.controller, item.actuator, item.plant)
    out: dict[str, dict[str, float]] = {}
    window = (float("nan"), float("nan"))
    done: dict[FieldEffects | None, dict[str, float]] = {}
    for step, fe in item.steps:
        if fe not in done:
            plant = item.plant if fe is None or fe.is_design else apply_effects(item.plant, fe)
            rep = closed_loop_replay(
                road,
                plant,
                [ctrl if ctrl is not None else BASELINE],
                actuator=item.actuator,
                ramp_s=st.ramp_s,
                settle_s=st.settle_s,
                fs_hz=st.fs_hz,
            )
            row = rep.table.iloc[0]
            done[fe] = {s: float(row[f"pred_rms_{s}"]) for s in BODY_SIGNALS}
            window = rep.window_s
        out[step] = done[fe]
    return {"run_id": item.run_id, "controller": item.controller, "rms": out, "window": window}


@dataclass(frozen=True)
class FieldGap:
    """The waterfall from the design model's promise to the measured improvement.

    Attributes
    ----------
    effects
        The identified effects, one row per effect: ``effect, value, unit, uncertainty``
        (the effect's unit), then ``identifiable, reason, n_runs``.
    waterfall
        ``controller, axis, step, improvement_pct`` [%]: per active controller and axis
        (``body``, ``pitch``, ``roll``) the steps ``model``, each identified effect
        (cumulative, in :data:`~fieldkit.plant.field.EFFECT_NAMES` order) and ``measured``.
    residual
        ``controller, axis, residual_pct`` [points]: measured minus the last cumulative step.
    predicted_rms
        ``run_id, controller, step`` and the predicted RMS of each ride channel
        (``body_acc`` [m/s^2], ``pitch_acc``, ``roll_acc`` [rad/s^2]) per replayed run.
    runs
        The replayed run ids.
    actuator
        The actuator model replayed.
    notes
        What was left out and why (effects that cannot be identified, excluded runs).
    """

    effects: pd.DataFrame
    waterfall: pd.DataFrame
    residual: pd.DataFrame
    predicted_rms: pd.DataFrame
    runs: tuple[str, ...]
    actuator: str
    notes: tuple[str, ...] = ()
    settings: GapSettings = field(default_factory=GapSettings)

    @property
    def steps(self) -> tuple[str, ...]:
        """The waterfall's steps in order."""
        return tuple(dict.fromkeys(self.waterfall["step"]))

    @property
    def controllers(self) -> tuple[str, ...]:
        """The active controllers in table order."""
        return tuple(dict.fromkeys(self.waterfall["controller"]))

    def table(self) -> pd.DataFrame:
        """One row per controller and axis, one column per step, then ``residual`` [%]."""
        wide = self.waterfall.pivot(
            index=["controller", "axis"], columns="step", values="improvement_pct"
        )
        wide = wide.reindex(columns=list(self.steps))
        order = [(c, a) for c in self.controllers for a in AXES.values()]
        wide = wide.reindex(order)
        res = self.residual.set_index(["controller", "axis"])["residual_pct"]
        wide["residual"] = res.reindex(order).to_numpy()
        wide.columns.name = None
        return wide

    def __str__(self) -> str:
        wide = self.table()
        head = (
            f"gap between simulation and field: RMS improvement over {BASELINE} [%], "
            f"replayed {len(self.runs)} runs (actuator model: {self.actuator}); steps "
            "cumulative"
        )
        cols = list(wide.columns)
        width = max(9, *(len(c) + 1 for c in cols))
        lines = [head, f"{'controller':<14}{'axis':<7}" + "".join(f"{c:>{width}}" for c in cols)]
        for key, row in wide.iterrows():
            ctrl, axis = (str(k) for k in key) if isinstance(key, tuple) else (str(key), "")
            vals = "".join(f"{v:>{width}.1f}" if np.isfinite(v) else f"{'-':>{width}}" for v in row)
            lines.append(f"{ctrl!s:<14}{axis!s:<7}{vals}")
        lines.append("")
        lines.append("identified effects:")
        for _, e in self.effects.iterrows():
            if bool(e.get("identifiable", True)) and np.isfinite(e["value"]):
                unc = f" +- {e['uncertainty']:.3g}" if np.isfinite(e["uncertainty"]) else ""
                lines.append(f"  {e['effect']:<16}{e['value']:.4g}{unc} {e['unit']}")
            else:
                lines.append(f"  {e['effect']:<16}not identifiable: {e.get('reason', '')}")
        lines.extend(f"note: {n}" for n in self.notes)
        return "\n".join(lines)

    def plot(self) -> Figure:
        """Waterfall chart per controller (rows) and axis (columns): the model's bar, each
        effect's change as a floating bar (red: it loses improvement), the measured bar;
        values in % above each bar."""
        import matplotlib.pyplot as plt

        ctrls = self.controllers
        steps = self.steps
        fig, axes = plt.subplots(
            len(ctrls), 3, figsize=(10.0, 2.9 * len(ctrls)), squeeze=False, sharey="row"
        )
        wf = self.waterfall.set_index(["controller", "axis", "step"])["improvement_pct"]
        x = np.arange(len(steps))
        for i, c in enumerate(ctrls):
            for j, a in enumerate(AXES.values()):
                ax = axes[i][j]
                vals = [float(wf.get((c, a, s), np.nan)) for s in steps]
                prev = 0.0
                for k, (s, v) in enumerate(zip(steps, vals, strict=True)):
                    if not np.isfinite(v):
                        continue
                    if s in (MODEL_STEP, MEASURED_STEP):
                        ax.bar(k, v, 0.7, color="#4c72b0" if s == MODEL_STEP else "#55a868")
                    else:
                        color = "#c44e52" if v < prev else "#8172b2"
                        ax.bar(k, v - prev, 0.7, bottom=prev, color=color)
                    ax.text(k, v, f"{v:.1f}", ha="center", va="bottom", fontsize=7)
                    prev = v
                ax.set_xticks(x, list(steps), rotation=40, ha="right", fontsize=7)
                ax.margins(y=0.12)
                ax.axhline(0.0, color="k", lw=0.6)
                ax.grid(True, axis="y", alpha=0.3)
                ax.set_title(f"{c}, {a}", fontsize=9)
            axes[i][0].set_ylabel("RMS improvement [%]")
        fig.suptitle(
            f"from the design model's promise to the field (actuator: {self.actuator})",
            fontsize=9,
        )
        fig.tight_layout()
        return fig


def _effects_frame(identified: IdentifiedEffects) -> pd.DataFrame:
    table = identified.table()
    missing = [c for c in EFFECTS_COLUMNS if c not in table.columns]
    if missing:
        raise AnalysisError(f"identified effects table lacks column(s) {missing}")
    rest = [c for c in table.columns if c not in EFFECTS_COLUMNS]
    return table[[*EFFECTS_COLUMNS, *rest]].reset_index(drop=True)


def _subset(ids: Sequence[str], k: int | None, seed: int, key: str) -> list[str]:
    if k is None or len(ids) <= k:
        return list(ids)
    ss = np.random.SeedSequence([seed, *key.encode()])
    pick = np.random.default_rng(ss).choice(len(ids), size=k, replace=False)
    return [ids[i] for i in sorted(pick)]


def field_gap(
    store: RunStore,
    plant: PlantParams,
    *,
    workers: int | None = None,
    executor: Executor | None = None,
    identified: IdentifiedEffects | None = None,
    settings: GapSettings | None = None,
    campaign: str | None = None,
) -> FieldGap:
    """The waterfall of a store's runs from the design model to the measured improvement.

    Parameters
    ----------
    store
        The run store (the runs of one campaign: passive and one or more active controllers).
    plant
        The design model (its controllers are the shipped ones designed on it).
    workers
        Worker processes when no ``executor`` is given (None: every core; 1: this process).
    executor
        Where the per-run replays run (overrides ``workers``).
    identified
        The identified effects; None: :func:`fieldkit.checks.identify.identify_effects` on
        the same runs.
    settings
        Road reconstruction, simulation and subset settings.
    campaign
        Only this campaign of the store (None: every run).

    Raises
    ------
    AnalysisError
        The store holds no runs, no usable passive run or no usable active run.
    """
    from fieldkit.analysis.field import analyse_field, improvement_table
    from fieldkit.analysis.selection import select_best_runs
    from fieldkit.store.runstore import runs_from_store

    st = settings or GapSettings()
    runs = runs_from_store(store, campaign)
    if not runs:
        where = f" of campaign {campaign!r}" if campaign else ""
        raise AnalysisError(f"gap: store {store.root} holds no runs{where}; ingest a campaign")
    selection = select_best_runs(runs)
    if BASELINE not in selection.selected:
        raise AnalysisError(
            f"gap: store {store.root} has no usable {BASELINE!r} run, the baseline of every "
            "improvement; ingest the passive runs"
        )
    measured = analyse_field(runs, selection).all_runs_table()
    by_id = {r.meta.run_id: r for r in runs}
    usable = sorted(selection.candidates)
    ctrls = [c for c in measured.rows if c != BASELINE]
    if not ctrls:
        raise AnalysisError(f"gap: store {store.root} has no usable active run to compare")
    notes: list[str] = []
    n_excluded = len(runs) - len(usable)
    if n_excluded:
        notes.append(f"{n_excluded} run(s) excluded by the selection's gates (not replayed)")

    own_executor = executor is None
    ex = executor if executor is not None else executor_from_options(None, None, workers)
    try:
        if identified is None:
            from fieldkit.checks.identify import identify_effects

            identified = identify_effects(store, plant, run_ids=usable, executor=ex)
        steps: list[str] = []
        for name in EFFECT_NAMES:
            est = identified.effects.get(name)
            if est is None or not est.identifiable:
                why = est.reason if est is not None else "not in the identification"
                notes.append(
                    f"effect {name!r} not identifiable, left out of the waterfall: "
                    f"{why.removeprefix(f'{name}: ')}"
                )
                continue
            steps.append(name)
        replayed: list[str] = []
        for c in [BASELINE, *ctrls]:
            ids = [r for r in usable if by_id[r].meta.controller == c]
            replayed.extend(_subset(ids, st.runs_per_controller, st.seed, c))
        if st.runs_per_controller is not None:
            notes.append(
                f"replayed a seeded subset of at most {st.runs_per_controller} runs per "
                f"controller (seed {st.seed}); measured over every usable run"
            )
        payload = identified.per_run_payload_kg
        # the road is a fact of the field: reconstruct it with the identified tyre
        tyre = identified.field_effects(["tyre_stiffness"]) if "tyre_stiffness" in steps else None
        road_plant = plant if tyre is None or tyre.is_design else apply_effects(plant, tyre)
        items = []
        actuators = set()
        for rid in replayed:
            meta = by_id[rid].meta
            actuator = str(meta.extra.get("actuator", "valve"))
            actuators.add(actuator)
            plan: list[tuple[str, FieldEffects | None]] = [(MODEL_STEP, None)]
            for k in range(1, len(steps) + 1):
                fe = identified.field_effects(steps[:k])
                if "payload" in steps[:k] and rid in payload:
                    fe = dataclasses.replace(fe, payload_kg=float(payload[rid]))
                if meta.controller == BASELINE:
                    # the passive valves stay closed: a valve-side step is the step before
                    fe = without_valve_side(fe)
                plan.append((steps[k - 1], None if fe.is_design else fe))
            items.append(
                ReplayItem(
                    str(store.root.absolute()),
                    rid,
                    meta.controller,
                    actuator,
                    plant,
                    road_plant,
                    tuple(plan),
                    st,
                )
            )
        results = map_runs(ex, replay_task, items)
    finally:
        if own_executor:
            ex.close()

    rms_rows = []
    failed = [r for r in results if "error" in r]
    if failed:
        notes.append(
            f"{len(failed)} run(s) without a reconstructed road, not replayed: "
            + "; ".join(str(r["error"]) for r in failed[:3])
        )
    for res in results:
        for step, vals in res.get("rms", {}).items():
            rms_rows.append(
                {"run_id": res["run_id"], "controller": res["controller"], "step": step, **vals}
            )
    rms = pd.DataFrame(rms_rows, columns=["run_id", "controller", "step", *BODY_SIGNALS])
    rows: list[tuple[str, str, str, float]] = []
    have = set(rms["controller"])
    predicted = [c for c in ctrls if c in have] if BASELINE in have else []
    if len(predicted) < len(ctrls):
        notes.append(
            "no replay for "
            + ", ".join(c for c in [BASELINE, *ctrls] if c not in have)
            + ": the waterfall of "
            + ", ".join(c for c in ctrls if c not in predicted)
            + " carries the measured step only"
        )
    replay_steps = [MODEL_STEP, *steps] if predicted else []
    for step in replay_steps:
        sel = rms[rms["step"] == step]
        means = {
            str(c): {s: float(g[s].mean()) for s in BODY_SIGNALS}
            for c, g in sel.groupby("controller", sort=False)
        }
        imp = improvement_table(means, BASELINE)
        rows.extend((c, AXES[s], step, float(imp[c][s])) for c in predicted for s in BODY_SIGNALS)
    rows.extend(
        (c, AXES[s], MEASURED_STEP, float(measured.improvement_pct[c][s]))
        for c in ctrls
        for s in BODY_SIGNALS
    )
    waterfall = pd.DataFrame(rows, columns=list(WATERFALL_COLUMNS))
    order = {s: i for i, s in enumerate([MODEL_STEP, *steps, MEASURED_STEP])}
    waterfall = waterfall.sort_values(
        ["controller", "axis", "step"],
        key=lambda col: (
            col.map(order)
            if col.name == "step"
            else col.map(
                {c: i for i, c in enumerate(ctrls)}
                if col.name == "controller"
                else {a: i for i, a in enumerate(AXES.values())}
            )
        ),
        kind="stable",
    ).reset_index(drop=True)
    wf = waterfall.set_index(["controller", "axis", "step"])["improvement_pct"]
    last = replay_steps[-1] if replay_steps else None
    residual = pd.DataFrame(
        [
            (
                c,
                a,
                float(wf[(c, a, MEASURED_STEP)] - wf[(c, a, last)])
                if last is not None and c in predicted
                else float("nan"),
            )
            for c in ctrls
            for a in AXES.values()
        ],
        columns=["controller", "axis", "residual_pct"],
    )
    return FieldGap(
        effects=_effects_frame(identified),
        waterfall=waterfall,
        residual=residual,
        predicted_rms=rms,
        runs=tuple(replayed),
        actuator=", ".join(sorted(actuators)),
        notes=tuple(notes),
        settings=st,
    )
