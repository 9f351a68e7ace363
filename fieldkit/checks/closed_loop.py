"""Closed-loop controller replay over the road reconstructed under a recorded run.

:func:`closed_loop_replay` drives the plant (:func:`fieldkit.sim.engine.simulate`) over a
:class:`~fieldkit.checks.road_reconstruction.RoadReconstruction` once per controller and
reports the predicted RMS of body [m/s^2], pitch and roll [rad/s^2] acceleration and the
improvement rate over the baseline, beside the measured ones where recorded runs are given
(:class:`ClosedLoopReplay`). Every table states the actuator model it was simulated with:
the actuator is a physical choice, never relaxed to reach a number. The metric window and
why predicted and measured RMS differ: ``docs/checks.md``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from fieldkit.analysis.metrics import improvement_rate
from fieldkit.checks.road_reconstruction import RoadReconstruction
from fieldkit.control.base import Controller
from fieldkit.core.errors import AnalysisError, ParameterError
from fieldkit.core.paper import PAPER_CONTROLLERS
from fieldkit.core.run import Run
from fieldkit.core.signals import BODY_SIGNALS
from fieldkit.plant.params import PlantParams
from fieldkit.sim.result import SimulationResult

if TYPE_CHECKING:
    from matplotlib.figure import Figure


@dataclass(frozen=True)
class ClosedLoopReplay:
    """Predicted (and measured) ride metrics of each controller on one reconstructed road.

    Attributes
    ----------
    table
        One row per controller: ``pred_rms_<signal>`` [m/s^2 or rad/s^2],
        ``pred_improvement_<signal>_pct`` [%] over the first (passive) row, and where a
        measured run was given ``meas_rms_<signal>`` and ``meas_improvement_<signal>_pct``.
    actuator
        The actuator model simulated (``"valve"`` or ``"ideal"``).
    road
        Description of the road (run, method, valid band).
    window_s
        (start, end) of the metric window on the run's time base [s].
    results
        The simulations by controller name.
    """

    table: pd.DataFrame
    actuator: str
    road: str
    window_s: tuple[float, float]
    results: dict[str, SimulationResult] = field(default_factory=dict)

    def to_pandas(self) -> pd.DataFrame:
        """The table, with actuator, road and window in ``attrs``."""
        out = self.table.copy()
        out.attrs.update({"actuator": self.actuator, "road": self.road,
                          "window_s": self.window_s})  # fmt: skip
        return out

    def __str__(self) -> str:
        head = (
            f"closed-loop replay on {self.road}; actuator model: {self.actuator}; metrics over "
            f"{self.window_s[0]:g}..{self.window_s[1]:g} s"
        )
        cols = (
            f"{'controller':<14}{'pred body':>10}{'pitch':>8}{'roll':>8}   "
            f"{'pred impr. b/p/r [%]':>22}   {'measured impr. b/p/r [%]':>26}"
        )
        lines = [head, cols]
        for name, row in self.table.iterrows():
            pred = " / ".join(f"{row[f'pred_improvement_{s}_pct']:.1f}" for s in BODY_SIGNALS)
            meas = (
                " / ".join(f"{row[f'meas_improvement_{s}_pct']:.1f}" for s in BODY_SIGNALS)
                if "meas_improvement_body_acc_pct" in row.index
                and np.isfinite(row["meas_improvement_body_acc_pct"])
                else "-"
            )
            lines.append(
                f"{name!s:<14}{row['pred_rms_body_acc']:>10.3f}{row['pred_rms_pitch_acc']:>8.3f}"
                f"{row['pred_rms_roll_acc']:>8.3f}   {pred:>22}   {meas:>26}"
            )
        return "\n".join(lines)

    def plot(self) -> Figure:
        """Predicted (and measured) improvement over passive per signal [%], bars."""
        import matplotlib.pyplot as plt

        rows = self.table.iloc[1:]
        fig, axes = plt.subplots(1, 3, figsize=(9.0, 3.2), sharey=True)
        x = np.arange(len(rows))
        for ax, sname in zip(axes, BODY_SIGNALS, strict=True):
            ax.bar(x - 0.2, rows[f"pred_improvement_{sname}_pct"], 0.4, label="predicted")
            mcol = f"meas_improvement_{sname}_pct"
            if mcol in rows.columns:
                ax.bar(x + 0.2, rows[mcol], 0.4, label="measured")
            ax.set_xticks(x, [str(i) for i in rows.index], rotation=20, fontsize=8)
            ax.set_title(sname, fontsize=9)
            ax.axhline(0.0, color="k", lw=0.6)
            ax.grid(True, axis="y", alpha=0.3)
        axes[0].set_ylabel("RMS improvement over passive [%]")
        axes[0].legend(fontsize="small")
        fig.suptitle(f"closed-loop replay, actuator: {self.actuator}", fontsize=9)
        fig.tight_layout()
        return fig


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.asarray(x, dtype=np.float64) ** 2)))


def _measured(run: Run, t0: float, t1: float) -> dict[str, float]:
    t = run.data["t"].to_numpy(dtype=np.float64)
    sel = (t >= t0) & (t <= t1)
    if sel.sum() < 2:
        raise AnalysisError(
            f"run {run.meta.run_id!r}: no samples in the metric window {t0:g}..{t1:g} s"
        )
    out = {}
    for sname in BODY_SIGNALS:
        x = run.channel(sname).to_numpy(dtype=np.float64)[sel]
        if not np.all(np.isfinite(x)):
            raise AnalysisError(
                f"run {run.meta.run_id!r} channel {sname!r}: NaN in the metric window; "
                "drop the run or bridge its gap first"
            )
        out[sname] = _rms(x)
    return out


def closed_loop_replay(
    road: RoadReconstruction,
    plant: PlantParams,
    controllers: Sequence[str | Controller] = PAPER_CONTROLLERS,
    *,
    actuator: str = "valve",
    measured: Mapping[str, Run] | None = None,
    ramp_s: float = 2.0,
    settle_s: float = 1.0,
    fs_hz: float = 1000.0,
) -> ClosedLoopReplay:
    """Replay each controller over a reconstructed road through the plant.

    Parameters
    ----------
    road
        The road under a run (:func:`~fieldkit.checks.road_reconstruction.reconstruct_road`
        or :func:`~fieldkit.checks.road_reconstruction.road_from_section`).
    plant
        Plant parameters.
    controllers
        Names (registry, ``MODEL.json``) or controllers; the first is the baseline of the
        improvement rates (``"passive"`` by default).
    actuator
        Actuator model simulated (``"valve"`` or ``"ideal"``); named controllers load their
        tuning for it.
    measured
        Optional recorded runs by controller name (e.g. the best-matched run of each, on
        this section): their measured RMS and improvement go beside the prediction.
    ramp_s
        Fade-in of the road [s].
    settle_s
        Time after the ramp before the metric window opens [s].
    fs_hz
        Simulation rate [Hz].

    Raises
    ------
    ParameterError
        No controllers, bad times.
    AnalysisError
        The window is empty, or a measured run lacks a ride channel.
    """
    if not controllers:
        raise ParameterError("closed_loop_replay: give at least one controller")
    if not (ramp_s >= 0.0 and settle_s >= 0.0):
        raise ParameterError("closed_loop_replay: ramp_s and settle_s must be >= 0 [s]")
    from fieldkit.control.registry import get_controller
    from fieldkit.sim.engine import simulate

    inputs = road.to_wheel_inputs(ramp_s)
    edge = float(road.meta.get("edge_s", 0.0))
    t_run0 = float(road.t_s[0])
    w0 = max(ramp_s + settle_s, edge)
    w1 = float(inputs.t_s[-1]) - edge
    if w1 - w0 < 1.0:
        raise AnalysisError(
            f"closed_loop_replay: road under {road.run_id!r} lasts {inputs.t_s[-1]:.1f} s, "
            f"too short for a metric window after {w0:g} s of ramp/edge and {edge:g} s "
            "of end effects"
        )
    rows: dict[str, dict[str, float]] = {}
    results: dict[str, SimulationResult] = {}
    for c in controllers:
        if isinstance(c, Controller):
            ctrl: Controller | None = c
            name = c.name
        else:
            name = str(c)
            ctrl = (
                None if name == "passive" else get_controller(name, actuator=actuator, plant=plant)
            )
        res = simulate(plant, inputs, ctrl, actuator=actuator, fs_hz=fs_hz)
        results[name] = res
        rows[name] = {f"pred_rms_{s}": res.rms(s, w0, w1) for s in BODY_SIGNALS}
        if measured is not None and name in measured:
            m = _measured(measured[name], t_run0 + w0, t_run0 + w1)
            rows[name].update({f"meas_rms_{s}": v for s, v in m.items()})
    table = pd.DataFrame.from_dict(rows, orient="index")
    base = table.index[0]
    for kind in ("pred", "meas"):
        for s in BODY_SIGNALS:
            col = f"{kind}_rms_{s}"
            if col not in table.columns:
                continue
            ref = table.loc[base, col]
            table[f"{kind}_improvement_{s}_pct"] = [
                improvement_rate(ref, v) if np.isfinite(ref) and np.isfinite(v) else np.nan
                for v in table[col]
            ]
    table.index.name = "controller"
    band = road.band_hz
    desc = f"road under run {road.run_id!r} ({road.method}, valid {band[0]:g}-{band[1]:g} Hz)"
    return ClosedLoopReplay(table, actuator, desc, (t_run0 + w0, t_run0 + w1), results)
