"""Small synthetic runs for the observer and replay tests, built with engine.simulate.

A run is simulated at 1 kHz with seeded sensor noise that the controller sees in the loop;
the run's channels are the same noisy measurements (and the spool opening the engine logs
as the valve command), decimated to the 200 Hz analysis rate (or ``run_hz``), the strut
velocities differentiated as ingest does. The truth table has the campaign's truth columns.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import signal

from fieldkit.campaign.synth import truth_columns
from fieldkit.control.base import Controller
from fieldkit.control.observer import KalmanTuning, sensor_noise
from fieldkit.control.observer_result import measurements_from_states
from fieldkit.core.run import Run, RunMeta
from fieldkit.core.signals import CORNERS, N_Y
from fieldkit.plant.linear import corner_matrix
from fieldkit.plant.params import PlantParams
from fieldkit.plant.road.inputs import WheelInputs
from fieldkit.plant.road.profile import make_wheel_inputs
from fieldkit.sim.engine import simulate
from fieldkit.sim.result import SimulationResult

SIM_HZ = 1000.0
RUN_HZ = 200.0
LEAD_S = 2.0
"""Start-up left out of the run (the plant starts at rest on a moving road)."""


def strut_velocity(defl_m: np.ndarray, fs_hz: float = RUN_HZ) -> np.ndarray:
    """Strut velocity [m/s] as ingest derives it (Savitzky-Golay, order 4, a 55 ms window:
    11 samples at 200 Hz, fieldkit.ingest.derive's defaults, not imported to keep the
    tests apart)."""
    n = round(0.055 * fs_hz) // 2 * 2 + 1
    return np.asarray(signal.savgol_filter(defl_m, n, 4, deriv=1, delta=1.0 / fs_hz, mode="interp"))


@dataclass(frozen=True)
class Synthetic:
    run: Run
    truth: pd.DataFrame
    result: SimulationResult
    inputs: WheelInputs
    window: slice
    """Slice of the simulation's samples the run covers (every ``step``-th)."""
    step: int


def synthetic_run(
    plant: PlantParams,
    controller: Controller | None = None,
    *,
    actuator: str = "valve",
    road: str = "class-d",
    speed_mps: float = 15.0 / 3.6,
    duration_s: float = 12.0,
    seed: int = 0,
    noise: bool = True,
    name: str = "passive",
    run_hz: float = RUN_HZ,
) -> Synthetic:
    """One synthetic run (see the module docstring); ``run_hz`` [Hz] must divide 1 kHz."""
    inputs = make_wheel_inputs(
        road,
        speed_mps,
        duration_s + LEAD_S,
        fs_hz=SIM_HZ,
        seed=seed,
        convention="iso",
        wheelbase_m=plant.sprayer.wheelbase_m,
        track_m=plant.sprayer.track_m,
    )
    tun = KalmanTuning()
    n = inputs.n
    meas = sensor_noise(tun, n, seed=[seed, 9]) if noise else np.zeros((n, N_Y))
    # the engine takes one noise row per control tick; the record keeps every sample's
    n_sub = 1 if controller is None else round(SIM_HZ / controller.rate_hz)
    res = simulate(
        plant, inputs, controller, actuator=actuator, meas_noise=meas[::n_sub], seed=seed
    )
    t_m = corner_matrix(plant)
    y = measurements_from_states(res.x, res.acc, t_m[:, 1], t_m[:, 2]) + meas
    step = round(SIM_HZ / run_hz)
    first = round(LEAD_S * SIM_HZ)
    idx = np.arange(first, n, step)
    t = (idx - first) / SIM_HZ
    cols: dict[str, np.ndarray] = {"t": t}
    cols["body_acc"] = y[idx, 0]
    cols["pitch_acc"] = y[idx, 1]
    cols["roll_acc"] = y[idx, 2]
    cols["pitch_rate"] = y[idx, 3]
    cols["roll_rate"] = y[idx, 4]
    area = plant.hps.area_rodless_m2
    pressure = (res.static_strut_load_n + res.strut_force_dyn_n + res.act_force_n) / area
    volts = res.valve_voltage_v
    for i, c in enumerate(CORNERS):
        cols[f"corner_acc_{c}"] = y[idx, 5 + i]
        cols[f"defl_{c}"] = y[idx, 9 + i]
        cols[f"defl_vel_{c}"] = strut_velocity(y[idx, 9 + i], run_hz)
        cols[f"pressure_{c}"] = pressure[idx, i]
        cols[f"valve_cmd_{c}"] = volts[idx, i]
    cols["speed"] = res.q_m[idx, 0] * 0.0 + speed_mps
    cols["distance"] = speed_mps * t
    meta = RunMeta(
        run_id=f"test/{name}/{seed:02d}",
        campaign="test",
        controller=name,
        run_index=seed,
        target_speed_mps=speed_mps,
        start_time_ns=0,
        extra={"actuator": actuator},
    )
    run = Run(meta=meta, data=pd.DataFrame(cols))
    truth: dict[str, np.ndarray] = {"t": t, **truth_columns(res, idx)}
    return Synthetic(run, pd.DataFrame(truth), res, inputs, slice(first, n, step), step)
