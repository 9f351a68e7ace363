"""From one campaign to a fleet: ingest + per-run metrics on a process pool and on Dask.

Builds (once, cached in ``--fleet-dir``) a synthetic fleet of short runs with
:func:`fieldkit.campaign.fleet.build_fleet` (default 12 sprayers x 7 campaigns x 3 controllers x 4
runs of 5 s = 1,008 runs), then for each fleet size (the first N recordings: one campaign,
ten, the whole fleet) and each executor (local process pool, Dask ``LocalCluster``) with 1
and 2 workers, times **ingest + per-run metrics** into a fresh store:

* runs/s (wall), median over ``--repeats`` (the machine is shared and noisy);
* CPU seconds per run, summed over this process and every worker process (psutil);
* peak memory: the whole process tree's RSS (this process + workers, sampled every 0.1 s),
  and the largest single worker's RSS, idle and at peak;
* scaling efficiency ``runs/s at N workers / (N x runs/s at 1 worker)`` per executor and
  size.

Then it writes down, with its arithmetic, what a 100-sprayer fleet's season needs, from the
measured storage per run-second and CPU per run-second. Executor start-up and the workers'
first imports are excluded (one warm-up run per executor) and printed apart.

Usage::

    .venv/bin/python benchmarks/bench_fleet.py                    # about 15 min on 2 cores
    .venv/bin/python benchmarks/bench_fleet.py --quick            # smoke run, ~2 min
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import psutil

from fieldkit.campaign.fleet import FleetPlan, build_fleet, fleet_subset, load_fleet
from fieldkit.checks.tasks import metrics_on
from fieldkit.core.errors import ParameterError
from fieldkit.core.executor import DaskExecutor, Executor, ProcessExecutor
from fieldkit.ingest.batch import ingest_on
from fieldkit.store import RunStore

MB = 1024.0**2


@dataclass
class Sample:
    """One timed pass: ingest + metrics of ``n`` runs."""

    n: int
    wall_s: float
    cpu_s: float
    peak_tree_mb: float
    peak_worker_mb: float
    idle_worker_mb: float
    store_bytes: int


class TreeMonitor:
    """Peak RSS of this process and all its descendants, sampled in a thread."""

    def __init__(self, interval_s: float = 0.1) -> None:
        self.interval_s = interval_s
        self.peak_tree = 0.0
        self.peak_worker = 0.0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        me = psutil.Process()
        while not self._stop.is_set():
            total, largest = 0.0, 0.0
            for p in [me, *me.children(recursive=True)]:
                try:
                    rss = float(p.memory_info().rss)
                except psutil.Error:
                    continue
                total += rss
                if p.pid != me.pid:
                    largest = max(largest, rss)
            self.peak_tree = max(self.peak_tree, total)
            self.peak_worker = max(self.peak_worker, largest)
            self._stop.wait(self.interval_s)

    def __enter__(self) -> TreeMonitor:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()


def tree_cpu() -> dict[int, float]:
    """CPU time (user + system) [s] of this process and each live descendant, by pid."""
    me = psutil.Process()
    out: dict[int, float] = {}
    for p in [me, *me.children(recursive=True)]:
        try:
            t = p.cpu_times()
        except psutil.Error:
            continue
        out[p.pid] = t.user + t.system
    return out


def largest_worker_rss() -> float:
    me = psutil.Process()
    sizes = []
    for p in me.children(recursive=True):
        try:
            sizes.append(float(p.memory_info().rss))
        except psutil.Error:
            continue
    return max(sizes, default=0.0)


def dir_bytes(root: Path) -> int:
    return sum(p.stat().st_size for p in root.rglob("*") if p.is_file())


def one_pass(ex: Executor, paths: list[Path], work: Path) -> Sample:
    store_dir = work / f"store-{time.monotonic_ns()}"
    store = RunStore(store_dir)
    idle = largest_worker_rss()
    cpu0 = tree_cpu()
    t0 = time.perf_counter()
    with TreeMonitor() as mon:
        report = ingest_on(ex, paths, store)
        metrics_on(ex, store)
    wall = time.perf_counter() - t0
    cpu1 = tree_cpu()
    if report.n_ok != len(paths):
        raise RuntimeError(f"benchmark: only {report.n_ok} of {len(paths)} runs ingested")
    cpu = sum(v - cpu0.get(pid, 0.0) for pid, v in cpu1.items())
    size = dir_bytes(store_dir)
    shutil.rmtree(store_dir)
    return Sample(len(paths), wall, cpu, mon.peak_tree / MB, mon.peak_worker / MB, idle / MB, size)


def make_executor(kind: str, workers: int) -> Executor:
    if kind == "processes":
        return ProcessExecutor(workers)
    return DaskExecutor.local(workers, timeout_s=60.0)


def measure(
    kind: str, workers: int, sizes: list[int], repeats: Callable[[int], int],
    fleet_paths: list[Path], work: Path,
) -> dict[int, list[Sample]]:  # fmt: skip
    t0 = time.perf_counter()
    ex = make_executor(kind, workers)
    try:
        # warm-up: every worker imports fieldkit and loads its compiled kernels once
        one_pass(ex, fleet_paths[: max(2 * workers, 2)], work)
        print(f"  {kind}/{workers}: start-up + warm-up {time.perf_counter() - t0:.1f} s")
        out: dict[int, list[Sample]] = {}
        for n in sizes:
            out[n] = [one_pass(ex, fleet_paths[:n], work) for _ in range(repeats(n))]
            walls = ", ".join(f"{s.wall_s:.1f}" for s in out[n])
            print(f"  {kind}/{workers}: {n:5d} runs, wall [s] {walls}")
        return out
    finally:
        ex.close()


def median(xs: list[float]) -> float:
    return statistics.median(xs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--fleet-dir", type=Path, default=Path(tempfile.gettempdir()) / "fieldkit-bench-fleet"
    )
    ap.add_argument("--sizes", type=int, nargs="+", default=None, help="fleet sizes [runs]")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument(
        "--executors", nargs="+", default=["processes", "dask"], choices=["processes", "dask"]
    )
    ap.add_argument("--repeats", type=int, default=3, help="repeats of sizes <= 200 runs")
    ap.add_argument("--large-repeats", type=int, default=1, help="repeats of larger sizes")
    ap.add_argument("--quick", action="store_true", help="a 2 x 1 x 12-run fleet, sizes 12 and 24")
    args = ap.parse_args()

    plan = (
        FleetPlan(sprayers=2, campaigns_per_sprayer=1, runs_per_controller=4)
        if args.quick
        else FleetPlan()
    )
    fleet_dir = args.fleet_dir / ("quick" if args.quick else "full")
    try:
        fleet = load_fleet(fleet_dir)
        if fleet.plan != plan:
            raise ParameterError(f"{fleet_dir}: holds another fleet plan")
        print(f"fleet: {fleet} (cached)")
        sim_rate = None
    except ParameterError:
        print(f"building the fleet in {fleet_dir} (simulated on a 2-process pool) ...")
        t0 = time.perf_counter()
        with ProcessExecutor(2) as ex:
            fleet = build_fleet(plan, fleet_dir, ex)
        sim_rate = fleet.n_runs / (time.perf_counter() - t0)
        print(f"fleet: {fleet}; simulated at {sim_rate:.2f} runs/s")
    paths = fleet_subset(fleet, fleet.n_runs)
    per_campaign = plan.runs_per_campaign
    sizes = args.sizes or (
        [per_campaign, 2 * per_campaign] if args.quick
        else [per_campaign, 10 * per_campaign, fleet.n_runs]
    )  # fmt: skip
    rec_bytes = sum(p.stat().st_size for p in paths) / len(paths)

    def repeats(n: int) -> int:
        return args.repeats if n <= 200 else args.large_repeats

    work = Path(tempfile.mkdtemp(prefix="bench-fleet-"))
    results: dict[tuple[str, int], dict[int, list[Sample]]] = {}
    try:
        for kind in args.executors:
            for w in args.workers:
                results[(kind, w)] = measure(kind, w, sizes, repeats, paths, work)
    finally:
        shutil.rmtree(work, ignore_errors=True)

    print()
    print(f"host: {os.cpu_count()} cores (shared), load average {os.getloadavg()[0]:.1f}")
    print(
        f"{'executor':<11}{'workers':>8}{'runs':>7}{'repeats':>8}{'runs/s':>9}{'CPU s/run':>10}"
        f"{'peak tree MB':>13}{'worker MB':>10}{'idle MB':>8}"
    )
    rate: dict[tuple[str, int, int], float] = {}
    for (kind, w), by_n in results.items():
        for n, ss in by_n.items():
            r = n / median([s.wall_s for s in ss])
            rate[(kind, w, n)] = r
            print(
                f"{kind:<11}{w:>8}{n:>7}{len(ss):>8}{r:>9.2f}"
                f"{median([s.cpu_s / s.n for s in ss]):>10.3f}"
                f"{max(s.peak_tree_mb for s in ss):>13.0f}"
                f"{max(s.peak_worker_mb for s in ss):>10.0f}"
                f"{min(s.idle_worker_mb for s in ss):>8.0f}"
            )
    print("\nscaling efficiency = runs/s at N / (N x runs/s at 1):")
    for kind in ("processes", "dask"):
        for n in sizes:
            for w in args.workers:
                if w > 1 and (kind, 1, n) in rate and (kind, w, n) in rate:
                    eff = rate[(kind, w, n)] / (w * rate[(kind, 1, n)])
                    print(
                        f"  {kind:<10} {n:5d} runs: {rate[(kind, w, n)]:.2f} / ({w} x "
                        f"{rate[(kind, 1, n)]:.2f}) = {eff:.2f}"
                    )
    for n in sizes:
        w = max(args.workers)
        if ("processes", w, n) in rate and ("dask", w, n) in rate:
            print(
                f"  Dask vs pool at {w} workers, {n} runs: "
                f"{rate[('dask', w, n)] / rate[('processes', w, n)]:.2f}x"
            )

    # --- a season of a 100-sprayer fleet ------------------------------------------------
    big = max(sizes)
    all_big = [s for by_n in results.values() for s in by_n.get(big, [])]
    run_s = plan.duration_s
    store_per_run = median([s.store_bytes / s.n for s in all_big])
    cpu_per_run = median([s.cpu_s / s.n for s in all_big])
    worker_peak = max(s.peak_worker_mb for s in all_big)
    worker_idle = min(s.idle_worker_mb for s in all_big)
    sprayers, days, runs_day, season_run_s = 100, 40, 60, 50.0
    n_season = sprayers * days * runs_day
    k = season_run_s / run_s
    print(
        f"\nA season, assumed: {sprayers} sprayers x {days} campaign-days x {runs_day} runs "
        f"(the paper's 3 controllers x 20) x {season_run_s:g} s runs = {n_season:,} runs, "
        f"{n_season * season_run_s / 3600:,.0f} h of data."
    )
    print(
        f"Measured on {big} runs of {run_s:g} s; everything scaled by run length "
        f"(x{k:g}), an upper bound for the per-run fixed costs (file open, catalog commit)."
    )
    store_tb = n_season * store_per_run * k / 1e12
    rec_tb = n_season * rec_bytes * k / 1e12
    cpu_h = n_season * cpu_per_run * k / 3600
    print(
        f"  store:      {store_per_run / 1e3:,.0f} kB per {run_s:g}-s run x {k:g} x {n_season:,} "
        f"= {store_tb * 1e3:,.0f} GB  (Parquet zstd + catalog)"
    )
    print(
        f"  recordings: {rec_bytes / 1e3:,.0f} kB per {run_s:g}-s run x {k:g} x {n_season:,} "
        f"= {rec_tb * 1e3:,.0f} GB  (MCAP zstd, kept beside the store)"
    )
    print(
        f"  CPU:        {cpu_per_run:.3f} CPU-s per {run_s:g}-s run (ingest + metrics, all "
        f"processes) x {k:g} x {n_season:,} / 3600 = {cpu_h:,.0f} CPU-h"
    )
    for cores in (2, 16, 64):
        print(f"              on {cores} cores at this machine's speed: {cpu_h / cores:,.1f} h")
    mem = worker_idle + k * (worker_peak - worker_idle)
    print(
        f"  memory:     per worker, idle {worker_idle:.0f} MB + {k:g} x working set "
        f"({worker_peak:.0f} - {worker_idle:.0f} MB) = {mem:,.0f} MB for a {season_run_s:g}-s run "
        "(working set assumed linear in run length)"
    )
    if sim_rate is not None:
        print(f"  (simulating the fleet ran at {sim_rate:.2f} runs/s on 2 processes)")


if __name__ == "__main__":
    main()
