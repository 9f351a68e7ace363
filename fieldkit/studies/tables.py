"""The paper's controller studies: Tables 3-4 and Fig. 8, with the paper's numbers beside.

:func:`comparison_study` runs Table 3 (the obstacle, ptp over the first 10 s) or Table 4
(class D at 20 km/h, RMS over 50 s, evaluation seeds ``0..n_seeds-1``) for a set of
controllers under one actuator model, with the improvement rates, the control effort and
the paper's numbers (:mod:`fieldkit.core.paper`); :func:`fig8_study` the held-out error
rate of every training method over seeds. Evaluation seeds are 0..999, tuning and
training seeds >= 1000. Commands and readings: ``docs/studies.md`` (``fieldkit study
table4``, ``table3``, ``fig8``)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
import pandas as pd

from fieldkit.control.base import Controller
from fieldkit.control.training.hybrid import METHODS, TrainHyper, train
from fieldkit.control.training.target import ERROR_RATE_DEFINITION, TrainingData
from fieldkit.core.errors import ParameterError
from fieldkit.core.paper import FIG8_LABELS, paper_table
from fieldkit.core.signals import ACTUATORS, BODY_SIGNALS
from fieldkit.plant.params import PlantParams
from fieldkit.plant.road.profile import FADE_IN_S

if TYPE_CHECKING:
    from fieldkit.analysis.tables import ComparisonTable
    from fieldkit.plant.road.inputs import WheelInputs
    from fieldkit.sim.result import SimulationResult

TABLES: tuple[str, str] = ("table3", "table4")
"""Valid ``table`` names."""
TABLE_CONTROLLERS: tuple[str, ...] = ("passive", "bp-ts", "afsa-bp-ts", "skyhook", "lqr")
"""Rows of the shipped Tables 3-4 (registry names); see :func:`table_controllers`."""


def table_controllers(actuator: str) -> tuple[str, ...]:
    """Rows of Tables 3-4 for ``actuator``: :data:`TABLE_CONTROLLERS`, and after
    ``afsa-bp-ts`` the paper's two-input ``afsa-bp-ts-2in`` when the shipped default is the
    full-state structure (:mod:`fieldkit.sim.tuning.defaults`), so the table shows
    what the structure is worth."""
    from fieldkit.control.registry import TWO_INPUT, get_controller

    default = get_controller("afsa-bp-ts", actuator=actuator)
    if getattr(default, "structure", "two-input") == "two-input":
        return TABLE_CONTROLLERS
    at = TABLE_CONTROLLERS.index("afsa-bp-ts") + 1
    return (*TABLE_CONTROLLERS[:at], TWO_INPUT, *TABLE_CONTROLLERS[at:])


EFFORT_COLUMNS: tuple[str, ...] = (
    "rms_force_n",
    "max_force_n",
    "rms_flow_lpm",
    "rms_voltage_v",
    "mean_hydraulic_power_w",
    "mean_actuator_power_w",
    "rms_defl_m",
    "max_defl_m",
    "rms_tyre_dyn_n",
    "valve_saturated_pct",
)
"""Control effort per corner, averaged over corners and runs: RMS and peak active force
[N], RMS oil flow [L/min] (for the ideal actuator the flow ``A1 * v`` a cylinder would need
to follow the strut), RMS valve voltage [V] (0 for the ideal actuator), mean pump power
``Ps * Q`` into the lift valve [W] and mean mechanical power ``f * v`` the actuator delivers
to the strut motion [W]. Beside them the other two corners of the ride trade-off: the
suspension working space (RMS strut deflection [m], mean over corners, and the largest
deflection over the four corners [m]; every column, like the peak force, averaged over the
runs) and the road holding (RMS dynamic tyre
force [N]). Isolating the body costs stroke and tyre-load variation; a table of
accelerations alone would hide it. Last, the share of time the valve is fully open
(``|opening| >= 0.99``, [%], 0 for the ideal actuator): whether the valve's flow limit
binds at its stop (``docs/studies.md``, "What each controller costs")."""


# --- Fig. 8 ------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Fig8Result:
    """Error-rate histories of every method and seed (Fig. 8)."""

    histories: dict[str, np.ndarray]
    """method -> (n_seeds, n_iterations) held-out error rate [%]."""
    seeds: tuple[int, ...]
    data_description: dict[str, Any] = field(default_factory=dict)
    """Provenance of the training record."""

    def to_pandas(self) -> pd.DataFrame:
        """Final error rates: median, min, max over seeds, and the paper's value [%]."""
        paper = paper_table("fig8").values
        rows = []
        for m, h in self.histories.items():
            fin = h[:, -1]
            rows.append(
                {
                    "method": m,
                    "median_pct": float(np.median(fin)),
                    "min_pct": float(np.min(fin)),
                    "max_pct": float(np.max(fin)),
                    "paper_pct": float(paper[FIG8_LABELS[m]]["error_rate"]),
                    "n_seeds": len(fin),
                }
            )
        df = pd.DataFrame(rows).set_index("method")
        df["rank"] = df["median_pct"].rank(method="min").astype(int)
        df.attrs["error_rate_definition"] = ERROR_RATE_DEFINITION
        df.attrs["seeds"] = list(self.seeds)
        return df

    def curves(self) -> pd.DataFrame:
        """Median and spread (min, max) per iteration, long format."""
        out = []
        for m, h in self.histories.items():
            out.append(
                pd.DataFrame(
                    {
                        "method": m,
                        "iteration": np.arange(1, h.shape[1] + 1),
                        "median_pct": np.median(h, axis=0),
                        "min_pct": h.min(axis=0),
                        "max_pct": h.max(axis=0),
                    }
                )
            )
        return pd.concat(out, ignore_index=True)

    def __str__(self) -> str:
        df = self.to_pandas()
        lines = [
            f"Fig. 8: final held-out error rate over seeds {list(self.seeds)} [%]",
            f"  ({ERROR_RATE_DEFINITION})",
            df.to_string(float_format=lambda v: f"{v:.2f}"),
        ]
        return "\n".join(lines)


def fig8_data(actuator: str = "ideal", model: str = "afsa-bp-ts-2in") -> TrainingData:
    """The FNN training record of the shipped model ``model`` for ``actuator``: the
    closed-loop run of its classic variable universe on the training road of its provenance
    (:func:`fieldkit.sim.tuning.fuzzy.make_training_data`), the same samples
    ``fieldkit train --build-defaults`` trained it on.

    The default is the paper's two-input AFSA-BP&T-S (``afsa-bp-ts-2in``, the shipped
    default itself where that is two-input): Fig. 8 compares training methods on the
    paper's FNN. In the full-state structure the tuning leaves the heave and pitch channels
    idle (their inputs sit at the universe's centre or edge), so two thirds of that record
    carry no information about the expansion factors.
    """
    from fieldkit.control import model_io
    from fieldkit.control.registry import shipped_path
    from fieldkit.core.errors import unknown_name
    from fieldkit.sim.tuning.fuzzy import make_training_data, setup_from_dict

    if actuator not in ACTUATORS:
        raise unknown_name("actuator", actuator, ACTUATORS)
    ctrl, prov = model_io.load_with_provenance(shipped_path(model, actuator))
    return make_training_data(setup_from_dict(prov["tuning"]), ctrl)


def fig8_study(
    data: TrainingData,
    seeds: Sequence[int] = (0, 1, 2, 3, 4),
    hyper: TrainHyper | None = None,
    methods: Sequence[str] = METHODS,
) -> Fig8Result:
    """Train every method on ``data`` with every seed (Fig. 8).

    Parameters
    ----------
    data
        Training and held-out samples (e.g. :func:`fig8_data`).
    seeds
        Training seeds (at least 5 for a spread worth reading).
    hyper
        Hyper-parameters (defaults: those of the shipped models).
    methods
        Subset of :data:`~fieldkit.control.training.hybrid.METHODS`.
    """
    if len(seeds) < 1:
        raise ParameterError("fig8_study needs at least one seed (5 or more for a spread)")
    hist: dict[str, np.ndarray] = {}
    for m in methods:
        runs = [train(m, s, data, hyper).error_rate_pct for s in seeds]
        hist[m] = np.vstack(runs)
    return Fig8Result(hist, tuple(seeds), dict(data.description))


# --- Tables 3 and 4 ----------------------------------------------------------------------
COST_METRICS: tuple[tuple[str, str, str, float], ...] = (
    ("rms_force_n", "RMS active force per corner", "kN", 1e-3),
    ("max_force_n", "Peak active force", "kN", 1e-3),
    ("rms_flow_lpm", "RMS oil flow per corner", "L/min", 1.0),
    ("rms_voltage_v", "RMS valve voltage", "V", 1.0),
    ("mean_hydraulic_power_w", "Mean pump power per corner", "kW", 1e-3),
    ("mean_actuator_power_w", "Mean actuator power per corner", "kW", 1e-3),
    ("rms_defl_m", "RMS strut deflection", "mm", 1e3),
    ("max_defl_m", "Peak strut deflection", "mm", 1e3),
    ("rms_tyre_dyn_n", "RMS dynamic tyre force", "kN", 1e-3),
    ("valve_saturated_pct", "Time with the valve fully open", "%", 1.0),
)
"""Columns of :meth:`StudyResult.cost_table`: key of :data:`EFFORT_COLUMNS`, heading,
display unit, factor from the SI value."""
SETTLE_S = FADE_IN_S
"""Start of the settled Table 4 window [s], the end of the roads' fade-in
(:data:`fieldkit.plant.road.profile.FADE_IN_S` at the front wheels). The settled RMS, from
this time to the end, stays beside the 50 s RMS as the check that no start-up transient is
left (``docs/studies.md``, "The settled window")."""


@dataclass(frozen=True, eq=False)
class StudyResult:
    """The raw result of a Table 3 or 4 study under one actuator: per controller and run,
    the three body metrics, the control effort and (Table 4) the settled RMS.

    :meth:`to_report_table` and :meth:`cost_table` turn it into the report's
    :class:`fieldkit.analysis.tables.ComparisonTable` (fieldkit's values beside the
    paper's) and into the table of what each controller costs."""

    table: str
    """``"table3"`` or ``"table4"``."""
    actuator: str
    """Actuator model every row ran with."""
    values: dict[str, np.ndarray]
    """controller -> (n_runs, 3) body/pitch/roll metric [m/s^2, rad/s^2, rad/s^2]."""
    effort: dict[str, pd.Series]
    """controller -> mean control effort (:data:`EFFORT_COLUMNS`)."""
    seeds: tuple[int, ...] = ()
    """Road seeds of the runs (empty for the deterministic obstacle)."""
    settled: dict[str, np.ndarray] = field(default_factory=dict)
    """Table 4 only: controller -> (n_runs, 3) RMS from :data:`SETTLE_S` to the end."""
    duration_s: float = 50.0
    """Table 4's run length [s] (the paper's 50 s unless a shorter one was asked for)."""

    def settled_improvement_pct(self) -> dict[str, np.ndarray]:
        """controller -> improvement of the settled RMS against passive [%] (3,)."""
        if "passive" not in self.settled:
            return {}
        ref = self.settled["passive"].mean(axis=0)
        return {k: 100.0 * (1.0 - v.mean(axis=0) / ref) for k, v in self.settled.items()}

    @property
    def metric(self) -> str:
        """What the values are."""
        return "ptp over 0-10 s" if self.table == "table3" else f"RMS over {self.duration_s:g} s"

    def means(self) -> dict[str, np.ndarray]:
        """controller -> mean metric over the runs (3,)."""
        return {k: v.mean(axis=0) for k, v in self.values.items()}

    def j_cost(self) -> dict[str, float]:
        """controller -> J of Eq. (12) on the mean metrics (sum of the three)."""
        return {k: float(np.sum(v)) for k, v in self.means().items()}

    def paired_j(self, a: str, b: str) -> dict[str, float]:
        """``a`` against ``b`` on the same roads: per-road J of Eq. (12), the mean difference
        ``J_a - J_b``, its 95 % bootstrap CI and the exact paired sign-flip p-value
        (:func:`fieldkit.analysis.statistics.paired_permutation_test`)."""
        from fieldkit.analysis.statistics import bootstrap_ci, paired_permutation_test

        ja = self.values[a].sum(axis=1)
        jb = self.values[b].sum(axis=1)
        d = ja - jb
        test = paired_permutation_test(ja, jb)
        out = {"mean_diff": float(d.mean()), "p_value": float(test.p_value), "n": float(d.size)}
        if d.size >= 2 and np.ptp(d) > 0.0:
            ci = bootstrap_ci(d, method="percentile", name=f"J {a} - J {b}")
            out.update(ci_low=ci.low, ci_high=ci.high)
        else:
            out.update(ci_low=float(d.mean()), ci_high=float(d.mean()))
        return out

    def notes(self) -> list[str]:
        """The table's notes: actuator, metric, and the best J any row reaches."""
        act = (
            "ideal force actuator (delivered force = command, unlimited, no lag)"
            if self.actuator == "ideal"
            else "proportional valve of fieldkit.plant.actuator (Table 5 limits: 250 bar, "
            "60 L/min, spool lag)"
        )
        return [
            f"actuator: {act}",
            f"metric: {self.metric}"
            + (f", mean of road seeds {list(self.seeds)}" if self.seeds else ""),
            self.best_j_note(),
        ]

    def best_j_note(self) -> str:
        """Which controller reaches the lowest J here, and how far below passive."""
        j = self.j_cost()
        best = min((k for k in j if k != "passive"), key=lambda k: j[k], default="passive")
        gain = 100.0 * (1.0 - j[best] / j["passive"])
        return f"best J (Eq. 12) reached by any controller here: {best}, {gain:.1f} % below passive"

    PAIRED_LABELS: ClassVar[dict[str, str]] = {
        "afsa-bp-ts": "AFSA-BP&T-S",
        "bp-ts": "BP&T-S",
        "skyhook": "skyhook",
        "lqr": "LQR",
    }

    def paired_notes(self) -> list[str]:
        """Paired tests of J over the roads (Table 4 with >= 2 seeds): AFSA-BP&T-S against
        BP&T-S, and against the peer (skyhook, LQR) with the lower J."""
        if len(self.seeds) < 2 or "afsa-bp-ts" not in self.values:
            return []
        j = self.j_cost()
        peers = [k for k in ("skyhook", "lqr") if k in self.values]
        others = [k for k in ("bp-ts",) if k in self.values]
        if peers:
            others.append(min(peers, key=lambda k: j[k]))
        out = []
        for other in others:
            pj = self.paired_j("afsa-bp-ts", other)
            out.append(
                f"AFSA-BP&T-S against {self.PAIRED_LABELS[other]} on the same {int(pj['n'])} "
                f"roads: J of Eq. (12) differs by {pj['mean_diff']:+.4f} (95 % bootstrap CI "
                f"{pj['ci_low']:+.4f} to {pj['ci_high']:+.4f}), paired sign-flip p = "
                f"{pj['p_value']:.3f}"
            )
        return out

    def to_pandas(self) -> pd.DataFrame:
        """Mean metric, improvement against passive [%], paper numbers, control effort."""
        paper = paper_table(self.table)
        means = self.means()
        base = means["passive"]
        rows = []
        for name, mean in means.items():
            row: dict[str, object] = {"controller": name}
            for k, sig in enumerate(BODY_SIGNALS):
                row[sig] = float(mean[k])
                row[f"{sig}_improvement_pct"] = float(100.0 * (1.0 - mean[k] / base[k]))
                if name in paper.values:
                    row[f"{sig}_paper"] = float(paper.values[name][sig])
                if name in paper.improvement_pct:
                    row[f"{sig}_paper_improvement_pct"] = float(paper.improvement_pct[name][sig])
            row["j_eq12"] = float(np.sum(mean))
            for key in EFFORT_COLUMNS:
                row[key] = float(self.effort[name][key])
            rows.append(row)
        df = pd.DataFrame(rows).set_index("controller")
        df.attrs["table"] = self.table
        df.attrs["actuator"] = self.actuator
        df.attrs["metric"] = self.metric
        df.attrs["notes"] = self.notes()
        return df

    def to_report_table(
        self, name: str | None = None, *, row_labels: Mapping[str, str] | None = None
    ) -> ComparisonTable:
        """The table beside the paper's, as :class:`fieldkit.analysis.tables.ComparisonTable`
        (file stem ``name``, default ``<table>_<actuator>``; ``row_labels``: display names
        of the controllers)."""
        from fieldkit.analysis.tables import table3_comparison, table4_comparison

        name = name or f"{self.table}_{self.actuator}"
        means = {
            k: dict(zip(BODY_SIGNALS, map(float, v), strict=True)) for k, v in self.means().items()
        }
        runs = f"mean over road seeds {list(self.seeds)}" if self.seeds else "obstacle"
        build = table3_comparison if self.table == "table3" else table4_comparison
        notes = [
            f"{self.metric}, {runs}",
            self.best_j_note(),
            (
                "what each controller costs (force, flow, power, stroke, tyre load): table "
                f"{name}-cost"
            ),
        ]
        notes.extend(self.paired_notes())
        table = build(means, actuator=self.actuator, notes=notes, row_labels=row_labels)
        return replace(table, name=name, title=f"{table.title} - {self.actuator} actuator")

    def cost_table(
        self, name: str | None = None, *, row_labels: Mapping[str, str] | None = None
    ) -> ComparisonTable:
        """What each controller costs (:data:`COST_METRICS`: control effort, suspension
        working space, road holding; means over corners and runs) and, for Table 4, the
        improvement after the start-up (t >= :data:`SETTLE_S`), as a report table."""
        from fieldkit.analysis.tables import BODY_METRICS, ComparisonTable, MetricSpec

        name = name or f"{self.table}_{self.actuator}-cost"
        metrics = [
            MetricSpec(key, label, unit, statistic="", improvement=False, decimals=2)
            for key, label, unit, _ in COST_METRICS
        ]
        values: dict[str, dict[str, float]] = {
            ctrl: {key: float(eff[key]) * f for key, _, _, f in COST_METRICS}
            for ctrl, eff in self.effort.items()
        }
        settled = self.settled_improvement_pct()
        labels = {m.key: m.label for m in BODY_METRICS}
        if settled:
            for k, sig in enumerate(BODY_SIGNALS):
                metrics.append(
                    MetricSpec(
                        f"settled_{sig}",
                        f"{labels[sig]} improvement after {SETTLE_S:g} s",
                        "%",
                        statistic="RMS",
                        improvement=False,
                        decimals=1,
                    )
                )
                for ctrl, imp in settled.items():
                    values[ctrl][f"settled_{sig}"] = float(imp[k])
        notes = [
            "means over the four corners and the runs; peaks per run, averaged over the runs",
            (
                "ideal actuator: the flow is what a rodless-side cylinder would need to follow "
                "the strut, the voltage is 0"
            ),
        ]
        if settled:
            notes.append(
                f"improvement after {SETTLE_S:g} s: the RMS from t = {SETTLE_S:g} s on, once "
                "the road's roughness has faded in under the front wheels (Table 4 itself is "
                "the paper's 50 s RMS; the two agree when no start-up transient is left)"
            )
        num = "3" if self.table == "table3" else "4"
        return ComparisonTable.build(
            name,
            f"Table {num} - what each controller costs - {self.actuator} actuator",
            values,
            metrics=metrics,
            baseline=None,
            notes=notes,
            row_labels=row_labels,
        )

    def __str__(self) -> str:
        df = self.to_pandas()
        cols = [c for c in df.columns if c.endswith(("_acc", "improvement_pct"))]
        head = f"{self.table} ({self.metric}), actuator {self.actuator}"
        eff = df[list(EFFORT_COLUMNS)]
        return "\n".join(
            [
                head,
                df[cols].to_string(float_format=lambda v: f"{v:.3f}"),
                "control effort (mean per corner):",
                eff.to_string(float_format=lambda v: f"{v:.4g}"),
                *(f"note: {n}" for n in self.notes()),
            ]
        )


def table_roads(
    table: str, plant: PlantParams, n_seeds: int = 8, duration_s: float | None = None
) -> list[WheelInputs]:
    """Wheel inputs of Table 3 (the obstacle, 20 s) or Table 4 (class D at 20 km/h, 50 s,
    road convention "paper", seeds ``0..n_seeds-1``)."""
    from fieldkit.plant.road import make_wheel_inputs, table3_inputs

    if table not in TABLES:
        raise ParameterError(f"unknown table {table!r}; valid: {', '.join(TABLES)}")
    geo = {"wheelbase_m": plant.sprayer.wheelbase_m}
    if table == "table3":
        return [table3_inputs("obstacle", **geo)]
    if n_seeds < 1:
        raise ParameterError(f"n_seeds = {n_seeds}: Table 4 needs at least one road seed")
    dur = 50.0 if duration_s is None else duration_s
    geo["track_m"] = plant.sprayer.track_m
    return [
        make_wheel_inputs("class-d", 20.0 / 3.6, dur, seed=s, convention="paper", **geo)
        for s in range(n_seeds)
    ]


def _effort(result: SimulationResult) -> pd.Series:
    ce = result.control_effort()
    return pd.Series(
        {
            "rms_force_n": float(ce["rms_force_n"].mean()),
            "max_force_n": float(np.max(np.abs(result.act_force_n))),
            "rms_flow_lpm": float(ce["rms_flow_m3ps"].mean() * 60_000.0),
            "rms_voltage_v": float(ce["rms_voltage_v"].mean()),
            "mean_hydraulic_power_w": float(ce["mean_hydraulic_power_w"].mean()),
            "mean_actuator_power_w": float(ce["mean_actuator_power_w"].mean()),
            "rms_defl_m": float(np.sqrt(np.mean(result.deflection_m**2, axis=0)).mean()),
            "max_defl_m": float(np.max(np.abs(result.deflection_m))),
            "rms_tyre_dyn_n": float(np.sqrt(np.mean(result.tyre_force_dyn_n**2, axis=0)).mean()),
            "valve_saturated_pct": float(100.0 * np.mean(np.abs(result.valve_opening) >= 0.99)),
        }
    )


def comparison_study(
    controllers: Mapping[str, Controller | None] | Sequence[str] | None = None,
    *,
    table: str = "table4",
    actuator: str = "valve",
    n_seeds: int = 8,
    plant_preset: str = "paper",
    duration_s: float | None = None,
) -> StudyResult:
    """Table 3 or 4 for ``controllers`` under one actuator model.

    Parameters
    ----------
    controllers
        name -> controller (None = passive), or registry names
        (:func:`fieldkit.control.registry.get_controller` for ``actuator``); default
        :func:`table_controllers`. ``"passive"`` is added if missing.
    table
        ``"table3"`` or ``"table4"``.
    actuator
        ``"ideal"`` or ``"valve"``.
    n_seeds
        Table 4 road seeds ``0..n_seeds-1`` (evaluation seeds only; the paper's >= 8).
    plant_preset
        Plant preset.
    duration_s
        Table 4 run length [s] (default the paper's 50 s; shorter only for tests).
    """
    from fieldkit.control.registry import get_controller
    from fieldkit.plant.params import get_preset
    from fieldkit.sim.engine import simulate

    plant = get_preset(plant_preset)
    if controllers is None:
        controllers = table_controllers(actuator)
    if isinstance(controllers, Mapping):
        ctrls: dict[str, Controller | None] = dict(controllers)
    else:
        ctrls = {
            n: None if n == "passive" else get_controller(n, actuator=actuator, plant=plant)
            for n in controllers
        }
    ctrls = {"passive": None, **ctrls}
    roads = table_roads(table, plant, n_seeds, duration_s)
    values: dict[str, np.ndarray] = {}
    settled: dict[str, np.ndarray] = {}
    effort: dict[str, pd.Series] = {}
    for name, c in ctrls.items():
        rows = []
        late = []
        eff = []
        for inp in roads:
            r = simulate(plant, inp, c, actuator=actuator)
            if table == "table3":
                rows.append([r.ptp(s, 0.0, 10.0) for s in BODY_SIGNALS])
            else:
                rows.append([r.rms(s) for s in BODY_SIGNALS])
                late.append([r.rms(s, SETTLE_S, None) for s in BODY_SIGNALS])
            eff.append(_effort(r))
        values[name] = np.asarray(rows)
        if late:
            settled[name] = np.asarray(late)
        effort[name] = pd.concat(eff, axis=1).mean(axis=1)
    seeds = tuple(range(n_seeds)) if table == "table4" else ()
    dur = 50.0 if duration_s is None else float(duration_s)
    return StudyResult(table, actuator, values, effort, seeds, settled, dur)
