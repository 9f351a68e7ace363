"""Observer outputs: their names, the :class:`ObserverResult` object, and the helpers that
turn simulated states into sensor readings and true outputs (for Er, Eq. 9)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from fieldkit.control.tracking import (
    BODY_BAND_HZ,
    WHEEL_BAND_HZ,
    band_tracking_index,
    tracking_index,
)
from fieldkit.core import signals as sig
from fieldkit.core.errors import AnalysisError, unknown_name

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = [
    "BODY_QUANTITIES",
    "CORNER_QUANTITIES",
    "OUTPUT_NAMES",
    "ObserverResult",
    "measurements_from_states",
]

OUTPUT_NAMES: tuple[str, ...] = (
    *(f"vs_{c}" for c in sig.CORNERS),
    *(f"vu_{c}" for c in sig.CORNERS),
    *(f"defl_{c}" for c in sig.CORNERS),
    *(f"defl_rate_{c}" for c in sig.CORNERS),
    "heave_rate",
    "pitch_rate",
    "roll_rate",
)
"""Names of the observer outputs, in the order of the kernel's ``OBS_*`` slots [SI]."""

CORNER_QUANTITIES: dict[str, str] = {
    "sprung velocity": "vs",
    "unsprung velocity": "vu",
    "strut deflection": "defl",
    "strut deflection rate": "defl_rate",
}
"""Estimated quantities with one series per corner: name -> output prefix."""
BODY_QUANTITIES: dict[str, str] = {
    "heave rate": "heave_rate",
    "pitch rate": "pitch_rate",
    "roll rate": "roll_rate",
}
"""Estimated body rates: name -> output name."""


@dataclass(frozen=True)
class ObserverResult:
    """Observer estimates over a run, with the true values where they are known.

    Attributes
    ----------
    t_s
        Sample times [s], (N,).
    estimate
        (N, 19) estimates in the order of :data:`OUTPUT_NAMES` [SI].
    truth
        (N, 19) true values in the same layout, or None (field data).
    meta
        Description (tuning, filter kind, dt).
    """

    t_s: np.ndarray
    estimate: np.ndarray
    truth: np.ndarray | None = None
    meta: dict[str, Any] = field(default_factory=dict)

    def column(self, name: str) -> np.ndarray:
        """Estimated series ``name`` (one of :data:`OUTPUT_NAMES`)."""
        return self.estimate[:, self._index(name)]

    def _index(self, name: str) -> int:
        if name not in OUTPUT_NAMES:
            raise unknown_name("observer output", name, OUTPUT_NAMES)
        return OUTPUT_NAMES.index(name)

    def to_pandas(self) -> pd.DataFrame:
        """Table with ``t`` [s], every estimate, and ``<name>_true`` where known."""
        data: dict[str, np.ndarray] = {"t": self.t_s}
        for i, name in enumerate(OUTPUT_NAMES):
            data[name] = self.estimate[:, i]
            if self.truth is not None:
                data[f"{name}_true"] = self.truth[:, i]
        return pd.DataFrame(data)

    def er(self, name: str, t0_s: float = 0.0) -> float:
        """Tracking index Er (Eq. 9) [%] of output ``name`` from ``t0_s`` [s] on."""
        if self.truth is None:
            raise AnalysisError(
                f"observer output {name!r}: no true values in this result (field data); "
                "Er needs a simulated run"
            )
        i = self._index(name)
        sel = self.t_s >= t0_s
        return tracking_index(self.truth[sel, i], self.estimate[sel, i], name=name)

    def er_table(self, t0_s: float = 0.0) -> pd.DataFrame:
        """Er [%] of every output (index: output name)."""
        return pd.DataFrame(
            {"er_pct": [self.er(n, t0_s) for n in OUTPUT_NAMES]}, index=list(OUTPUT_NAMES)
        )

    def er_report(self, t0_s: float = 0.0) -> pd.DataFrame:
        """Er per estimated quantity (index: the names of :data:`CORNER_QUANTITIES` and
        :data:`BODY_QUANTITIES`), from ``t0_s`` [s] on.

        Columns [%]: ``er_pct`` (Eq. 9, the corners' mean), ``er_min_pct`` (the worst
        corner), ``er_fl`` .. ``er_rr`` (NaN for the body rates), ``body_band_er_pct`` and
        ``wheel_band_er_pct`` (band-limited Er in :data:`BODY_BAND_HZ` and
        :data:`WHEEL_BAND_HZ`, the corners' mean).
        """
        sel = self.t_s >= t0_s
        if self.truth is None:
            raise AnalysisError(
                "observer result holds no true values (field data); Er needs a simulated run"
            )
        fs = 1.0 / float(np.median(np.diff(self.t_s)))
        rows: dict[str, dict[str, float]] = {}
        series = {q: [f"{p}_{c}" for c in sig.CORNERS] for q, p in CORNER_QUANTITIES.items()}
        series.update({q: [n] for q, n in BODY_QUANTITIES.items()})
        for quantity, names in series.items():
            er, body, wheel = [], [], []
            for name in names:
                i = self._index(name)
                z, ze = self.truth[sel, i], self.estimate[sel, i]
                er.append(tracking_index(z, ze, name=name))
                body.append(band_tracking_index(z, ze, fs, BODY_BAND_HZ, name=name))
                wheel.append(
                    band_tracking_index(z, ze, fs, WHEEL_BAND_HZ, name=name)
                    if WHEEL_BAND_HZ[1] < 0.5 * fs
                    else float("nan")
                )
            row = {"er_pct": float(np.mean(er)), "er_min_pct": float(np.min(er))}
            for j, c in enumerate(sig.CORNERS):
                row[f"er_{c}"] = er[j] if len(er) == 4 else float("nan")
            row["body_band_er_pct"] = float(np.mean(body))
            row["wheel_band_er_pct"] = float(np.mean(wheel))
            rows[quantity] = row
        return pd.DataFrame.from_dict(rows, orient="index")

    def plot(self, names: tuple[str, ...] = ("vs_fl", "vu_fl")) -> Figure:
        """Estimated vs true series (Fig. 5 form)."""
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(len(names), 1, sharex=True, figsize=(8, 2.6 * len(names)))
        axes = np.atleast_1d(axes)
        for ax, name in zip(axes, names, strict=True):
            i = self._index(name)
            if self.truth is not None:
                ax.plot(self.t_s, self.truth[:, i], label="true", lw=1.0)
            ax.plot(self.t_s, self.estimate[:, i], label="Kalman estimate", lw=0.8)
            ax.set_ylabel(f"{name} [SI]")
            ax.legend(loc="upper right")
        axes[-1].set_xlabel("t [s]")
        fig.tight_layout()
        return fig


def measurements_from_states(
    x: np.ndarray, acc: np.ndarray, corner_x_m: np.ndarray, corner_y_m: np.ndarray
) -> np.ndarray:
    """Noise-free measurement vectors (N, N_Y) from simulated states and accelerations.

    Parameters
    ----------
    x
        (N, 14) plant states (order of ``fieldkit.plant.linear.STATE_NAMES``).
    acc
        (N, >=3) body [m/s^2], pitch and roll [rad/s^2] accelerations.
    corner_x_m, corner_y_m
        (4,) corner lever arms of Eq. (5) [m].
    """
    y = np.zeros((x.shape[0], sig.N_Y))
    y[:, sig.Y_BODY_ACC] = acc[:, 0]
    y[:, sig.Y_PITCH_ACC] = acc[:, 1]
    y[:, sig.Y_ROLL_ACC] = acc[:, 2]
    y[:, sig.Y_PITCH_RATE] = x[:, 8]
    y[:, sig.Y_ROLL_RATE] = x[:, 9]
    for i in range(4):
        y[:, sig.Y_CORNER_ACC + i] = (
            acc[:, 0] + corner_x_m[i] * acc[:, 1] + corner_y_m[i] * acc[:, 2]
        )
        y[:, sig.Y_DEFL + i] = (
            x[:, 0] + corner_x_m[i] * x[:, 1] + corner_y_m[i] * x[:, 2] - x[:, 3 + i]
        )
    return y
