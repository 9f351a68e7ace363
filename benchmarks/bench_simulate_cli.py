"""Real-time ratio of ``fieldkit simulate --out FILE.parquet`` end to end (in process,
imports excluded) against the compiled engine alone, both measured in the same run.

    .venv/bin/python benchmarks/bench_simulate_cli.py [--repeats 5] [--durations 10 500]

The command path is :func:`fieldkit.cli.main` as the console script calls it: argument
parsing, the output check, the road, the engine, the Parquet file and the printed metrics.
The engine path is :func:`fieldkit.sim.engine.simulate` on the same road, already built.
Target (issue 11, item 7): >= 500x real time for a 500 s run on one core. Wall time and
process CPU time are printed: on a shared machine the wall time includes waiting for a
core, the CPU time does not. Run it on one core with ``taskset -c 0`` and one BLAS thread.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import statistics
import tempfile
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path

from fieldkit.cli import main as cli_main
from fieldkit.plant.params import get_preset
from fieldkit.plant.road.profile import make_wheel_inputs
from fieldkit.sim.engine import simulate


def _timed(run: Callable[[], object], repeats: int) -> tuple[float, float]:
    """Median wall and CPU time [s] of ``repeats`` calls."""
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        run()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return statistics.median(wall), statistics.median(cpu)


def main() -> None:
    """Run the benchmark and print the figures."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="timed runs per path (median)")
    ap.add_argument(
        "--durations", type=float, nargs="+", default=[10.0, 500.0], help="simulated [s]"
    )
    args = ap.parse_args()
    plant = get_preset("paper")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run.parquet"

        def command(duration: float) -> None:
            argv = ["simulate", "--duration", f"{duration:g}", "--out", str(out)]
            with contextlib.redirect_stdout(io.StringIO()):
                if cli_main(argv) != 0:
                    raise SystemExit(f"fieldkit {' '.join(argv)} failed")

        command(1.0)  # warm-up: loads (or compiles) the numba caches of every path
        print("fieldkit simulate --road class-d --speed 20 --out FILE.parquet (passive, valve)")
        print(f"{'duration':>9} {'path':<8} {'wall':>9} {'x real':>8} {'cpu':>9} {'x real':>8}")
        for duration in args.durations:
            road = make_wheel_inputs(
                "class-d",
                20 / 3.6,
                duration,
                seed=0,
                convention="paper",
                wheelbase_m=plant.sprayer.wheelbase_m,
                track_m=plant.sprayer.track_m,
            )
            rows = {
                "engine": _timed(partial(simulate, plant, road), args.repeats),
                "command": _timed(partial(command, duration), args.repeats),
            }
            for path, (wall, cpu) in rows.items():
                print(
                    f"{duration:>8g}s {path:<8} {wall * 1e3:>7.0f}ms {duration / wall:>7.0f}x "
                    f"{cpu * 1e3:>7.0f}ms {duration / cpu:>7.0f}x"
                )
            (e_wall, e_cpu), (c_wall, c_cpu) = rows["engine"], rows["command"]
            size = out.stat().st_size / 1e6
            print(
                f"{'':>10}command / engine: {c_wall / e_wall:.2f} (wall), "
                f"{c_cpu / e_cpu:.2f} (cpu); file {size:.0f} MB"
            )
        print(f"median of {args.repeats}; target >= 500x real time for 500 s (command)")


if __name__ == "__main__":
    main()
