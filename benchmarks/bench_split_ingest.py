"""Ingest of a split-logger run against the same run as one file.

Target (issue 13): ingesting a run written as a DAQ TDMS, an IMU MCAP and a CAN BLF with
its run manifest (read all three, align two clocks, merge, convert, store) takes at most
2x the time of the same run as one MCAP file.

The benchmark simulates one run of the default plan (``--duration`` seconds, not timed),
writes it both ways (:func:`fieldkit.campaign.synth.run_one`, with and without
:func:`fieldkit.campaign.split.write_split`) and times, in this process,
:func:`fieldkit.ingest.pipeline.ingest_path` of the MCAP and
:func:`fieldkit.ingest.assemble.ingest_manifest` of the manifest into fresh stores: the
median of ``--repeat`` runs each, and the ratio. It also prints where the split run's time
goes (read, align, convert).

Run::

    .venv/bin/python benchmarks/bench_split_ingest.py               # one 50 s run, 7 repeats
    .venv/bin/python benchmarks/bench_split_ingest.py --duration 20 --repeat 5
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path


def _median_s(fn: Callable[[], object], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    from fieldkit.campaign.plan import default_plan
    from fieldkit.campaign.runs import plan_runs
    from fieldkit.campaign.split import write_split
    from fieldkit.campaign.synth import run_one
    from fieldkit.ingest.assemble import assemble, assembly_to_run, ingest_manifest
    from fieldkit.ingest.pipeline import IngestOptions, ingest_path
    from fieldkit.store import RunStore

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=50.0, help="run length [s]")
    ap.add_argument("--repeat", type=int, default=7, help="timed repeats (median)")
    args = ap.parse_args()
    plan = default_plan().with_runs(1)
    plan = dataclasses.replace(plan, runs=dataclasses.replace(plan.runs, duration_s=args.duration))
    spec = plan_runs(plan)[0]
    force = IngestOptions(force=True)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        single = run_one(plan, spec, root / "single")
        split = run_one(plan, spec, root / "split", write=write_split)
        mcap = root / "single" / single["file"]
        manifest = root / "split" / split["file"]
        s1, s2 = RunStore(root / "s1"), RunStore(root / "s2")
        for _ in range(2):  # warm-up: imports, numba, page cache
            ingest_path(mcap, s1, options=force)
            ingest_manifest(manifest, s2, options=force)
        t_single = _median_s(lambda: ingest_path(mcap, s1, options=force), args.repeat)
        t_split = _median_s(lambda: ingest_manifest(manifest, s2, options=force), args.repeat)
        t_assemble = _median_s(lambda: assemble(manifest), args.repeat)
        asm = assemble(manifest)
        t_convert = _median_s(lambda: assembly_to_run(asm), args.repeat)
    print(f"one run of {args.duration:g} s, median of {args.repeat}:")
    print(f"  single file (MCAP)            {t_single:7.3f} s")
    print(f"  split loggers (TDMS+MCAP+BLF) {t_split:7.3f} s")
    print(f"    read + align + merge        {t_assemble:7.3f} s")
    print(f"    convert (recording_to_run)  {t_convert:7.3f} s")
    print(f"  ratio split / single          {t_split / t_single:7.2f}  (target <= 2)")


if __name__ == "__main__":
    main()
