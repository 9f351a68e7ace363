"""Wall time of a 50 s passive nonlinear simulation at 1 kHz, and the speed-up over the
plain ``scipy.integrate.solve_ivp`` implementation of the same model, in the same run.

    .venv/bin/python benchmarks/bench_simulate.py [--repeats 7] [--ref-duration 10]

Target (issue 2): <= 0.1 s after warm-up, i.e. >= 500x real time, on one core. Both wall
time and process CPU time are printed: on a shared machine the wall time includes waiting
for a core, the CPU time does not. The reference integrates ``--ref-duration`` seconds of
the same road (its cost is linear in the simulated time; the whole 50 s takes ~5 min) and
its time is scaled to 50 s for the ratio.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from fieldkit.plant.params import get_preset
from fieldkit.plant.road.profile import make_wheel_inputs
from fieldkit.sim.engine import simulate
from fieldkit.sim.reference import simulate_reference


def main() -> None:
    """Run the benchmark and print the figures."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7, help="timed engine runs (median)")
    ap.add_argument(
        "--ref-duration", type=float, default=10.0, help="seconds simulated by solve_ivp"
    )
    args = ap.parse_args()
    plant = get_preset("paper")
    duration = 50.0
    road = make_wheel_inputs("class-d", 20 / 3.6, duration, seed=0, convention="paper")
    t0 = time.perf_counter()
    simulate(plant, road)  # warm-up: loads (or compiles) the numba cache
    warm = time.perf_counter() - t0
    times, cpu = [], []
    for _ in range(args.repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        simulate(plant, road)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    med = statistics.median(times)
    med_cpu = statistics.median(cpu)
    print("engine: 50 s passive, nonlinear struts, RK4 at 1 kHz, valve actuator")
    print(f"  warm-up (cache load or compile): {warm:.2f} s")
    print(f"  median of {args.repeats}: {med * 1e3:.1f} ms  ({duration / med:.0f}x real time)")
    print(f"  median CPU time: {med_cpu * 1e3:.1f} ms  ({duration / med_cpu:.0f}x real time)")
    print(
        f"  target <= 100 ms (wall): {'met' if med <= 0.1 else 'NOT met'}; (CPU): "
        f"{'met' if med_cpu <= 0.1 else 'NOT met'}"
    )

    ref_road = (
        road
        if args.ref_duration >= duration
        else make_wheel_inputs("class-d", 20 / 3.6, args.ref_duration, seed=0, convention="paper")
    )
    t0 = time.perf_counter()
    ref = simulate_reference(plant, ref_road)
    t_ref = time.perf_counter() - t0
    t_ref_50 = t_ref * duration / ref_road.duration_s
    r_same = simulate(plant, ref_road)  # the engine on the very road the reference used
    err = np.sqrt(np.mean((r_same.acc[:, 0] - ref.acc[:, 0]) ** 2)) / np.sqrt(
        np.mean(ref.acc[:, 0] ** 2)
    )
    print(f"reference: solve_ivp RK45 rtol 1e-5, {ref_road.duration_s:g} s simulated")
    print(f"  wall time {t_ref:.1f} s ({ref.n_rhs} RHS calls); scaled to 50 s: {t_ref_50:.1f} s")
    print(f"  speed-up of the engine (wall/wall): {t_ref_50 / med:.0f}x")
    print(f"  body_acc RMS difference engine vs reference: {err:.2%}")


if __name__ == "__main__":
    main()
