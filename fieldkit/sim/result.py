"""The result of one simulation run: time histories, metrics and a figure."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd
from numba import njit

from fieldkit.core.errors import AnalysisError
from fieldkit.core.signals import BODY_SIGNALS, CORNERS, D_ALPHA1, D_ALPHA2, D_BETA, D_MODE

if TYPE_CHECKING:
    import pyarrow as pa
    from matplotlib.figure import Figure

UNITS: dict[str, str] = {
    "t": "s",
    "body_acc": "m/s^2",
    "pitch_acc": "rad/s^2",
    "roll_acc": "rad/s^2",
    "z_b": "m",
    "pitch": "rad",
    "roll": "rad",
    "z_b_rate": "m/s",
    "pitch_rate": "rad/s",
    "roll_rate": "rad/s",
    "defl": "m",
    "defl_rate": "m/s",
    "strut_force": "N",
    "tyre_force": "N",
    "act_force": "N",
    "act_cmd": "N",
    "act_power": "W",
    "valve_cmd": "V",
    "flow": "m^3/s",
    "act_disp": "m",
    "pressure": "Pa",
    "hyd_power": "W",
    "q": "m",
    "qdot": "m/s",
    "zu": "m",
    "zu_rate": "m/s",
    "zu_acc": "m/s^2",
    "alpha1": "-",
    "alpha2": "-",
    "beta": "-",
    "mode": "-",
}
"""Unit of every column of :meth:`SimulationResult.to_pandas` (corner columns by prefix)."""
_CORNER_PREFIXES: tuple[str, ...] = (
    "defl", "defl_rate", "strut_force", "tyre_force", "act_force", "act_cmd", "act_power",
    "valve_cmd", "flow", "act_disp", "pressure", "hyd_power", "q", "qdot", "zu", "zu_rate",
    "zu_acc",
)  # fmt: skip
"""Per-corner column prefixes in table order (columns ``{prefix}_{corner}``)."""
_BODY_COLUMNS: tuple[str, ...] = (
    "t",
    *BODY_SIGNALS,
    "z_b",
    "z_b_rate",
    "pitch",
    "pitch_rate",
    "roll",
    "roll_rate",
)
_DIAG_COLUMNS: tuple[str, ...] = ("alpha1", "alpha2", "beta", "mode")


def column_names() -> list[str]:
    """Column names of :meth:`SimulationResult.to_pandas`, in order."""
    corner = [f"{p}_{c}" for p in _CORNER_PREFIXES for c in CORNERS]
    return [*_BODY_COLUMNS, *corner, *_DIAG_COLUMNS]


def _column_row(prefix: str, corner: int) -> int:
    """Row of the column ``{prefix}_{CORNERS[corner]}`` in :func:`_fill_columns`' block."""
    return len(_BODY_COLUMNS) + 4 * _CORNER_PREFIXES.index(prefix) + corner


_BLOCK_ROWS = 1024
"""Samples per block of :func:`_fill_columns`: the inputs of one block stay in cache."""


@njit(cache=True, error_model="numpy")
def _fill_columns(
    t: np.ndarray,
    x: np.ndarray,
    acc: np.ndarray,
    sdyn: np.ndarray,
    tdyn: np.ndarray,
    f_act: np.ndarray,
    f_cmd: np.ndarray,
    opening: np.ndarray,
    flow: np.ndarray,
    disp: np.ndarray,
    q: np.ndarray,
    qdot: np.ndarray,
    diag: np.ndarray,
    static_strut: np.ndarray,
    static_tyre: np.ndarray,
    lev: np.ndarray,
    max_voltage: float,
    area: float,
    out: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """Write the columns of :func:`column_names` (except the pump power) into ``out``
    (columns, n), block by block; each value is the properties' expression, evaluated in
    the same order (no fused multiply-add: compiled without fastmath)."""
    n = t.shape[0]
    nb = 10  # len(_BODY_COLUMNS)
    for k0 in range(0, n, _BLOCK_ROWS):
        k1 = min(n, k0 + _BLOCK_ROWS)
        for k in range(k0, k1):
            out[0, k] = t[k]
            out[1, k] = acc[k, 0]
            out[2, k] = acc[k, 1]
            out[3, k] = acc[k, 2]
            out[4, k] = x[k, 0]
            out[5, k] = x[k, 7]
            out[6, k] = x[k, 1]
            out[7, k] = x[k, 8]
            out[8, k] = x[k, 2]
            out[9, k] = x[k, 9]
        for i in range(4):
            l0 = lev[i, 0]
            l1 = lev[i, 1]
            for k in range(k0, k1):
                rate = x[k, 7] + x[k, 8] * l0 + x[k, 9] * l1 - x[k, 10 + i]
                out[nb + 0 + i, k] = x[k, 0] + x[k, 1] * l0 + x[k, 2] * l1 - x[k, 3 + i]
                out[nb + 4 + i, k] = rate
                out[nb + 8 + i, k] = sdyn[k, i] + static_strut[i]
                out[nb + 12 + i, k] = tdyn[k, i] + static_tyre[i]
                out[nb + 16 + i, k] = f_act[k, i]
                out[nb + 20 + i, k] = f_cmd[k, i]
                out[nb + 24 + i, k] = f_act[k, i] * rate
                out[nb + 28 + i, k] = opening[k, i] * max_voltage
                out[nb + 32 + i, k] = flow[k, i]
                out[nb + 36 + i, k] = disp[k, i]
                out[nb + 40 + i, k] = (static_strut[i] + sdyn[k, i] + f_act[k, i]) / area
                out[nb + 48 + i, k] = q[k, i]
                out[nb + 52 + i, k] = qdot[k, i]
                out[nb + 56 + i, k] = x[k, 3 + i]
                out[nb + 60 + i, k] = x[k, 10 + i]
                out[nb + 64 + i, k] = acc[k, 3 + i]
        for j in range(4):
            for k in range(k0, k1):
                out[nb + 68 + j, k] = diag[k, j]


def _corner_motion(
    heave: np.ndarray,
    pitch: np.ndarray,
    roll: np.ndarray,
    wheel: np.ndarray,
    pitch_lever_m: Any,
    roll_lever_m: Any,
) -> np.ndarray:
    """Body point above a corner minus its wheel (Eq. 5): deflection [m] from positions,
    its rate [m/s] from velocities; one formula for the (n, 4) properties and the per-corner
    columns, so both give the same bits."""
    return np.asarray(heave + pitch * pitch_lever_m + roll * roll_lever_m - wheel)


@dataclass(frozen=True)
class SimulationResult:
    """One simulated run on the engine's clock.

    Array attributes are per sample ``k`` at ``t_s[k]``; corner arrays are (n, 4) FL..RR.
    Forces are split into the static part (constant) and the dynamic part the engine
    integrates; ``to_pandas`` reports totals for the strut and tyre forces.
    """

    t_s: np.ndarray
    """(n,) time [s] from 0."""
    x: np.ndarray
    """(n, 14) state, order of :data:`fieldkit.plant.linear.STATE_NAMES`."""
    acc: np.ndarray
    """(n, 7) accelerations: body [m/s^2], pitch, roll [rad/s^2], four wheels [m/s^2]."""
    strut_force_dyn_n: np.ndarray
    """(n, 4) dynamic passive strut force on the body [N] (Eq. 1 minus its static value)."""
    tyre_force_dyn_n: np.ndarray
    """(n, 4) dynamic tyre force on the wheel [N]; ``>= -static`` (lift-off)."""
    act_force_n: np.ndarray
    """(n, 4) delivered active force on the body [N]."""
    act_cmd_n: np.ndarray
    """(n, 4) commanded active force [N] (held between control ticks)."""
    valve_opening: np.ndarray
    """(n, 4) spool opening in [-1, 1]; positive = lift valve, negative = drop valve."""
    flow_m3ps: np.ndarray
    """(n, 4) oil flow through the valve [m^3/s], positive into the strut (lift). For the
    ideal actuator: the flow ``A1*defl_rate`` a rodless-side cylinder would need."""
    active_disp_m: np.ndarray
    """(n, 4) active displacement ``x_p`` [m]: oil volume charged into the strut over A1
    (Eq. 6); zero for the ideal actuator."""
    diagnostics: np.ndarray
    """(n, N_D) controller diagnostics (``D_*`` of :mod:`fieldkit.core.signals`)."""
    q_m: np.ndarray
    """(n, 4) road height under each wheel [m]."""
    qdot_mps: np.ndarray
    """(n, 4) its rate [m/s]."""
    static_strut_load_n: np.ndarray
    """(4,) static strut forces [N]."""
    static_tyre_load_n: np.ndarray
    """(4,) static tyre forces [N]."""
    supply_pressure_pa: float
    """Valve supply pressure Ps [Pa] (for the hydraulic power)."""
    max_voltage_v: float
    """Full valve command [V]."""
    piston_area_m2: float
    """A1, rodless chamber area [m^2] (for the chamber pressure)."""
    corner_lever_m: np.ndarray
    """(4, 2) pitch and roll levers of each corner [m] (Eq. 5)."""
    metadata: dict[str, Any] = field(default_factory=dict)
    """plant preset, actuator, controller description, road, seed, fs_hz."""
    valve_command: np.ndarray | None = None
    """(n, 4) spool command in [-1, 1] the valve driver issued (held between control
    ticks): what the vehicle computer sends and its logger records, before the valve's
    latency and the spool's lag; None when not simulated (then the opening stands in)."""
    friction_force_n: np.ndarray | None = None
    """(n, 4) seal friction on the body [N], positive up (:mod:`fieldkit.plant.field`);
    None when not simulated. Not part of the chamber pressure."""

    # --- derived histories -----------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.t_s.shape[0])

    @property
    def deflection_m(self) -> np.ndarray:
        """(n, 4) strut deflection ``z_s - z_u`` [m], positive in extension."""
        lev = self.corner_lever_m
        x = self.x
        return _corner_motion(x[:, [0]], x[:, [1]], x[:, [2]], x[:, 3:7], lev[:, 0], lev[:, 1])

    @property
    def deflection_rate_mps(self) -> np.ndarray:
        """(n, 4) strut extension velocity [m/s]."""
        lev = self.corner_lever_m
        x = self.x
        return _corner_motion(x[:, [7]], x[:, [8]], x[:, [9]], x[:, 10:14], lev[:, 0], lev[:, 1])

    @property
    def valve_voltage_v(self) -> np.ndarray:
        """(n, 4) valve command [V]: magnitude on the lift valve (>0) or drop valve (<0)."""
        return np.asarray(self.valve_opening * self.max_voltage_v)

    @property
    def command_voltage_v(self) -> np.ndarray:
        """(n, 4) valve command [V] as issued (``valve_command`` times the full command;
        the spool opening's voltage where the command was not kept)."""
        if self.valve_command is None:
            return self.valve_voltage_v
        return np.asarray(self.valve_command * self.max_voltage_v)

    @property
    def chamber_pressure_pa(self) -> np.ndarray:
        """(n, 4) rodless-chamber pressure [Pa] the pressure sensor sees: total strut force
        (static + dynamic passive + active) over A1."""
        total = self.static_strut_load_n + self.strut_force_dyn_n + self.act_force_n
        return np.asarray(total / self.piston_area_m2)

    @property
    def hydraulic_power_w(self) -> np.ndarray:
        """(n, 4) pump power into the lift valve ``Ps*Q`` for ``Q > 0`` [W]."""
        return np.asarray(self.supply_pressure_pa * np.maximum(self.flow_m3ps, 0.0))

    @property
    def actuator_power_w(self) -> np.ndarray:
        """(n, 4) mechanical power the actuator delivers to the strut motion ``f*v`` [W]."""
        return np.asarray(self.act_force_n * self.deflection_rate_mps)

    # --- tables ----------------------------------------------------------------------
    def columns(self) -> dict[str, np.ndarray]:
        """All histories as contiguous 1-D arrays by column name, in table order (units in
        :data:`UNITS`).

        One compiled pass (:func:`_fill_columns`) writes every column into one (columns, n)
        block, with the same operations in the same order as the (n, 4) properties, so the
        values are bit for bit those of the properties; no pandas block is built.
        """
        names = column_names()
        out = np.empty((len(names), self.n))
        diag = self.diagnostics[:, [D_ALPHA1, D_ALPHA2, D_BETA, D_MODE]]
        arrays = (
            self.t_s, self.x, self.acc, self.strut_force_dyn_n, self.tyre_force_dyn_n,
            self.act_force_n, self.act_cmd_n, self.valve_opening, self.flow_m3ps,
            self.active_disp_m, self.q_m, self.qdot_mps, diag, self.static_strut_load_n,
            self.static_tyre_load_n, self.corner_lever_m,
        )  # fmt: skip
        args: list[Any] = [np.ascontiguousarray(a, dtype=np.float64) for a in arrays]
        args += [float(self.max_voltage_v), float(self.piston_area_m2), out]
        fill: Any = _fill_columns
        fill(*args)
        # the pump power through numpy's own maximum: its sign-of-zero and NaN rules
        hyd, flow = _column_row("hyd_power", 0), _column_row("flow", 0)
        for i in range(len(CORNERS)):
            np.multiply(self.supply_pressure_pa, np.maximum(out[flow + i], 0.0), out=out[hyd + i])
        return dict(zip(names, out, strict=True))

    def table_attrs(self) -> dict[str, Any]:
        """The table's attributes: ``units`` (:data:`UNITS`) and the metadata as text."""
        attrs: dict[str, Any] = {"units": dict(UNITS)}
        attrs.update({k: str(v) for k, v in self.metadata.items()})
        return attrs

    def to_pandas(self) -> pd.DataFrame:
        """All histories as one table (column units in :data:`UNITS`, also in
        ``frame.attrs["units"]``)."""
        frame = pd.DataFrame(self.columns())
        frame.attrs.update(self.table_attrs())
        return frame

    def to_arrow(self) -> pa.Table:
        """All histories as an Arrow table without a pandas round trip: the columns of
        :meth:`columns` (zero-copy, non-nullable) and the table attributes as the schema's
        ``PANDAS_ATTRS`` metadata, which ``pandas.read_parquet`` restores as ``attrs``."""
        import json

        import pyarrow as pa

        cols = self.columns()
        schema = pa.schema(
            [pa.field(k, pa.from_numpy_dtype(v.dtype), nullable=False) for k, v in cols.items()],
            metadata={"PANDAS_ATTRS": json.dumps(self.table_attrs())},
        )
        return pa.Table.from_arrays([pa.array(v) for v in cols.values()], schema=schema)

    def _window(self, col: str, t0_s: float | None, t1_s: float | None) -> np.ndarray:
        frame_cols = self._column(col)
        mask = np.ones(self.n, dtype=bool)
        if t0_s is not None:
            mask &= self.t_s >= t0_s
        if t1_s is not None:
            mask &= self.t_s <= t1_s
        if not mask.any():
            raise AnalysisError(
                f"simulation result: no samples of {col!r} in [{t0_s}, {t1_s}] s "
                f"(run covers 0..{self.t_s[-1]:g} s)"
            )
        return frame_cols[mask]

    def _column(self, col: str) -> np.ndarray:
        idx = {"body_acc": 0, "pitch_acc": 1, "roll_acc": 2}
        if col in idx:
            return np.asarray(self.acc[:, idx[col]])
        cols = self.columns()
        if col not in cols:
            raise AnalysisError(
                f"simulation result has no column {col!r}; columns are: {', '.join(cols)}"
            )
        return cols[col]

    def rms(self, col: str, t0_s: float | None = None, t1_s: float | None = None) -> float:
        """Root mean square of column ``col`` over ``[t0_s, t1_s]`` [column unit]."""
        v = self._window(col, t0_s, t1_s)
        return float(np.sqrt(np.mean(v * v)))

    def ptp(self, col: str, t0_s: float | None = None, t1_s: float | None = None) -> float:
        """Peak-to-peak (max - min) of column ``col`` over ``[t0_s, t1_s]``."""
        v = self._window(col, t0_s, t1_s)
        return float(np.max(v) - np.min(v))

    def summary(self, t0_s: float | None = None, t1_s: float | None = None) -> pd.DataFrame:
        """RMS and ptp of body, pitch and roll acceleration (rows), with units."""
        rows = [
            {
                "signal": s,
                "rms": self.rms(s, t0_s, t1_s),
                "ptp": self.ptp(s, t0_s, t1_s),
                "unit": UNITS[s],
            }
            for s in BODY_SIGNALS
        ]
        return pd.DataFrame(rows).set_index("signal")

    def control_effort(self) -> pd.DataFrame:
        """Per corner: RMS valve voltage [V], max |voltage| [V], RMS and max |flow|
        [m^3/s], mean hydraulic (pump) power [W], RMS active force [N], mean mechanical
        actuator power [W]."""
        v, q = self.valve_voltage_v, self.flow_m3ps
        rows = []
        for i, c in enumerate(CORNERS):
            rows.append(
                {
                    "corner": c,
                    "rms_voltage_v": float(np.sqrt(np.mean(v[:, i] ** 2))),
                    "max_voltage_v": float(np.max(np.abs(v[:, i]))),
                    "rms_flow_m3ps": float(np.sqrt(np.mean(q[:, i] ** 2))),
                    "max_flow_m3ps": float(np.max(np.abs(q[:, i]))),
                    "mean_hydraulic_power_w": float(np.mean(self.hydraulic_power_w[:, i])),
                    "rms_force_n": float(np.sqrt(np.mean(self.act_force_n[:, i] ** 2))),
                    "mean_actuator_power_w": float(np.mean(self.actuator_power_w[:, i])),
                }
            )
        return pd.DataFrame(rows).set_index("corner")

    def __str__(self) -> str:
        meta = self.metadata
        head = (
            f"SimulationResult: plant={meta.get('plant')} actuator={meta.get('actuator')} "
            f"controller={(meta.get('controller') or {}).get('name')} road={meta.get('road')} "
            f"seed={meta.get('seed')} ({self.t_s[-1]:g} s at {meta.get('fs_hz')} Hz)"
        )
        return head + "\n" + self.summary().to_string(float_format=lambda v: f"{v:.4g}")

    def plot(self, t0_s: float | None = None, t1_s: float | None = None) -> Figure:
        """Figure of body, pitch and roll acceleration against time (matplotlib)."""
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(3, 1, sharex=True, figsize=(8.0, 6.0))
        for ax, name in zip(axes, BODY_SIGNALS, strict=True):
            mask = np.ones(self.n, dtype=bool)
            if t0_s is not None:
                mask &= self.t_s >= t0_s
            if t1_s is not None:
                mask &= self.t_s <= t1_s
            ax.plot(self.t_s[mask], self._column(name)[mask], lw=0.7)
            ax.set_ylabel(f"{name} [{UNITS[name]}]")
            ax.grid(True, alpha=0.3)
        axes[-1].set_xlabel("t [s]")
        ctrl = (self.metadata.get("controller") or {}).get("name")
        axes[0].set_title(
            f"{self.metadata.get('road')} | {ctrl} | {self.metadata.get('actuator')} actuator"
        )
        fig.tight_layout()
        return fig
