"""The paper's simulation studies, assembled for a report: Tables 3 and 4 under both
actuator models, the observer study of Fig. 5, the training study of Fig. 8, and the
time-domain, PSD and attenuation figures of Figs. 9-12.

Every number comes from running the plant and controllers (:mod:`fieldkit.studies.tables`,
:mod:`fieldkit.studies.fig5`); the paper's values (:mod:`fieldkit.core.paper`) are shown
beside them, never used in computation (``docs/studies.md``)."""

from __future__ import annotations

import dataclasses
import functools
import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from fieldkit.core.paper import PAPER_CONTROLLERS
from fieldkit.core.signals import ACTUATORS, BODY_SIGNALS

if TYPE_CHECKING:
    from fieldkit.analysis.spectra import Spectrum
    from fieldkit.analysis.tables import ComparisonTable
    from fieldkit.core.executor import Executor
    from fieldkit.report.html import FigureBlock
    from fieldkit.studies.tables import StudyResult


Log = Callable[[str], None]


@dataclass
class StudyOutputs:
    """Tables and figures of the simulation studies, ready for :mod:`fieldkit.report`."""

    tables: list[ComparisonTable] = field(default_factory=list)
    figures: list[FigureBlock] = field(default_factory=list)
    seconds: dict[str, float] = field(default_factory=dict)
    """Wall time of each study [s]."""


def _spectra_of(
    results: dict[str, pd.DataFrame], fs_hz: float, t0_s: float = 0.0
) -> dict[str, dict[str, Spectrum]]:
    from fieldkit.analysis.spectra import welch_psd
    from fieldkit.sim.result import UNITS

    out: dict[str, dict[str, Spectrum]] = {}
    for ch in BODY_SIGNALS:
        out[ch] = {
            ctrl: welch_psd(
                df.loc[df["t"] >= t0_s, ch].to_numpy(), fs_hz, channel=ch, unit=UNITS[ch]
            )
            for ctrl, df in results.items()
        }
    return out


def _figure_runs(road: str, actuator: str, seed: int) -> dict[str, pd.DataFrame]:
    """One run per figure controller on ``road`` (paper defaults of speed and duration)."""
    from fieldkit.sim.scenario import run_simulation

    return {
        c: run_simulation(road=road, controller=c, actuator=actuator, seed=seed)
        .result.to_pandas()
        .iloc[::5]  # 1 kHz -> 200 Hz for plotting and PSDs (content of interest < 10 Hz)
        .reset_index(drop=True)
        for c in PAPER_CONTROLLERS
    }


def _row_labels(study: StudyResult) -> dict[str, str]:
    """Display names of a study's rows: Table 6's spelling for the paper's three
    (:data:`fieldkit.analysis.field.CONTROLLER_LABELS`), the legend names of
    :mod:`fieldkit.report.style` for the others."""
    from fieldkit.analysis.field import CONTROLLER_LABELS
    from fieldkit.report.style import controller_style

    return {n: CONTROLLER_LABELS.get(n, controller_style(n).label) for n in study.values}


def _table_task(table: str, actuator: str, n_seeds: int) -> StudyResult:
    from fieldkit.studies.tables import comparison_study

    return comparison_study(None, table=table, actuator=actuator, n_seeds=n_seeds)


@dataclass(frozen=True)
class Fig8Curves:
    """Fig. 8's training histories: error rate [%] per iteration for each method and seed,
    with what they were computed from (written by ``fieldkit study fig8``)."""

    histories: dict[str, list[list[float]]]
    """Method -> seeds x iterations error rate [%]."""
    seeds: tuple[int, ...]
    definition: str
    """What the error rate is measured against."""
    provenance: dict[str, object]

    def final(self) -> dict[str, float]:
        """Median final error rate [%] per method label."""
        return {
            _method_label(m): float(np.median([h[-1] for h in hs]))
            for m, hs in self.histories.items()
        }

    def to_json(self) -> str:
        """Stable JSON form."""
        return json.dumps(dataclasses.asdict(self), indent=1, sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> Fig8Curves:
        """Inverse of :meth:`to_json`."""
        data = json.loads(text)
        return cls(
            histories=data["histories"],
            seeds=tuple(data["seeds"]),
            definition=data["definition"],
            provenance=data["provenance"],
        )


def default_fig8_path() -> Path:
    """The committed Fig. 8 result shipped with fieldkit (``fieldkit study fig8`` writes
    it)."""
    from fieldkit.core.data import data_path

    return data_path("studies", "fig8.json")


def read_fig8(path: Path | str | None = None) -> tuple[Path, Fig8Curves | None]:
    """The Fig. 8 curves file ``path`` (None: :func:`default_fig8_path`) and its curves,
    None when the file is missing (a report then leaves Fig. 8 out)."""
    file = Path(path) if path is not None else default_fig8_path()
    return file, Fig8Curves.from_json(file.read_text()) if file.exists() else None


def compute_fig8(seeds: Sequence[int] = (0, 1, 2, 3, 4), actuator: str = "ideal") -> Fig8Curves:
    """Train AFSA, BP, PSO-BP and AFSA-BP with every seed on the shipped models' training
    record (:func:`fieldkit.studies.tables.fig8_study`)."""
    from fieldkit import __version__
    from fieldkit.studies.tables import fig8_data, fig8_study

    t0 = time.perf_counter()
    data = fig8_data(actuator)
    f8 = fig8_study(data, seeds=tuple(seeds))
    final = f8.to_pandas()
    return Fig8Curves(
        histories={m: np.asarray(h, dtype=float).tolist() for m, h in f8.histories.items()},
        seeds=tuple(int(s) for s in seeds),
        definition=str(final.attrs.get("error_rate_definition", "")),
        provenance={
            "fieldkit_version": __version__,
            "actuator": actuator,
            "command": f"fieldkit study fig8 --seeds {len(seeds)} --actuator {actuator}",
            "wall_time_s": round(time.perf_counter() - t0, 1),
            "data": {str(k): str(v) for k, v in f8.data_description.items()},
        },
    )


def run_studies(
    *,
    n_seeds: int = 8,
    actuators: Sequence[str] = ACTUATORS,
    fig8: Fig8Curves | None = None,
    executor: Executor | None = None,
    log: Log = print,
) -> StudyOutputs:
    """Run the paper's simulation studies.

    Parameters
    ----------
    n_seeds
        Table 4 road seeds (evaluation seeds ``0..n_seeds-1``; the paper's tables use 8).
    actuators
        Actuator models to run the tables under.
    fig8
        Fig. 8's training curves (:func:`compute_fig8`); None leaves Fig. 8 out.
    executor
        Where the independent studies run, side by side (None: this process, one after
        the other); the results do not depend on it.
    log
        Where progress lines go.
    """
    from fieldkit.analysis.tables import fig5_comparison, fig8_comparison
    from fieldkit.core.executor import run_calls
    from fieldkit.report import figures
    from fieldkit.report.html import FigureBlock
    from fieldkit.studies.fig5 import fig5_study

    out = StudyOutputs()
    t_all = time.perf_counter()
    log(
        f"  Tables 3 and 4 ({n_seeds} seeds x 50 s) and Figs. 9-12 under "
        f"{', '.join(actuators)} actuators ..."
    )
    calls: dict[tuple[str, str], Callable[[], Any]] = {
        **{
            (tab, act): functools.partial(_table_task, tab, act, n_seeds)
            for act in actuators
            for tab in ("table4", "table3")
        },
        **{
            (road, act): functools.partial(_figure_runs, road, act, 0)
            for act in actuators
            for road in ("obstacle", "class-d")
        },
        ("fig5", ""): functools.partial(fig5_study, 0, steady_state=True),
    }
    done = dict(zip(calls, run_calls(executor, list(calls.values())), strict=True))
    for act in actuators:
        suffix = "" if act == "valve" else f"-{act}"
        # the PDF prints the physical actuator's figures; the ideal one's are in the HTML
        t4_study = done["table4", act]
        labels = _row_labels(t4_study)
        out.tables.append(t4_study.to_report_table(f"table4{suffix}", row_labels=labels))
        out.tables.append(t4_study.cost_table(f"table4{suffix}-cost", row_labels=labels))
        t3_study = done["table3", act]
        table3 = t3_study.to_report_table(f"table3{suffix}", row_labels=labels)
        out.tables.append(table3)
        out.tables.append(t3_study.cost_table(f"table3{suffix}-cost", row_labels=labels))
        obstacle = done["obstacle", act]
        class_d = done["class-d", act]
        out.figures += [
            FigureBlock.from_figure(
                f"fig9-10-time{suffix}",
                figures.field_comparison(obstacle, window_s=(0.0, 10.0)),
                title=f"Figs. 9a/10a/10c - obstacle response, actuator {act}",
                printed=act == "valve",
                caption="Body, pitch and roll acceleration over the paper-equivalent "
                "obstacle (1-cos bump 0.1 m x 5 m under the left wheels at 10 m/s).",
            ),
            FigureBlock.from_figure(
                f"fig9-10-psd{suffix}",
                figures.psd_comparison(_spectra_of(obstacle, 200.0)),
                title=f"Figs. 9b/10b/10d - obstacle response PSD, actuator {act}",
                printed=act == "valve",
            ),
            FigureBlock.from_figure(
                f"fig11{suffix}",
                figures.attenuation_bars(
                    _improvements(table3), reference_pct=_paper_improvements("table3")
                ),
                title=f"Fig. 11 - attenuation rate under the obstacle, actuator {act}",
                printed=act == "valve",
            ),
            FigureBlock.from_figure(
                f"fig12{suffix}",
                figures.field_comparison(class_d, window_s=(0.0, 10.0)),
                title=f"Fig. 12 - class D road at 20 km/h (seed 0, first 10 s), actuator {act}",
                printed=act == "valve",
            ),
            FigureBlock.from_figure(
                f"fig12-psd{suffix}",
                figures.psd_comparison(_spectra_of(class_d, 200.0, t0_s=1.0)),
                title=f"Class D road PSD (seed 0), actuator {act}",
                printed=act == "valve",
            ),
        ]
    f5 = done["fig5", ""]
    out.seconds["tables_and_figures"] = time.perf_counter() - t_all
    log(f"  Tables 3/4, Figs. 5, 9-12: {out.seconds['tables_and_figures']:.1f} s")
    out.tables.append(
        fig5_comparison(
            {"sprung": f5.er_sprung_pct, "unsprung": f5.er_unsprung_pct},
            notes=[f"{k}: {v}" for k, v in f5.settings.items()],
        )
    )
    obs = f5.observer.to_pandas()
    out.figures.append(
        FigureBlock.from_figure(
            "fig5",
            figures.observer_tracking(
                obs["t"].to_numpy(),
                {
                    "Sprung mass velocity": (obs["vs_fl_true"], obs["vs_fl"]),
                    "Unsprung mass velocity": (obs["vu_fl_true"], obs["vu_fl"]),
                },
                reference_er_pct={
                    "Sprung mass velocity": f5.paper_sprung_pct,
                    "Unsprung mass velocity": f5.paper_unsprung_pct,
                },
                window_s=(5.0, 10.0),
            ),
            title="Fig. 5 - Kalman observer tracking (FL corner, class D, 20 km/h)",
        )
    )
    if fig8 is not None:
        out.tables.append(
            fig8_comparison(
                fig8.final(),
                target=fig8.definition,
                notes=[f"{k}: {v}" for k, v in fig8.provenance.items()],
            )
        )
        out.figures.append(
            FigureBlock.from_figure(
                "fig8",
                figures.training_curves(
                    {_method_label(m): np.asarray(h) for m, h in fig8.histories.items()},
                    reference_final_pct=_paper_fig8(),
                ),
                title="Fig. 8 - FNN training error rate (median and interquartile band)",
                caption=f"Error rate: {fig8.definition}; seeds {list(fig8.seeds)}; made by "
                f"`{fig8.provenance.get('command', '')}`",
            )
        )
    return out


def _method_label(method: str) -> str:
    return {"afsa": "AFSA", "bp": "BP", "pso-bp": "PSO-BP", "afsa-bp": "AFSA-BP"}.get(
        method, method
    )


def _improvements(table: ComparisonTable) -> pd.DataFrame:
    """Fig. 11 layout: rows = metric labels, columns = active controllers, values [%]."""
    labels = {m.key: m.label for m in table.metrics}
    data = {
        row: {labels[k]: v for k, v in table.improvement_pct[row].items()}
        for row in table.rows
        if row != table.baseline and row in table.improvement_pct
    }
    return pd.DataFrame(data)


def _paper_improvements(key: str) -> pd.DataFrame | None:
    """The paper's improvement rates of ``key`` (Table 3 or 4) in the Fig. 11 layout."""
    from fieldkit.analysis.tables import BODY_METRICS
    from fieldkit.core.paper import PAPER_VALUES

    labels = {m.key: m.label for m in BODY_METRICS}
    frame = pd.DataFrame(
        {
            row: {labels.get(k, k): float(v) for k, v in vals.items()}
            for row, vals in PAPER_VALUES[key].improvement_pct.items()
        }
    )
    return frame if not frame.empty else None


def _paper_fig8() -> dict[str, float]:
    """The paper's final error rates [%] by method label (Fig. 8)."""
    from fieldkit.core.paper import FIG8

    return {m: float(v["error_rate"]) for m, v in FIG8.values.items()}
