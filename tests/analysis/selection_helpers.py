"""The in-memory test campaign of the selection, field-table and report tests.

Three "road responses" (body, pitch, roll) are fixed functions of the position along the
section; every run drives over it at its own speed from its own start point, so its signals
are the road responses sampled along its own path, scaled by the controller and with sensor
noise. The planted best run of each controller holds the target speed exactly, starts at the
reference oil temperature and has the least noise.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import integrate, signal

from fieldkit.core.run import QualityFlag, Run, RunMeta

FS_HZ = 200.0
DURATION_S = 50.0
TARGET_MPS = 15.0 / 3.6
GAINS = {"passive": 1.0, "bp-ts": 0.91, "afsa-bp-ts": 0.82}
"""Amplitude of each controller's response relative to passive (what Table 6 measures)."""
SCALES = {"body_acc": 1.83, "pitch_acc": 0.92, "roll_acc": 0.36}
"""Passive RMS of each channel [m/s^2, rad/s^2, rad/s^2] (Table 6's order of magnitude)."""
BEST_INDEX = 2
OIL_REF_DEGC = 40.0


def road_responses(seed: int) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Channel -> (position [m], response) on -20 .. 280 m, 0.12-1.2 cycles/m content."""
    rng = np.random.default_rng(seed)
    x = np.arange(-20.0, 280.0, 0.01)
    sos = signal.butter(4, [0.12, 1.2], btype="bandpass", fs=100.0, output="sos")
    out = {}
    for ch, scale in SCALES.items():
        y = signal.sosfiltfilt(sos, rng.standard_normal(x.size))
        out[ch] = (x, y / np.sqrt(np.mean(y * y)) * scale)
    return out


def make_run(
    controller: str,
    index: int,
    *,
    road: dict[str, tuple[np.ndarray, np.ndarray]],
    speed_error: float = 0.0,
    speed_wobble_mps: float = 0.0,
    start_offset_m: float = 0.0,
    noise: float = 0.05,
    oil_degc: float | None = OIL_REF_DEGC,
    duration_s: float = DURATION_S,
    flags: tuple[QualityFlag, ...] = (),
    seed: int = 0,
    campaign: str = "synthetic",
    extra: dict[str, object] | None = None,
) -> Run:
    """One run over ``road`` (see the module docstring)."""
    rng = np.random.default_rng(seed)
    t = np.arange(round(duration_s * FS_HZ)) / FS_HZ
    v = TARGET_MPS * (1.0 + speed_error) + speed_wobble_mps * np.sin(2 * np.pi * 0.07 * t)
    travelled = integrate.cumulative_trapezoid(v, t, initial=0.0)
    pos = start_offset_m + travelled
    cols: dict[str, np.ndarray] = {"t": t, "speed": v, "distance": travelled}
    for ch, (x, y) in road.items():
        clean = GAINS.get(controller, 1.0) * np.interp(pos, x, y)
        cols[ch] = clean + noise * SCALES[ch] * rng.standard_normal(t.size)
    meta = RunMeta(
        run_id=f"{campaign}/{controller}/{index:02d}",
        campaign=campaign,
        controller=controller,
        run_index=index,
        target_speed_mps=TARGET_MPS,
        start_time_ns=1_700_000_000_000_000_000 + index * 120_000_000_000,
        oil_temperature_start_degc=oil_degc,
        extra=extra or {},
    )
    return Run(meta, pd.DataFrame(cols), quality=list(flags))


def synthetic_runs(seed: int = 7, n_per_controller: int = 5) -> list[Run]:
    """The test campaign: per controller ``n_per_controller`` runs, the planted best at
    index 2, and the planted bad runs (passive/03 dropout error, bp-ts/04 wrong speed,
    afsa-bp-ts/04 truncated to 20 s, passive/00 on another road with a perfect environment).
    """
    road = road_responses(seed)
    other_road = road_responses(seed + 1000)
    runs = []
    for c_i, ctrl in enumerate(GAINS):
        for i in range(n_per_controller):
            s = seed * 1000 + c_i * 100 + i
            rng = np.random.default_rng(s)
            kw: dict[str, object] = {
                "speed_error": float(rng.uniform(0.02, 0.06) * rng.choice([-1, 1])),
                "speed_wobble_mps": float(rng.uniform(0.05, 0.15)),
                "start_offset_m": float(rng.uniform(-2.0, 2.0)),
                "noise": float(rng.uniform(0.3, 0.5)),
                "oil_degc": OIL_REF_DEGC + float(rng.uniform(1.0, 6.0)),
            }
            if i == BEST_INDEX or (ctrl == "passive" and i == 0):
                kw.update(speed_error=0.0, speed_wobble_mps=0.0, noise=0.05, oil_degc=OIL_REF_DEGC)
            flags: tuple[QualityFlag, ...] = ()
            if ctrl == "passive" and i == 3:
                flags = (QualityFlag("dropout", "/imu", "0.6 s without IMU messages", "error"),)
            if ctrl == "bp-ts" and i == 4:
                kw["speed_error"] = -0.2
            if ctrl == "afsa-bp-ts" and i == 4:
                kw["duration_s"] = 20.0
            r = road if not (ctrl == "passive" and i == 0) else other_road
            runs.append(make_run(ctrl, i, road=r, flags=flags, seed=s, **kw))  # type: ignore[arg-type]
    return runs
