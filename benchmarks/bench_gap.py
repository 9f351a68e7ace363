"""Speed of the gap analysis (``fieldkit gap``) on a 60-run campaign with the field effects on.

Target (issue 16): the whole analysis (road reconstruction, identification, the replays of
every step, the measured all-runs row) of the 60-run campaign in at most 2 minutes on 2
cores. Run: ``.venv/bin/python benchmarks/bench_gap.py [--store STORE] [--cache DIR]
[--workers 2]``. Without ``--store`` it simulates the default plan's 60 runs with the
effects below switched on into ``DIR/campaign`` and ingests them into ``DIR/store`` (once;
later runs reuse them). It prints the wall time, the same as a multiple of one campaign
run's simulation measured in this process (a figure that load on a shared machine changes
less), and the waterfall.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import resource
import time
from pathlib import Path

from fieldkit.campaign.plan import CampaignPlan, FieldVehiclePlan, default_plan
from fieldkit.campaign.runs import plan_runs, simulate_run
from fieldkit.campaign.simulate import simulate_campaign
from fieldkit.checks.gap import field_gap
from fieldkit.ingest.batch import ingest_directory
from fieldkit.plant.params import get_preset
from fieldkit.store import RunStore

EFFECTS_ON = FieldVehiclePlan(
    on=("payload", "seal_friction", "pump_shortfall", "valve_deadband", "valve_latency"),
    payload_kg=400.0,
    payload_sd_kg=300.0,
    seal_friction_n=400.0,
    pump_shortfall=0.75,
    valve_deadband=0.08,
    valve_latency_s=0.02,
)
"""The benchmark campaign's field vehicle (magnitudes inside every effect's range)."""


def _plan() -> CampaignPlan:
    return dataclasses.replace(default_plan(), field_vehicle=EFFECTS_ON)


def ensure_store(cache: Path, workers: int) -> RunStore:
    """The cached 60-run store, simulated and ingested if absent."""
    store_dir = cache / "store"
    if (store_dir / "catalog.sqlite").is_file():
        return RunStore(store_dir)
    camp = cache / "campaign"
    t0 = time.perf_counter()
    simulate_campaign(_plan(), camp, seed=16, workers=workers, progress=False)
    store = RunStore(store_dir)
    ingest_directory(camp, store, workers=workers, progress=False)
    print(f"built the 60-run campaign and store in {time.perf_counter() - t0:.0f} s: {cache}")
    return store


def one_run_s() -> float:
    """Wall time of one active campaign run's simulation (after a warm-up) [s]."""
    plan = _plan()
    specs = plan_runs(plan)
    simulate_run(plan, specs[0])
    t0 = time.perf_counter()
    simulate_run(plan, specs[25])
    return time.perf_counter() - t0


def main() -> None:
    """Print the measured figures."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--store", default=None, help="an existing store (default: the cache's)")
    ap.add_argument("--cache", default="/tmp/fieldkit-bench-gap", help="campaign cache folder")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    print(f"cpu count {os.cpu_count()}, load average {os.getloadavg()[0]:.2f}")
    store = RunStore(args.store) if args.store else ensure_store(Path(args.cache), args.workers)
    n_runs = len(store.runs())
    run_s = one_run_s()

    def cpu() -> float:
        me = resource.getrusage(resource.RUSAGE_SELF)
        kids = resource.getrusage(resource.RUSAGE_CHILDREN)  # the pool's workers, once joined
        return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime

    c0, t0 = cpu(), time.perf_counter()
    gap = field_gap(store, get_preset("paper"), workers=args.workers)
    wall, busy = time.perf_counter() - t0, cpu() - c0
    print(gap)
    print(
        f"gap analysis of {n_runs} runs: {wall:.1f} s on {args.workers} workers "
        f"(target <= 120 s), {wall / run_s:.0f} x one campaign run's simulation "
        f"({run_s:.2f} s); load average now {os.getloadavg()[0]:.2f}"
    )
    # On a shared machine the wall time depends on the load; the CPU time does not: the
    # CPU of this process and its workers over the workers is the wall time on idle cores.
    print(
        f"CPU {busy:.0f} s -> ~{busy / args.workers:.0f} s on {args.workers} idle cores "
        f"({busy / args.workers / run_s:.0f} x one run's simulation)"
    )


if __name__ == "__main__":
    main()
