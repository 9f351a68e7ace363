"""The wheel-input record that every road produces and the simulation engine consumes."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from fieldkit.core.errors import RoadError
from fieldkit.core.signals import CORNERS

if TYPE_CHECKING:
    from matplotlib.figure import Figure

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class WheelInputs:
    """Road heights under the four wheels on a uniform time base.

    Attributes
    ----------
    t_s
        (n,) sample times [s], uniform at ``1/fs_hz``, starting at 0.
    q_m
        (n, 4) wheel input heights FL, FR, RL, RR [m], positive up.
    qdot_mps
        (n, 4) their time derivatives [m/s]. For the Eq. (8) roads (not differentiable)
        ``qdot[k]`` is the slope of the piecewise-linear interpolant of ``q`` on
        ``[t_k, t_k+1]``; for the obstacles and road sections it is the exact derivative of
        the profile at ``t_k`` (``dq/dx * v``).
    speed_mps
        (n,) ground speed [m/s].
    road
        Description, e.g. ``"class-D iso seed=3 v=5.556m/s rho=0"``.
    fs_hz
        Sample rate [Hz].
    """

    t_s: FloatArray
    q_m: FloatArray
    qdot_mps: FloatArray
    speed_mps: FloatArray
    road: str
    fs_hz: float

    def __post_init__(self) -> None:
        n = self.t_s.shape[0]
        if self.t_s.ndim != 1 or n < 2:
            raise RoadError(f"WheelInputs {self.road!r}: t_s must be 1-D with >= 2 samples")
        for name, arr, shape in (
            ("q_m", self.q_m, (n, 4)),
            ("qdot_mps", self.qdot_mps, (n, 4)),
            ("speed_mps", self.speed_mps, (n,)),
        ):
            if arr.shape != shape:
                raise RoadError(
                    f"WheelInputs {self.road!r}: {name} has shape {arr.shape}, expected {shape}"
                )
            if not np.all(np.isfinite(arr)):
                raise RoadError(f"WheelInputs {self.road!r}: {name} holds NaN or inf")
        if not self.fs_hz > 0.0:
            raise RoadError(f"WheelInputs {self.road!r}: fs_hz must be > 0, got {self.fs_hz}")
        if self.t_s[0] != 0.0 or not np.allclose(
            np.diff(self.t_s), 1.0 / self.fs_hz, rtol=1e-9, atol=0.0
        ):
            raise RoadError(
                f"WheelInputs {self.road!r}: t_s must start at 0 and be uniform at 1/fs_hz"
            )

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.t_s.shape[0])

    @property
    def duration_s(self) -> float:
        """Time span covered, ``n / fs_hz`` [s]."""
        return self.n / self.fs_hz

    def to_pandas(self, *, include_rates: bool = False) -> pd.DataFrame:
        """Table with columns ``t`` [s], ``q_fl``, ``q_fr``, ``q_rl``, ``q_rr`` [m].

        Parameters
        ----------
        include_rates
            Also add ``qdot_fl`` .. ``qdot_rr`` [m/s] and ``speed`` [m/s].
        """
        cols: dict[str, Any] = {"t": self.t_s}
        for i, c in enumerate(CORNERS):
            cols[f"q_{c}"] = self.q_m[:, i]
        if include_rates:
            for i, c in enumerate(CORNERS):
                cols[f"qdot_{c}"] = self.qdot_mps[:, i]
            cols["speed"] = self.speed_mps
        frame = pd.DataFrame(cols)
        frame.attrs["road"] = self.road
        frame.attrs["fs_hz"] = self.fs_hz
        return frame

    def plot(self) -> Figure:
        """Figure of the four wheel inputs against time (matplotlib)."""
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(8.0, 3.5))
        for i, c in enumerate(CORNERS):
            ax.plot(self.t_s, self.q_m[:, i] * 1e3, lw=0.8, label=c.upper())
        ax.set_xlabel("t [s]")
        ax.set_ylabel("q [mm]")
        ax.set_title(self.road)
        ax.legend(ncols=4, fontsize="small")
        fig.tight_layout()
        return fig
