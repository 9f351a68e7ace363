"""Ingest throughput: a directory of recordings into a fresh run store.

Target (issue 4): the full 60-run campaign (3 controllers x 20 runs x 50 s) ingested in at
most 30 s on 2 cores.

Without ``--dir`` the benchmark writes its own campaign first (not timed): ``--runs``
recordings of ``--duration`` seconds with every topic of the recording contract
(:func:`tests.recording.example.example_recording`: the Table 5 sensor models, 12 DAQ
channels at 1 kHz, the IMU at 200 Hz, speed, valve commands, controller state, oil
temperature), as MCAP. It then times

* ``ingest``: :func:`fieldkit.ingest.ingest_directory` into an empty store with
  ``--workers`` processes (pool start-up included, as a user sees it);
* ``re-run``: the same call again, which must skip every recording (one hash each);
* ``stages``: decode, convert and store of one recording in this process, for where the
  time goes.

Run::

    .venv/bin/python benchmarks/bench_ingest.py                 # 60 x 50 s, 2 workers
    .venv/bin/python benchmarks/bench_ingest.py --runs 6 --duration 10
    .venv/bin/python benchmarks/bench_ingest.py --dir CAMPAIGN_DIR
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path


def write_campaign(out: Path, runs: int, duration_s: float) -> None:
    """``runs`` example recordings (3 controllers in turn) as MCAP files in ``out``."""
    from fieldkit.recording.mcap import write_mcap
    from tests.recording.example import example_recording

    controllers = ("passive", "bp-ts", "afsa-bp-ts")
    for i in range(runs):
        rec = example_recording(duration_s, seed=i)
        ctrl = controllers[i % 3]
        index = i // 3
        rec.metadata.update(
            {
                "controller": ctrl,
                "run_index": index,
                "run_id": f"bench/{ctrl}/{index:02d}",
                "campaign": "bench",
            }
        )
        write_mcap(rec, out / f"{ctrl}_{index:02d}.mcap")


def stages(path: Path, store_dir: Path) -> dict[str, float]:
    """Wall time of each stage for one recording [s] (median of 3)."""
    import statistics

    from fieldkit.ingest.pipeline import recording_to_run, source_digest
    from fieldkit.recording.mcap import read_mcap
    from fieldkit.store import RunStore

    store = RunStore(store_dir)
    times: dict[str, list[float]] = {"hash": [], "decode": [], "convert": [], "store": []}
    for _ in range(3):
        t0 = time.perf_counter()
        sha = source_digest(path)
        t1 = time.perf_counter()
        rec = read_mcap(path)
        t2 = time.perf_counter()
        run = recording_to_run(rec, source_sha256=sha)
        t3 = time.perf_counter()
        store.put(run)
        t4 = time.perf_counter()
        for k, a, b in (
            ("hash", t0, t1),
            ("decode", t1, t2),
            ("convert", t2, t3),
            ("store", t3, t4),
        ):
            times[k].append(b - a)
    return {k: statistics.median(v) for k, v in times.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--dir", type=Path, help="ingest these recordings instead")
    parser.add_argument("--runs", type=int, default=60)
    parser.add_argument("--duration", type=float, default=50.0, help="[s] per run")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()

    from fieldkit.ingest import ingest_directory
    from fieldkit.store import RunStore

    with tempfile.TemporaryDirectory() as tmp:
        tmpdir = Path(tmp)
        src = args.dir
        if src is None:
            src = tmpdir / "campaign"
            src.mkdir()
            t0 = time.perf_counter()
            write_campaign(src, args.runs, args.duration)
            print(
                f"wrote {args.runs} x {args.duration:g} s recordings in "
                f"{time.perf_counter() - t0:.1f} s (not timed below)"
            )
        size = sum(p.stat().st_size for p in src.rglob("*") if p.is_file())
        store = RunStore(tmpdir / "store")
        report = ingest_directory(src, store, workers=args.workers, progress=False)
        n = len(report.reports)
        print(
            f"ingest : {n} recordings, {size / 1e6:.0f} MB, {args.workers} workers: "
            f"{report.seconds:.2f} s = {n / report.seconds:.2f} runs/s, "
            f"{report.n_values / report.seconds / 1e6:.2f} M raw values/s "
            f"({report.n_ok} ok, {report.n_failed} failed)"
        )
        again = ingest_directory(src, store, workers=args.workers, progress=False)
        print(f"re-run : {again.n_skipped} skipped in {again.seconds:.2f} s")
        check = store.verify()
        print(f"store  : {check}")
        first = sorted(src.glob("*.mcap"))
        if first:
            st = stages(first[0], tmpdir / "stages")
            total = sum(st.values())
            parts = ", ".join(f"{k} {v * 1e3:.0f} ms" for k, v in st.items())
            print(f"stages : one recording in this process: {parts} (total {total:.3f} s)")
        target = 30.0
        if n == 60:
            verdict = "meets" if report.seconds <= target else "MISSES"
            print(
                f"target : 60 runs in <= {target:g} s on 2 cores: {verdict} "
                f"({report.seconds:.1f} s)"
            )


if __name__ == "__main__":
    main()
