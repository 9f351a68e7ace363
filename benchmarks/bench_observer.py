"""Speed of the nonlinear (extended Kalman) observer on a 50 s run, beside the linear one.

Target (issue 15): the offline observer on a 50 s run in <= 1 s on one core. A recorded
run is 50 s at the analysis rate of 200 Hz (10 000 samples); the observer is set up as the
report's check sets it up for a run with every Table 5 sensor (``fieldkit.checks.observe.
recorded_tuning``: sensor low-passes and offsets as states), passive and under the valve,
and at the 1 kHz of the Fig. 5 study. Times are CPU time of this process
(``time.process_time``), the median of ``--repeat`` runs after one compiling run (also on a
field vehicle's plant: the identified seal friction and valve effects in the model), each also
as a ratio to the linear steady-state filter and to filterpy's time-varying linear filter
measured in the same session; on a recorded run also the offline heave channel
(:func:`fieldkit.checks.observe.heave_channel`). The per-sample time is the cost of one
:func:`fieldkit.control.observer_nonlinear_kernel.ekf_step`.

In the loop (unless ``--no-inloop``): the controller tick of the observer-based peers
(skyhook, LQR with their shipped gains, valve and ideal actuator) with the linear observer
and with the extended one (``observer="nonlinear"``), each the median CPU time of
:func:`fieldkit.control.kernels.control_step` over a 10 000-tick record in a compiled loop,
and the ratio of the two in the same run; then a whole closed-loop ``simulate`` of a 20 s
class-D road at 20 km/h (1 kHz) with each, beside the passive run.

Run: ``.venv/bin/python benchmarks/bench_observer.py [--repeat 3] [--no-offline | --no-inloop]``.
"""

from __future__ import annotations

import argparse
import functools
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numba import njit

from fieldkit.checks.observe import heave_channel, sensor_models
from fieldkit.control.kernels import control_step
from fieldkit.control.observer import KalmanObserver, KalmanTuning, plant_model
from fieldkit.control.observer_nonlinear import NonlinearObserver, NonlinearTuning
from fieldkit.core import signals as sig
from fieldkit.plant.field import FieldEffects, apply_effects
from fieldkit.plant.params import PlantParams, get_preset


def _cpu(fn: Callable[[], object], repeat: int) -> float:
    fn()  # compile / warm up
    times = []
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        times.append(time.process_time() - t0)
    return statistics.median(times)


def _record(n: int, plant_static: np.ndarray, area: float, seed: int) -> np.ndarray:
    """Readings of the right size and scale (the cost does not depend on their values)."""
    rng = np.random.default_rng(seed)
    y = np.zeros((n, sig.N_Y))
    y[:, sig.Y_CORNER_ACC : sig.Y_CORNER_ACC + 4] = rng.normal(0.0, 2.0, (n, 4))
    y[:, [sig.Y_PITCH_RATE, sig.Y_ROLL_RATE]] = rng.normal(0.0, 0.03, (n, 2))
    y[:, sig.Y_DEFL : sig.Y_DEFL + 4] = rng.normal(0.0, 0.01, (n, 4))
    y[:, sig.Y_PRESSURE : sig.Y_PRESSURE + 4] = plant_static / area + rng.normal(0.0, 3e5, (n, 4))
    return y


@njit(cache=False)
def _ticks(kind: int, p: np.ndarray, s: np.ndarray, y: np.ndarray, dt: float) -> float:
    """Run the controller kernel over every row of ``y``; returns a checksum of the forces."""
    u = np.zeros(4)
    d = np.zeros(sig.N_D)
    acc = 0.0
    for k in range(y.shape[0]):
        control_step(kind, p, s, y[k], dt, u, d)
        acc += u[0]
    return acc


def _inloop(plant: PlantParams, repeat: int) -> None:
    """Controller tick and closed-loop run time, linear against extended observer."""
    from fieldkit.control.gains import tuned_lqr, tuned_skyhook
    from fieldkit.plant.road.profile import make_wheel_inputs
    from fieldkit.sim.engine import simulate

    n = 10_000
    y = _record(n, np.asarray(plant.sprayer.static_strut_load_n), plant.hps.area_rodless_m2, 3)
    road = make_wheel_inputs("class-d", 20.0 / 3.6, 20.0, seed=1, convention="paper")
    passive = _cpu(functools.partial(simulate, plant, road, None, actuator="valve"), repeat)
    print(f"\nin the loop (controller tick over {n} ticks; closed loop 20 s class D at 1 kHz, "
          f"passive {passive:.3f} s)")  # fmt: skip
    print(f"{'controller':<22} {'linear tick':>11} {'EKF tick':>9} {'ratio':>6} "
          f"{'linear run':>10} {'EKF run':>8}")  # fmt: skip
    for name, factory in (("skyhook", tuned_skyhook), ("lqr", tuned_lqr)):
        for actuator in ("valve", "ideal"):
            tick: dict[str, float] = {}
            run: dict[str, float] = {}
            for obs in ("linear", "nonlinear"):
                ctrl = factory(plant, actuator, observer=obs, ekf_actuator=actuator)
                p = np.ascontiguousarray(ctrl.pack())
                dt = 1.0 / ctrl.rate_hz

                def go(c: Any = ctrl, pp: np.ndarray = p, step: float = dt) -> float:
                    return float(_ticks(c.kind, pp, c.initial_state(), y, step))

                tick[obs] = _cpu(go, repeat) / n
                run[obs] = _cpu(
                    functools.partial(simulate, plant, road, ctrl, actuator=actuator), repeat
                )
            print(
                f"{name + ', ' + actuator:<22} {1e6 * tick['linear']:>9.2f}us "
                f"{1e6 * tick['nonlinear']:>7.1f}us {tick['nonlinear'] / tick['linear']:>6.1f} "
                f"{run['linear']:>9.3f}s {run['nonlinear']:>7.3f}s"
            )


def main() -> None:
    """Print the measured figures."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-offline", action="store_true", help="only the in-loop figures")
    ap.add_argument("--no-inloop", action="store_true", help="only the offline figures")
    args = ap.parse_args()
    plant = get_preset("paper")
    if not args.no_offline:
        _offline(plant, args.repeat)
    if not args.no_inloop:
        _inloop(plant, args.repeat)


def _offline(plant: PlantParams, repeat: int) -> None:
    """The offline observer on 50 s records."""
    static = np.asarray(plant.sprayer.static_strut_load_n)
    area = plant.hps.area_rodless_m2
    filters, biases = sensor_models()
    recorded = {"filters": filters, "biases": biases}
    # the report's observer on a field vehicle: the identified payload, seal friction and
    # valve-side effects in its model (the demo's magnitudes, docs/field.md)
    field = apply_effects(
        plant,
        FieldEffects(
            payload_kg=370.0, seal_friction_n=300.0, pump_shortfall=0.77, valve_deadband=0.19
        ),
    )
    cases: tuple[tuple[str, float, bool, dict[str, Any], PlantParams], ...] = (
        ("recorded run, passive", 200.0, False, recorded, plant),
        ("recorded run, valve", 200.0, True, recorded, plant),
        ("field vehicle, valve", 200.0, True, recorded, field),
        ("Fig. 5 study, passive", 1000.0, False, {}, plant),
        ("Fig. 5 study, valve", 1000.0, True, {}, plant),
    )
    print(f"{'case':<24} {'rate':>6} {'n':>3} {'nonlinear':>10} {'per tick':>9} "
          f"{'lin. steady':>11} {'ratio':>6} {'filterpy':>9} {'ratio':>6}")  # fmt: skip
    for label, rate, valve, extra, model in cases:
        dt = 1.0 / rate
        n = round(50.0 * rate)
        y = _record(n, static, area, 1)
        spool = np.zeros((n, 4))
        if valve:
            spool[:] = np.clip(np.random.default_rng(2).normal(0.0, 0.5, (n, 4)), -1, 1)
        ekf = NonlinearObserver(model, NonlinearTuning(valve=valve, **extra), dt)
        t_nl = _cpu(functools.partial(ekf.run, y, None, spool), repeat)
        kal = KalmanTuning()
        lin = KalmanObserver(plant_model(plant, kal), kal, dt)
        t_ss = _cpu(functools.partial(lin.run, y, steady_state=True), repeat)
        # filterpy's loop is slow: a tenth of the run, scaled
        t_fp = 10.0 * _cpu(functools.partial(lin.run, y[: n // 10], steady_state=False), 1)
        print(
            f"{label:<24} {rate:>5.0f}H {ekf.model.n:>3} {t_nl:>9.3f}s "
            f"{1e6 * t_nl / n:>7.1f}us {t_ss:>10.3f}s {t_nl / t_ss:>6.1f} {t_fp:>8.2f}s "
            f"{t_nl / t_fp:>6.2f}"
        )
        if extra:  # a recorded run: the offline heave channel on the filter's result
            res = ekf.run(y, None, spool)
            acc = y[:, sig.Y_CORNER_ACC : sig.Y_CORNER_ACC + 4]
            acc = acc - acc.mean(axis=0)
            levers = plant.sprayer.corner_lever_m
            t_hc = _cpu(functools.partial(heave_channel, res, acc, rate, levers), repeat)
            print(f"{'  + heave channel':<24} {rate:>5.0f}H {'':>3} {t_hc:>9.3f}s")


if __name__ == "__main__":
    main()
