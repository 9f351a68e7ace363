"""Orientation of a raw IMU: speed and accuracy of imufusion (x-io Fusion) and ahrs.

Speed: one hour of a 200 Hz IMU (720 000 samples: a simulated 60 s of the Table 5 IMU,
repeated), on one core, median over repeats, as x real time and as a multiple of a
baseline measured in the same run (a bare Python loop over the samples, the floor of any
per-sample route). Routes:

* ``fieldkit``: :func:`fieldkit.ingest.orientation.estimate_orientation` (imufusion, float32
  rows, chained calls, the 60 s bias pass and the full pass);
* ``imufusion float64 loop``: one ``update_no_magnetometer`` per sample on float64 rows and
  a ``get_quaternion`` into an array, the obvious loop;
* ``ahrs Madgwick / Mahony / EKF``: the ``ahrs`` package's batch constructors (a Python
  loop inside), timed on the first ``--ahrs-seconds`` of the hour and scaled to the hour
  (an hour would take minutes each).

Accuracy: RMS roll and pitch error [deg] against the simulator's truth, from a cold start,
on (a) the default campaign's first run (50 s, quaternions not used) and (b) a start from
rest followed by a 0.8 m/s^2 pull-away (``tests/ingest/test_orientation.py``), for the
same routes plus Fusion with its suggested settings (10 deg rejection, no bias pass).
Run: ``.venv/bin/python benchmarks/bench_orientation.py [--repeats 5] [--ahrs-seconds 60]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

# the repository root, for tests.ingest.test_orientation's synthetic truth
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fieldkit.ingest.derive import pitch_roll
from fieldkit.ingest.orientation import OrientationSettings, estimate_orientation
from fieldkit.sensors.analog import G_MPS2

HOUR_S = 3600.0
RATE_HZ = 200.0


def _timed(fn: Callable[[], Any], repeats: int) -> tuple[tuple[float, float], Any]:
    """Median wall and CPU time of this process [s], and the last result."""
    walls, cpus, out = [], [], None
    for _ in range(repeats):
        w0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
    return (statistics.median(walls), statistics.median(cpus)), out


def _pin_one_core() -> None:
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})


# --- routes: (t_ns, acc [m/s^2], gyro [rad/s], mag) -> q (n, 4) xyzw --------------------
Imu = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]


def fieldkit_route(imu: Imu) -> np.ndarray:
    t, acc, gyr, mag = imu
    return estimate_orientation(t, acc, gyr, mag).q_xyzw


def fusion_suggested(imu: Imu) -> np.ndarray:
    t, acc, gyr, mag = imu
    s = OrientationSettings(acceleration_rejection_deg=10.0, bias_window_s=0.0)
    return estimate_orientation(t, acc, gyr, mag, settings=s).q_xyzw


def imufusion_float64_loop(imu: Imu) -> np.ndarray:
    import imufusion

    _, acc, gyr, _ = imu
    ahrs = imufusion.Ahrs()
    ahrs.set_settings(
        imufusion.AhrsSettings(
            sample_rate=RATE_HZ, convention=imufusion.CONVENTION_ENU, acceleration_rejection=3.0
        )
    )
    g = np.degrees(gyr)
    a = acc / G_MPS2
    out = np.empty((len(g), 4))
    for i in range(len(g)):
        ahrs.update_no_magnetometer(g[i], a[i])
        out[i] = ahrs.get_quaternion()
    return np.column_stack([out[:, 1:], out[:, :1]])


def _ahrs(name: str) -> Callable[[Imu], np.ndarray]:
    def route(imu: Imu) -> np.ndarray:
        from ahrs.filters import EKF, Madgwick, Mahony

        _, acc, gyr, _ = imu
        cls = {"Madgwick": Madgwick, "Mahony": Mahony, "EKF": EKF}[name]
        q = cls(gyr=gyr, acc=acc, frequency=RATE_HZ).Q  # (w, x, y, z)
        return np.column_stack([q[:, 1:], q[:, :1]])

    route.__name__ = f"ahrs {name}"
    return route


def bare_loop(imu: Imu) -> int:
    """The baseline: a Python loop that only touches each sample's two rows."""
    _, acc, gyr, _ = imu
    k = 0
    for _g, _a in zip(gyr, acc, strict=True):
        k += 1
    return k


# --- data ------------------------------------------------------------------------------
def analytic_run(seconds: float, seed: int = 4) -> tuple[Imu, np.ndarray, np.ndarray]:
    """At rest 5 s, a 0.8 m/s^2 pull-away, pitching and rolling: the Table 5 IMU's outputs
    and the true pitch and roll at its samples [rad]."""
    from fieldkit.sensors import sensor_set
    from tests.ingest.test_orientation import _analytic_truth

    truth, pitch, roll = _analytic_truth(seconds)
    r = sensor_set().simulate(truth, seed=seed)
    i = r.imu
    imu = (r.imu_stamp_ns, i.linear_acceleration, i.angular_velocity, i.magnetic_field)
    return imu, pitch[i.index], roll[i.index]


def campaign_run() -> tuple[Imu, np.ndarray, np.ndarray]:
    """The default campaign's first 50 s run: IMU outputs and true pitch and roll [rad]."""
    from fieldkit.campaign.plan import default_plan
    from fieldkit.campaign.runs import plan_runs, simulate_run
    from fieldkit.campaign.synth import build_recording

    plan = default_plan()
    sim = simulate_run(plan, plan_runs(plan)[0])
    rec, _ = build_recording(plan, sim)
    imu, mag = rec.messages("/imu"), rec.messages("/imu/mag")
    idx = np.arange(sim.window.start, sim.window.stop, 5)
    data = (
        imu.stamp_ns,
        imu["linear_acceleration"],
        imu["angular_velocity"],
        mag["magnetic_field"],
    )
    return data, sim.result.x[idx, 1], sim.result.x[idx, 2]


def hour(segment: Imu) -> Imu:
    t, acc, gyr, mag = segment
    reps = int(np.ceil(HOUR_S * RATE_HZ / len(t)))
    n = round(HOUR_S * RATE_HZ)
    stamps = t[0] + np.arange(n, dtype=np.int64) * round(1e9 / RATE_HZ)
    return (
        stamps,
        np.tile(acc, (reps, 1))[:n],
        np.tile(gyr, (reps, 1))[:n],
        None if mag is None else np.tile(mag, (reps, 1))[:n],
    )


def _rms_deg(x: np.ndarray) -> float:
    return float(np.degrees(np.sqrt(np.mean(np.square(x)))))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--ahrs-seconds", type=float, default=60.0)
    ap.add_argument("--no-campaign", action="store_true", help="skip the 50 s campaign run")
    args = ap.parse_args()
    _pin_one_core()
    import ahrs
    import imufusion  # noqa: F401

    from fieldkit.ingest.orientation import library_version

    print(f"imufusion {library_version()}, ahrs {ahrs.__version__}, one core")
    seg, _, _ = analytic_run(60.0)
    big = hour(seg)
    (_, base_c), _ = _timed(lambda: bare_loop(big), args.repeats)
    print(f"baseline (bare Python loop over {len(big[0])} samples): {base_c:.3f} s CPU")
    print(f"{'route':28s} {'CPU s/hour':>10s} {'x real time':>12s} {'x baseline':>11s}")
    part = round(args.ahrs_seconds * RATE_HZ)
    short = (big[0][:part], big[1][:part], big[2][:part], None)
    routes: list[tuple[str, Callable[[Imu], Any], Imu, float]] = [
        ("fieldkit (imufusion)", fieldkit_route, (big[0], big[1], big[2], None), 1.0),
        ("fieldkit + magnetometer", fieldkit_route, big, 1.0),
        ("imufusion float64 loop", imufusion_float64_loop, big, 1.0),
    ] + [
        (f"ahrs {n} (scaled)", _ahrs(n), short, len(big[0]) / part)
        for n in ("Madgwick", "Mahony", "EKF")
    ]
    for name, fn, data, scale in routes:
        reps = args.repeats if scale == 1.0 else max(1, args.repeats // 2)
        (_, cpu), _ = _timed(lambda fn=fn, data=data: fn(data), reps)
        cpu *= scale
        print(f"{name:28s} {cpu:10.2f} {HOUR_S / cpu:12.0f} {cpu / base_c:11.1f}")

    print("\nRMS error against the truth from a cold start [deg], roll / pitch")
    cases = [("pull-away from rest, 30 s", *analytic_run(30.0))]
    if not args.no_campaign:
        cases.append(("campaign run 0, 50 s", *campaign_run()))
    acc_routes: list[tuple[str, Callable[[Imu], np.ndarray]]] = [
        ("fieldkit (imufusion)", fieldkit_route),
        ("Fusion suggested settings", fusion_suggested),
        ("ahrs Madgwick", _ahrs("Madgwick")),
        ("ahrs Mahony", _ahrs("Mahony")),
        ("ahrs EKF", _ahrs("EKF")),
    ]
    print(f"{'route':28s} " + " ".join(f"{c[0]:>28s}" for c in cases))
    for name, fn in acc_routes:
        cells = []
        for _, data, pitch, roll in cases:
            p, r = pitch_roll(fn(data))
            cells.append(f"{_rms_deg(r - roll):13.3f} / {_rms_deg(p - pitch):<12.3f}")
        print(f"{name:28s} " + " ".join(cells))


if __name__ == "__main__":
    main()
