"""Speed of the closed loop with each shipped controller, of the default AFSA-BP training,
and the reproducibility of the shipped FNN model.

Targets (issue 3): a 50 s closed-loop run (plant at 1 kHz) with the FNN variable-universe
controller in <= 0.2 s on one core after compilation; the default AFSA-BP training in
<= 5 min on 2 cores. Times are CPU time of this process (``time.process_time``), the median
of ``--repeat`` runs, so that other load on a shared machine does not count; each run is
also shown as a ratio to the passive run measured in the same session.

Reproducibility: the FNN training record is rebuilt from the shipped ``vu-ts`` and AFSA-BP
is retrained with the shipped model's seed and hyper-parameters; the theta must equal the
shipped ``afsa-bp-ts`` bit for bit (``--train``).

Run: ``.venv/bin/python benchmarks/bench_control.py [--actuator ideal] [--train]``.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from fieldkit.control import model_io
from fieldkit.control.registry import default_path, get_controller
from fieldkit.control.training.hybrid import TrainHyper, train
from fieldkit.plant.params import get_preset
from fieldkit.plant.road.profile import make_wheel_inputs
from fieldkit.sim.engine import simulate
from fieldkit.studies.tables import fig8_data

CONTROLLERS = ("passive", "skyhook", "lqr", "ts-fixed", "vu-ts", "bp-ts", "afsa-bp-ts")


def _cpu(fn: object, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.process_time()
        fn()  # type: ignore[operator]
        times.append(time.process_time() - t0)
    return statistics.median(times)


def main() -> None:
    """Print the measured figures."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--actuator", default="ideal")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--train", action="store_true", help="also time and check the training")
    args = ap.parse_args()
    plant = get_preset("paper")
    inp = make_wheel_inputs("class-d", 20.0 / 3.6, 50.0, seed=0, convention="paper")
    base = None
    for name in CONTROLLERS:
        c = None if name == "passive" else get_controller(name, actuator=args.actuator)
        rate = 1000.0 if c is None else c.rate_hz
        simulate(plant, inp, c, actuator=args.actuator)  # compile / warm up

        def run(c: object = c) -> None:
            simulate(plant, inp, c, actuator=args.actuator)  # type: ignore[arg-type]

        t = _cpu(run, args.repeat)
        base = t if base is None else base
        print(
            f"50 s closed loop, plant 1 kHz, {name:<11} (controller {rate:g} Hz, "
            f"{args.actuator}): CPU median {t:.3f} s, {t / base:.2f} x passive"
        )
    if not args.train:
        return
    shipped, prov = model_io.load_with_provenance(default_path("afsa-bp-ts", args.actuator))
    data = fig8_data(args.actuator, "afsa-bp-ts")  # the record it was trained on
    hyper = TrainHyper.from_dict(prov["hyper"])
    t0, c0 = time.perf_counter(), time.process_time()
    res = train("afsa-bp", int(prov["seed"]), data, hyper)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    same = shipped.fnn_theta is not None and np.array_equal(res.theta, shipped.fnn_theta)
    print(
        f"default AFSA-BP training (seed {prov['seed']}): wall {wall:.1f} s, CPU {cpu:.1f} s, "
        f"final error rate {res.final_error_rate:.2f} % (shipped "
        f"{prov['final_error_rate']:.2f} %), theta identical to the shipped model: {same}"
    )


if __name__ == "__main__":
    main()
