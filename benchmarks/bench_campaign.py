"""Speed of the synthetic campaign, and where one run's time goes.

Target (issue 4): the full 60-run campaign (3 controllers x 20 runs x 50 s, MCAP) in at
most 2 minutes on 2 cores. Run: ``.venv/bin/python benchmarks/bench_campaign.py [--runs N]
[--workers W] [--out DIR]``. It prints the wall time of the whole campaign, then the split
of one passive and one active run into simulation, sensors and recording, writing, truth.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from fieldkit.campaign.plan import default_plan
from fieldkit.campaign.runs import plan_runs, simulate_run
from fieldkit.campaign.simulate import simulate_campaign
from fieldkit.campaign.synth import _write, build_recording, truth_frame


def split(index: int) -> str:
    """Time the stages of one run of the default plan (after a warm-up run)."""
    plan = default_plan()
    spec = plan_runs(plan)[index]
    with tempfile.TemporaryDirectory() as tmp:
        simulate_run(plan, plan_runs(plan)[0])  # warm up the compiled code
        t0 = time.perf_counter()
        sim = simulate_run(plan, spec)
        t1 = time.perf_counter()
        rec, _ = build_recording(plan, sim)
        t2 = time.perf_counter()
        _write(rec, Path(tmp) / "run.mcap", plan)
        t3 = time.perf_counter()
        truth_frame(sim, 5).to_parquet(Path(tmp) / "t.parquet")
        t4 = time.perf_counter()
    return (
        f"{spec.run_id:<26} simulate {t1 - t0:5.2f} s  sensors+streams {t2 - t1:5.2f} s  "
        f"write MCAP {t3 - t2:5.2f} s  truth {t4 - t3:5.2f} s"
    )


def main() -> None:
    """Print the measured figures."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=None, help="runs per controller (default 20)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=None, help="keep the campaign here")
    args = ap.parse_args()
    print(f"cpu count {os.cpu_count()}, load average {os.getloadavg()[0]:.2f}")
    print(split(1))
    print(split(25))
    with tempfile.TemporaryDirectory() as tmp:
        out = args.out or tmp
        t0 = time.perf_counter()
        summary = simulate_campaign(None, out, None, args.runs, args.workers)
        wall = time.perf_counter() - t0
        print(summary)
        n = len(summary.runs)
        print(
            f"campaign: {n} runs in {wall:.1f} s on {args.workers} workers "
            f"({wall / n:.2f} s per run; target <= 120 s for 60 runs)"
        )
    # On a shared machine the wall time depends on the load; CPU time does not. Run a
    # few runs in this process and scale: 60 runs' CPU over the workers is the wall time
    # on idle cores (pool start-up excluded).
    with tempfile.TemporaryDirectory() as tmp:
        c0 = time.process_time()
        few = simulate_campaign(None, tmp, None, 2, 1)
        per_run = (time.process_time() - c0) / len(few.runs)
    total = 3 * (args.runs or 20)
    print(
        f"CPU {per_run:.2f} s per run -> {total} runs in ~{per_run * total / args.workers:.0f} s "
        f"on {args.workers} idle cores (load average now {os.getloadavg()[0]:.2f})"
    )


if __name__ == "__main__":
    main()
