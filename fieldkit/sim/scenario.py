"""The simulation studies as the CLI and reports use them: one call from names to results.

This module turns the names a user types (road, controller, preset, actuator) into the
library objects, runs the engine, and writes results atomically. The physics lives in
:mod:`fieldkit.plant`, the controllers in :mod:`fieldkit.control`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pandas as pd

from fieldkit.core.atomic import NEW_FILE_MODE, atomic_path
from fieldkit.core.errors import ParameterError

if TYPE_CHECKING:
    import pyarrow as pa

    from fieldkit.control.base import Controller
    from fieldkit.plant.params import PlantParams
    from fieldkit.sim.result import SimulationResult

DEFAULT_CONVENTION: dict[str, str] = {"paper": "paper"}
"""Road PSD convention per plant preset when none is asked for. The ``paper`` preset was
calibrated on the doubled-PSD road the paper's numbers need (README, "Readings of the
paper", Eq. 8); every other preset uses the correct ISO 8608 PSD."""


def road_convention(preset: str, convention: str | None) -> str:
    """The road convention to use: the one asked for, else the preset's default."""
    if convention is not None:
        return convention
    return DEFAULT_CONVENTION.get(preset, "iso")


PARQUET_WRITE_OPTIONS: dict[str, Any] = {
    "compression": "lz4",
    "use_dictionary": False,
    "write_statistics": ["t"],
}
"""How Arrow tables of simulated histories are written: plain float64 pages (exact values)
with LZ4, which passes incompressible noise through at memory speed and shrinks the
constant columns (a passive run's actuator channels); no dictionary trials; min/max
statistics for the time column only (what readers filter on). DataFrames keep pandas'
defaults, so files written from them (the campaigns' truth) keep their bytes."""


def write_parquet_atomic(table: pd.DataFrame | pa.Table, path: Path) -> None:
    """Write ``table`` to ``path`` as Parquet through a temporary file and a rename.

    A reader never sees a half-written file, and an existing file is replaced only once the
    new one is complete. A target that exists and is not a regular file (``/dev/null``, a
    FIFO) is written in place: renaming over a device would replace it. An Arrow table is
    written with :data:`PARQUET_WRITE_OPTIONS`, a DataFrame with pandas' defaults and
    without its index.
    """
    path = Path(path)
    if path.exists() and not path.is_file():
        _write_parquet(table, path)
        return
    with atomic_path(path, durable=False, mode=NEW_FILE_MODE) as tmp:
        _write_parquet(table, tmp)


def _write_parquet(table: pd.DataFrame | pa.Table, path: Path) -> None:
    # Through an open file, never a path: on a failed write pyarrow deletes a path it is
    # given, which for a device (a full /dev/full) removes the device node.
    import pyarrow.parquet as pq

    with path.open("wb") as fh:
        if isinstance(table, pd.DataFrame):
            table.to_parquet(fh, index=False)
        else:
            pq.write_table(table, fh, **PARQUET_WRITE_OPTIONS)


def resolve_controller(name: str, plant: PlantParams, actuator: str) -> Controller:
    """The controller called ``name`` (or stored in a ``.json`` model file) for this plant."""
    from fieldkit.control.registry import get_controller

    return get_controller(name, plant=plant, actuator=actuator)


@dataclass(frozen=True)
class SimulationOutcome:
    """A simulation with the names it was asked for."""

    result: SimulationResult
    road: str
    speed_mps: float
    controller: str
    preset: str
    actuator: str
    convention: str
    seed: int

    def window(self) -> tuple[float | None, float | None]:
        """The window the paper's metrics use: the first 10 s for obstacles (Table 3),
        the whole run otherwise (Table 4)."""
        if self.road.startswith("obstacle"):
            return 0.0, 10.0
        return None, None

    def report_text(self) -> str:
        """RMS and ptp of body, pitch and roll acceleration, with the run's description."""
        t0, t1 = self.window()
        table = self.result.summary(t0, t1)
        span = "first 10 s" if t1 is not None else "whole run"
        head = (
            f"road={self.road} speed={self.speed_mps * 3.6:g} km/h controller={self.controller} "
            f"preset={self.preset} actuator={self.actuator} convention={self.convention} "
            f"seed={self.seed} duration={self.result.t_s[-1]:g} s (metrics over {span})"
        )
        lines = [head, f"{'signal':<10} {'RMS':>10} {'ptp':>10}  unit"]
        for name, row in table.iterrows():
            lines.append(f"{name!s:<10} {row['rms']:>10.4f} {row['ptp']:>10.4f}  {row['unit']}")
        return "\n".join(lines)

    def write_parquet(self, path: Path) -> None:
        """Write the time histories (the columns of ``SimulationResult.to_pandas``, straight
        from the result's arrays) to ``path``."""
        write_parquet_atomic(self.result.to_arrow(), path)


def default_speed_duration(road: str) -> tuple[float, float]:
    """Speed [m/s] and duration [s] of the paper's study for ``road`` when none is given.

    Class roads: Table 4's 20 km/h for 50 s. Obstacles: the preset's nominal speed (the
    speed at which that reading reproduces Table 3, 10 m/s for ``obstacle``, the printed
    1 m/s for ``obstacle-literal``) for the paper's 20 s.
    """
    from fieldkit.plant.road.obstacle import DEFAULT_OBSTACLE, OBSTACLE_PRESETS

    name = road.strip().lower()
    if name == "obstacle":
        return OBSTACLE_PRESETS[DEFAULT_OBSTACLE].nominal_speed_mps, 20.0
    if name == "obstacle-literal":
        return OBSTACLE_PRESETS["literal"].nominal_speed_mps, 20.0
    return 20.0 / 3.6, 50.0


def run_simulation(
    *,
    road: str,
    speed_mps: float | None = None,
    duration_s: float | None = None,
    controller: str = "passive",
    seed: int = 0,
    preset: str = "paper",
    actuator: str = "valve",
    convention: str | None = None,
    fs_hz: float = 1000.0,
) -> SimulationOutcome:
    """Simulate the named plant over the named road with the named controller.

    Parameters
    ----------
    road
        A name of :data:`fieldkit.plant.road.profile.ROAD_NAMES`.
    speed_mps
        Constant ground speed [m/s]; None: the paper's (:func:`default_speed_duration`).
    duration_s
        Simulated time [s]; None: the paper's.
    controller
        A controller name of :mod:`fieldkit.control.registry` or a path to a trained
        ``MODEL.json``.
    seed
        Road seed.
    preset
        Plant preset (:data:`fieldkit.plant.params.PRESETS`).
    actuator
        ``"valve"`` or ``"ideal"``.
    convention
        Road PSD convention ``"iso"`` or ``"paper"``; None takes the preset's default.
    fs_hz
        Integration rate [Hz].
    """
    from fieldkit.plant.params import get_preset
    from fieldkit.plant.road.profile import make_wheel_inputs
    from fieldkit.sim.engine import simulate

    plant = get_preset(preset)
    conv = road_convention(preset, convention)
    default_v, default_t = default_speed_duration(road)
    speed_mps = default_v if speed_mps is None else speed_mps
    duration_s = default_t if duration_s is None else duration_s
    inputs = make_wheel_inputs(
        road,
        speed_mps,
        duration_s,
        fs_hz=fs_hz,
        seed=seed,
        convention=conv,
        wheelbase_m=plant.sprayer.wheelbase_m,
        track_m=plant.sprayer.track_m,
    )
    ctrl = None if controller == "passive" else resolve_controller(controller, plant, actuator)
    result = simulate(plant, inputs, ctrl, actuator=actuator, fs_hz=fs_hz, seed=seed)
    return SimulationOutcome(
        result=result,
        road=road,
        speed_mps=speed_mps,
        controller=controller,
        preset=preset,
        actuator=actuator,
        convention=conv,
        seed=seed,
    )


def road_profile(
    *,
    road_class: str,
    speed_mps: float,
    duration_s: float,
    seed: int = 0,
    convention: str | None = None,
    preset: str = "paper",
    fs_hz: float = 1000.0,
    fade_in_s: float | None = None,
) -> pd.DataFrame:
    """The four wheel input profiles of an ISO 8608 class road (``t``, ``q_fl`` .. [m]);
    ``fade_in_s`` [s] the fade-in of the roughness (None: the simulations' default,
    :data:`fieldkit.plant.road.profile.FADE_IN_S`; 0: the stationary road from the first sample).

    ``convention`` None takes the preset's (:func:`road_convention`), the road
    :func:`run_simulation` drives for the same preset.
    """
    from fieldkit.plant.params import get_preset
    from fieldkit.plant.road.profile import FADE_IN_S, make_wheel_inputs

    letter = road_class.strip().upper()
    if len(letter) != 1 or letter not in "ABCDEFGH":
        raise ParameterError(
            f"road class {road_class!r} is not an ISO 8608 class; use one letter A..H"
        )
    plant = get_preset(preset)
    inputs = make_wheel_inputs(
        f"class-{letter.lower()}",
        speed_mps,
        duration_s,
        fs_hz=fs_hz,
        seed=seed,
        convention=road_convention(preset, convention),
        wheelbase_m=plant.sprayer.wheelbase_m,
        track_m=plant.sprayer.track_m,
        fade_in_s=FADE_IN_S if fade_in_s is None else fade_in_s,
    )
    return inputs.to_pandas()
