"""Open-loop controller replay: a run's recorded sensors through a controller, its valve
commands against the logged ones.

:func:`replay_open_loop` resamples a run's measurement vector (:mod:`fieldkit.core.signals`)
to the controller's rate, steps the controller's compiled kernel over it and turns its
forces into valve voltages with the plant's valve driver
(:func:`fieldkit.plant.actuator.driver_command`); :class:`OpenLoopReplay` compares them with
the logged ``valve_cmd_*``: RMS error [V], correlation, share within a tolerance, lag [s].
Open loop: the controller sees the recorded motion, not the one its commands would have
caused. What is compared and how to read the agreement: ``docs/checks.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd
from numba import njit
from scipy import signal

from fieldkit.checks.observe import Y_CHANNELS, channel_array
from fieldkit.control import kernels
from fieldkit.control.base import Controller
from fieldkit.control.kernels import control_step
from fieldkit.core.errors import AnalysisError, ParameterError
from fieldkit.core.numba_cache import CacheGuard
from fieldkit.core.run import Run
from fieldkit.core.signals import CORNERS, N_D, N_Y
from fieldkit.plant import actuator as act
from fieldkit.plant.actuator import (
    AP_AREA,
    AP_UMAX,
    driver_command,
    pack_actuator,
    port_flow,
    spool_step,
)
from fieldkit.plant.params import PlantParams
from fieldkit.plant.strut import pack_strut

if TYPE_CHECKING:
    from matplotlib.figure import Figure

LOGGED = ("spool", "command")
"""What the run's ``valve_cmd_*`` holds: the spool opening or the driver's command."""


@njit(cache=True, error_model="numpy")
def _replay_loop(
    kind: int,
    cp: np.ndarray,
    cs: np.ndarray,
    y: np.ndarray,
    x_l: np.ndarray,
    v_l: np.ndarray,
    f_static: np.ndarray,
    dt: float,
    sp: np.ndarray,
    ap: np.ndarray,
    out_u: np.ndarray,
    out_cmd: np.ndarray,
    out_spool: np.ndarray,
    out_xp: np.ndarray,
) -> None:
    """Step the controller and the valve driver over ``y`` (n, N_Y); fill the outputs
    (n, 4): force command [N], spool command and spool opening [-1, 1], charged x_p [m].

    Order per tick as in the engine: the spool opening logged at tick k is the one acting
    while the controller computes its new command; the spool and x_p then advance by dt.
    """
    u = np.zeros(4)
    d = np.zeros(N_D)
    s = np.zeros(4)
    xp = np.zeros(4)
    for k in range(y.shape[0]):
        control_step(kind, cp, cs, y[k], dt, u, d)
        for i in range(4):
            s_cmd = driver_command(u[i], x_l[k, i], v_l[k, i], xp[i], sp, ap)
            out_u[k, i] = u[i]
            out_cmd[k, i] = s_cmd
            out_spool[k, i] = s[i]
            out_xp[k, i] = xp[i]
            q = port_flow(s[i], x_l[k, i] + xp[i], v_l[k, i], f_static[i], sp, ap)
            xp[i] += q / ap[AP_AREA] * dt  # Eq. (6): A_p x_p' = Q
            s[i] = spool_step(s[i], s_cmd, dt, ap)


# numba invalidates a cache only when the function's own file changes; the loop inlines
# the controller kernels and the valve driver from other files, so it flushes itself when
# they change (as fieldkit.sim.engine does).
_CACHE = CacheGuard(
    _replay_loop,
    (_replay_loop,),
    (Path(kernels.__file__).parent, Path(act.__file__).parent),
    "fieldkit-replay-deps.sha256",
)


def lag_by_xcorr(
    reference: np.ndarray, delayed: np.ndarray, fs_hz: float, max_lag_s: float = 0.5
) -> float:
    """Delay of ``delayed`` behind ``reference`` [s] at the peak of their cross-correlation
    (means removed; parabolic interpolation between samples). NaN if either is constant."""
    a = np.asarray(reference, dtype=np.float64) - np.mean(reference)
    b = np.asarray(delayed, dtype=np.float64) - np.mean(delayed)
    if not (np.any(a) and np.any(b)):
        return float("nan")
    xc = signal.correlate(b, a, mode="full", method="fft")
    lags = signal.correlation_lags(b.size, a.size, mode="full")
    m = round(max_lag_s * fs_hz)
    sel = np.abs(lags) <= m
    xc, lags = xc[sel], lags[sel]
    k = int(np.argmax(xc))
    frac = 0.0
    if 0 < k < xc.size - 1:
        y0, y1, y2 = xc[k - 1], xc[k], xc[k + 1]
        den = y0 - 2.0 * y1 + y2
        frac = 0.5 * (y0 - y2) / den if den != 0.0 else 0.0
    return float((lags[k] + frac) / fs_hz)


@dataclass(frozen=True)
class OpenLoopReplay:
    """A controller replayed open loop on a run, against the run's logged valve commands.

    Attributes
    ----------
    run_id, controller
        The run and the replayed controller's name.
    t_s
        (N,) the run's sample times [s].
    replayed_v, logged_v
        (N, 4) valve voltages FL..RR [V], signed (+ lift valve, - drop valve).
    force_cmd_n
        (N, 4) the replayed controller's force commands [N].
    tolerance_v
        Tolerance of :meth:`agreement`'s ``within_tolerance`` [V].
    skip_s
        Start-up left out of the agreement figures [s] (the controller's observer starts
        from rest while the run is already moving).
    meta
        Rates, what was compared, the actuator, channels filled with zeros.
    """

    run_id: str
    controller: str
    t_s: np.ndarray
    replayed_v: np.ndarray
    logged_v: np.ndarray
    force_cmd_n: np.ndarray
    tolerance_v: float
    skip_s: float
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def fs_hz(self) -> float:
        """Sample rate of the comparison [Hz]."""
        return float((self.t_s.size - 1) / (self.t_s[-1] - self.t_s[0]))

    def _sel(self) -> np.ndarray:
        sel = self.t_s >= self.t_s[0] + self.skip_s
        if sel.sum() < 2:
            raise AnalysisError(
                f"replay of run {self.run_id!r}: skip_s = {self.skip_s} s leaves no samples"
            )
        return np.asarray(sel)

    def agreement(self) -> pd.DataFrame:
        """Per corner: ``rms_error_v`` [V], ``correlation`` [-] (NaN if either side is
        constant), ``within_tolerance`` [-] (share of samples with ``|error| <=
        tolerance_v``), ``lag_s`` [s] (logged behind replayed, by cross-correlation),
        ``rms_logged_v`` and ``rms_replayed_v`` [V]; and their mean over the corners."""
        sel = self._sel()
        rows = {}
        for i, c in enumerate(CORNERS):
            a, b = self.replayed_v[sel, i], self.logged_v[sel, i]
            err = a - b
            corr = float(np.corrcoef(a, b)[0, 1]) if a.std() > 0 and b.std() > 0 else np.nan
            rows[c] = {
                "rms_error_v": float(np.sqrt(np.mean(err * err))),
                "correlation": corr,
                "within_tolerance": float(np.mean(np.abs(err) <= self.tolerance_v)),
                "lag_s": lag_by_xcorr(a, b, self.fs_hz),
                "rms_logged_v": float(np.sqrt(np.mean(b * b))),
                "rms_replayed_v": float(np.sqrt(np.mean(a * a))),
            }
        frame = pd.DataFrame.from_dict(rows, orient="index")
        frame.loc["mean"] = frame.mean()
        frame.attrs.update({"run_id": self.run_id, "controller": self.controller,
                            "tolerance_v": self.tolerance_v, "skip_s": self.skip_s})  # fmt: skip
        return frame

    def to_pandas(self) -> pd.DataFrame:
        """Time histories: ``t`` [s], ``replayed_v_*``, ``logged_v_*`` [V], ``force_cmd_*`` [N]."""
        cols: dict[str, np.ndarray] = {"t": self.t_s}
        for i, c in enumerate(CORNERS):
            cols[f"replayed_v_{c}"] = self.replayed_v[:, i]
            cols[f"logged_v_{c}"] = self.logged_v[:, i]
            cols[f"force_cmd_{c}"] = self.force_cmd_n[:, i]
        frame = pd.DataFrame(cols)
        frame.attrs.update({"run_id": self.run_id, "controller": self.controller})
        return frame

    def __str__(self) -> str:
        m = self.agreement().loc["mean"]
        return (
            f"open-loop replay of {self.controller!r} on run {self.run_id!r} "
            f"({self.meta.get('logged')} compared, actuator {self.meta.get('actuator')}): "
            f"RMS error {m['rms_error_v']:.3g} V, correlation {m['correlation']:.3f}, "
            f"{100 * m['within_tolerance']:.1f} % within {self.tolerance_v:g} V, "
            f"lag {1e3 * m['lag_s']:.1f} ms"
        )

    def plot(self, t0_s: float | None = None, t1_s: float | None = None) -> Figure:
        """Replayed against logged valve voltage per corner [V]."""
        import matplotlib.pyplot as plt

        sel = np.ones(self.t_s.size, dtype=bool)
        if t0_s is not None:
            sel &= self.t_s >= t0_s
        if t1_s is not None:
            sel &= self.t_s <= t1_s
        agree = self.agreement()
        fig, axes = plt.subplots(4, 1, sharex=True, figsize=(8.0, 7.0))
        for i, (ax, c) in enumerate(zip(axes, CORNERS, strict=True)):
            ax.plot(self.t_s[sel], self.logged_v[sel, i], lw=0.9, label="logged")
            ax.plot(self.t_s[sel], self.replayed_v[sel, i], lw=0.7, label="replayed")
            row = agree.loc[c]
            ax.set_ylabel(f"valve {c.upper()} [V]")
            ax.set_title(
                f"{c.upper()}: RMS error {row['rms_error_v']:.2f} V, r = {row['correlation']:.3f}",
                fontsize=8,
            )
            ax.grid(True, alpha=0.3)
        axes[0].legend(loc="upper right", fontsize="small")
        axes[-1].set_xlabel("t [s]")
        fig.suptitle(f"open-loop replay: {self.controller} on {self.run_id}", fontsize=9)
        fig.tight_layout()
        return fig


def _controller(ctrl: Controller | str, plant: PlantParams, actuator: str) -> Controller:
    if isinstance(ctrl, Controller):
        return ctrl
    from fieldkit.control.registry import get_controller

    return get_controller(str(ctrl), actuator=actuator, plant=plant)


def _measurement_vectors(run: Run, t_ctrl_s: np.ndarray) -> tuple[np.ndarray, list[int]]:
    """The run's measurement vectors (len(t_ctrl), N_Y) linearly resampled to ``t_ctrl_s``
    [s], and the ``y`` slots the run has no channel for (left at zero)."""
    t = run.data["t"].to_numpy(dtype=np.float64)
    y = np.zeros((t_ctrl_s.size, N_Y))
    missing = []
    for idx, name in Y_CHANNELS.items():
        if name in run.data.columns:
            y[:, idx] = np.interp(t_ctrl_s, t, channel_array(run, name))
        else:
            missing.append(idx)
    return y, missing


def _depends_on(ctrl: Controller, slots: list[int], y: np.ndarray, dt: float) -> list[int]:
    """The ``y`` slots among ``slots`` that change the controller's output (probe: the
    first ticks rerun with each slot replaced by seeded noise)."""
    n = min(y.shape[0], 400)
    base = np.ascontiguousarray(y[:n])
    kind, cp = int(ctrl.kind), np.ascontiguousarray(ctrl.pack(), dtype=float)

    def outputs(yy: np.ndarray) -> np.ndarray:
        cs = np.ascontiguousarray(ctrl.initial_state(), dtype=float).copy()
        u = np.zeros(4)
        d = np.zeros(N_D)
        out = np.empty((n, 4))
        for k in range(n):
            control_step(kind, cp, cs, yy[k], dt, u, d)
            out[k] = u
        return out

    ref = outputs(base)
    rng = np.random.default_rng(0)
    needed = []
    for j in slots:
        probe = base.copy()
        probe[:, j] = rng.standard_normal(n) * max(1.0, float(np.abs(base).max()))
        if not np.array_equal(outputs(probe), ref):
            needed.append(j)
    return needed


def replay_open_loop(
    run: Run,
    controller: Controller | str,
    plant: PlantParams,
    *,
    actuator: str = "valve",
    logged: str = "spool",
    tolerance_v: float = 1.0,
    skip_s: float = 2.0,
) -> OpenLoopReplay:
    """Replay ``controller`` open loop on ``run`` and compare with its logged commands.

    Parameters
    ----------
    run
        The run: the sensor channels the controller reads (``corner_acc_*``, ``body_acc``,
        ``pitch_acc``, ``roll_acc``, ``pitch_rate``, ``roll_rate`` for the shipped ones),
        ``defl_*`` and ``defl_vel_*`` for the valve driver, and ``valve_cmd_*`` to compare.
    controller
        A controller, a registry name or a ``MODEL.json`` path (:mod:`fieldkit.control.registry`).
    plant
        The plant whose valve driver and strut turn forces into voltages.
    actuator
        Which tuning to load for a named controller; the voltage path is the valve's.
    logged
        ``"spool"`` (the logged voltage is the spool opening, as the synthetic campaign
        and the engine log it) or ``"command"`` (the driver's command).
    tolerance_v
        Tolerance for the ``within_tolerance`` figure [V] (1 V = 4 % of the 24 V span).
    skip_s
        Start-up left out of the figures [s].

    Raises
    ------
    AnalysisError
        A channel the controller or the driver needs is missing (named), gaps, no logged
        valve commands.
    ParameterError
        Bad ``logged``, tolerance or skip.
    """
    if logged not in LOGGED:
        raise ParameterError(f"replay_open_loop: logged = {logged!r}; valid: {', '.join(LOGGED)}")
    if not (np.isfinite(tolerance_v) and tolerance_v > 0.0):
        raise ParameterError(f"replay_open_loop: tolerance_v = {tolerance_v!r} must be > 0 [V]")
    if not (np.isfinite(skip_s) and skip_s >= 0.0):
        raise ParameterError(f"replay_open_loop: skip_s = {skip_s!r} must be >= 0 [s]")
    ctrl = _controller(controller, plant, actuator)
    rid = run.meta.run_id
    need = [f"{p}_{c}" for p in ("valve_cmd", "defl", "defl_vel") for c in CORNERS]
    missing = [n for n in need if n not in run.data.columns]
    if missing:
        raise AnalysisError(
            f"run {rid!r} has no channel(s) {missing}: open-loop replay needs the logged valve "
            "commands to compare with and the strut deflection and velocity the valve driver "
            "reads"
        )
    t = run.data["t"].to_numpy(dtype=np.float64)
    rate = float(ctrl.rate_hz)
    dt = 1.0 / rate
    n_ctrl = int(np.floor((t[-1] - t[0]) * rate + 1e-9)) + 1
    t_ctrl = t[0] + np.arange(n_ctrl) * dt
    y, absent = _measurement_vectors(run, t_ctrl)
    needed = _depends_on(ctrl, absent, y, dt)
    if needed:
        names = [Y_CHANNELS.get(j, f"y[{j}]") for j in needed]
        raise AnalysisError(
            f"run {rid!r} has no channel(s) {names}, which controller {ctrl.name!r} reads; "
            "ingest those sensors or replay a controller that does without them"
        )
    x_l = np.column_stack([-np.interp(t_ctrl, t, channel_array(run, f"defl_{c}")) for c in CORNERS])
    v_l = np.column_stack(
        [-np.interp(t_ctrl, t, channel_array(run, f"defl_vel_{c}")) for c in CORNERS]
    )
    logged_v = np.column_stack([channel_array(run, f"valve_cmd_{c}") for c in CORNERS])
    sp = pack_strut(plant.hps)
    ap = pack_actuator(plant.actuator, plant.hps)
    outs = [np.zeros((n_ctrl, 4)) for _ in range(4)]
    _CACHE.ensure_fresh()
    _replay_loop(
        int(ctrl.kind),
        np.ascontiguousarray(ctrl.pack(), dtype=float),
        np.ascontiguousarray(ctrl.initial_state(), dtype=float).copy(),
        np.ascontiguousarray(y),
        np.ascontiguousarray(x_l),
        np.ascontiguousarray(v_l),
        np.asarray(plant.sprayer.static_strut_load_n, dtype=float),
        dt,
        sp,
        ap,
        *outs,
    )
    u, s_cmd, spool, _xp = outs
    opening = spool if logged == "spool" else s_cmd
    volts = opening * ap[AP_UMAX]
    replayed = np.column_stack([np.interp(t, t_ctrl, volts[:, i]) for i in range(4)])
    force = np.column_stack([np.interp(t, t_ctrl, u[:, i]) for i in range(4)])
    meta = {
        "controller_rate_hz": rate,
        "run_rate_hz": run.fs_hz,
        "logged": logged,
        "actuator": "valve (fieldkit.plant.actuator driver, spool lag, Eq. 6)",
        "zero_filled": [Y_CHANNELS.get(j, f"y[{j}]") for j in absent],
        "plant": plant.name,
        "controller_description": ctrl.describe(),
    }
    return OpenLoopReplay(rid, ctrl.name, t, replayed, logged_v, force, tolerance_v, skip_s, meta)
