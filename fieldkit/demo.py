"""``fieldkit demo``: the whole pipeline on the embedded default, end to end.

1. the demo campaign (the paper's field trial: 3 controllers x 20 runs x 50 s at 15 km/h,
   simulated in exactly the field format) is built if it is not there yet;
2. its recordings are ingested into a run store (unchanged files are skipped);
3. the paper's simulation studies run (Tables 3 and 4 under both actuator models, Figs. 5,
   8, 9-12);
4. the best-matched runs are selected, the field tables and statistics computed, and the
   report written to ``reports/demo/`` (``report.html``, ``report.pdf``, ``tables/*.csv``).

A real sprayer's recordings take the same path from step 2 on: ``fieldkit ingest`` and
``fieldkit report``.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from fieldkit.core.executor import Executor
    from fieldkit.report.build import ReportPaths

DEMO_SEED = 2024
"""Seed of the demo campaign (run-to-run variation; the section has its own seed)."""

Log = Callable[[str], None]


@dataclass(frozen=True)
class DemoPaths:
    """Where the demo keeps its campaign, store and report (relative to a root)."""

    campaign: Path
    store: Path
    report: Path

    @classmethod
    def under(cls, root: Path) -> DemoPaths:
        """The default layout under ``root``: ``recordings/demo``, ``recordings/demo-store``
        (both git-ignored, rebuilt on demand) and ``reports/demo``."""
        return cls(
            campaign=root / "recordings" / "demo",
            store=root / "recordings" / "demo-store",
            report=root / "reports" / "demo",
        )


def _log(text: str) -> None:
    print(text, flush=True)


def run_demo(
    root: Path | str = ".",
    *,
    seed: int = DEMO_SEED,
    runs: int | None = None,
    n_seeds: int = 8,
    fig8: Path | str | None = None,
    executor: Executor | None = None,
    log: Log = _log,
) -> ReportPaths:
    """Build, ingest, analyse and report the demo campaign.

    Parameters
    ----------
    root
        Directory under which ``recordings/`` and ``reports/`` live.
    seed
        Campaign seed.
    runs
        Runs per controller (default: the plan's 20).
    n_seeds
        Road seeds of the Table 4 study.
    fig8
        Fig. 8's training curves as written by ``fieldkit study fig8 --out FILE``; default
        the committed result (``fieldkit/data/studies/fig8.json``, the same command's output
        for 5 seeds), since training 4 methods x 5 seeds takes longer than the demo's
        budget. A missing file leaves Fig. 8 out, with a line saying so.
    executor
        Where every stage's tasks run: the campaign's runs, the ingest, the studies and the
        report's checks (None: a local process pool on every core, closed at the end).
    log
        Where progress lines go.
    """
    from fieldkit.core.executor import executor_from_options

    if executor is None:
        with executor_from_options() as pool:
            return run_demo(
                root, seed=seed, runs=runs, n_seeds=n_seeds, fig8=fig8, executor=pool, log=log
            )
    from fieldkit.campaign.plan import default_plan
    from fieldkit.campaign.simulate import simulate_on
    from fieldkit.ingest.batch import ingest_on
    from fieldkit.report.build import report_from_runs
    from fieldkit.store import RunStore
    from fieldkit.studies.suite import read_fig8, run_studies

    paths = DemoPaths.under(Path(root))
    t_start = time.perf_counter()
    plan = default_plan()
    if (paths.campaign / "manifest.json").exists():
        log(f"[1/4] demo campaign: present in {paths.campaign}")
    else:
        log(f"[1/4] demo campaign: simulating into {paths.campaign} (seed {seed}) ...")
        summary = simulate_on(executor, plan, paths.campaign, seed, runs)
        log(str(summary))
    log(f"[2/4] ingest {paths.campaign} -> {paths.store} ...")
    batch = ingest_on(executor, paths.campaign, RunStore(paths.store))
    log(str(batch))
    log("[3/4] the paper's simulation studies ...")
    fig8_path, curves = read_fig8(fig8)
    if curves is not None:
        log(f"  Fig. 8 from {fig8_path} ({curves.provenance.get('command', '')})")
    else:
        log(f"  Fig. 8 left out: {fig8_path} is missing (make it: fieldkit study fig8)")
    studies = run_studies(n_seeds=n_seeds, fig8=curves, executor=executor, log=log)
    log(f"[4/4] selection, field analysis and report -> {paths.report} ...")
    recordings = sorted(paths.campaign.glob("*.mcap"))
    report = report_from_runs(
        RunStore(paths.store),
        paths.report,
        campaign=plan.campaign.name,
        simulation_tables=studies.tables,
        simulation_figures=studies.figures,
        files=[
            paths.campaign / "campaign.toml",
            *recordings,
            *([fig8_path] if curves is not None else []),
        ],
        parameters={"campaign_plan": str(paths.campaign / "campaign.toml")},
        seeds={"campaign": seed, "table4_road_seeds": n_seeds},
        command=sys.argv,
        title="fieldkit demo: active HPS field trial of a large high-clearance sprayer",
        campaign_dir=paths.campaign,
        executor=executor,
    )
    log(f"wrote {report.html}, {report.pdf} and {len(report.tables)} tables")
    log(f"demo finished in {time.perf_counter() - t_start:.0f} s")
    return report
