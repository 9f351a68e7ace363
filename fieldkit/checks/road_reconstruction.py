"""The road under a recorded run, reconstructed two ways.

(a) :func:`reconstruct_road`, from the run's own sensors: the linear tyre of Eq. (3)
inverted per corner (strut-top acceleration, deflection and strut force), in the frequency
domain on one FFT with a zero-phase band-pass, valid over
:attr:`RoadReconstruction.band_hz` (0.4-10 Hz by default).
(b) :func:`road_from_section`, from the campaign's section: its surface sampled along the
run's distance travelled. Road heights in m. The inversion, the valid band and what lies
outside it: ``docs/checks.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
import pandas as pd
from scipy import signal

from fieldkit.core.errors import AnalysisError, ParameterError
from fieldkit.core.run import Run
from fieldkit.core.signals import CORNERS
from fieldkit.plant.params import PlantParams
from fieldkit.plant.road.inputs import WheelInputs
from fieldkit.plant.road.section import RoadSection, drive_section
from fieldkit.plant.strut import strut_force

if TYPE_CHECKING:
    from matplotlib.figure import Figure

METHODS = ("sensors", "section")
"""Reconstruction methods: (a) tyre inversion from the sensors, (b) the known section."""


@dataclass(frozen=True)
class RoadReconstructionSettings:
    """How :func:`reconstruct_road` integrates.

    Attributes
    ----------
    highpass_hz
        Corner ``f_c`` of the zero-phase high-pass [Hz]; the road is valid from ``2 f_c``.
        0.2 Hz keeps the roll mode (0.7 Hz) and the ISO 2631-1 band (from 0.4 Hz).
    highpass_order
        Order ``n`` of the Butterworth magnitude.
    taper_s
        Cosine taper at each end of the inputs before the FFT [s].
    edge_s
        Time at each end where the end effects are not negligible [s] (closed-loop replay
        leaves it out of the metrics).
    force
        ``"auto"`` (pressure if the run has it, else the passive strut), ``"pressure"`` or
        ``"strut"`` (Eq. 1 at the measured deflection: a passive run only).
    lowpass_hz
        Corner of the zero-phase low-pass of the same order [Hz]; the road is valid up to
        ``lowpass_hz / 1.5`` (``|H| >= 0.975``). Above ~15 Hz the measured deflection's
        noise, amplified by ``m_u d''`` (``m_u w^2 / k_t`` = 1 at the 8 Hz wheel hop),
        swamps the road (measured in the tests with 1 mm deflection noise).
    """

    highpass_hz: float = 0.2
    highpass_order: int = 4
    lowpass_hz: float = 15.0
    taper_s: float = 0.5
    edge_s: float = 3.0
    force: str = "auto"

    def __post_init__(self) -> None:
        if not (np.isfinite(self.highpass_hz) and self.highpass_hz > 0.0):
            raise ParameterError(f"highpass_hz = {self.highpass_hz!r} must be > 0 [Hz]")
        if self.highpass_order < 1:
            raise ParameterError(f"highpass_order = {self.highpass_order!r} must be >= 1")
        if not (self.taper_s >= 0.0 and self.edge_s >= 0.0):
            raise ParameterError("taper_s and edge_s must be >= 0 [s]")
        if self.force not in ("auto", "pressure", "strut"):
            raise ParameterError(f"force = {self.force!r}; valid: 'auto', 'pressure', 'strut'")
        if not (np.isfinite(self.lowpass_hz) and self.lowpass_hz > 3.0 * self.highpass_hz):
            raise ParameterError(
                f"lowpass_hz = {self.lowpass_hz!r} must be finite and > 3 * highpass_hz [Hz]"
            )

    @property
    def band_lower_hz(self) -> float:
        """Lower end of the valid band, ``2 f_c`` [Hz]."""
        return 2.0 * self.highpass_hz

    @property
    def band_upper_hz(self) -> float:
        """Upper end of the valid band, ``lowpass_hz / 1.5`` [Hz]."""
        return self.lowpass_hz / 1.5

    def response(self, f_hz: np.ndarray) -> np.ndarray:
        """Zero-phase gain ``H(f)`` applied to every term [-] (0 at DC)."""
        f = np.asarray(f_hz, dtype=np.float64)
        n2 = 2 * self.highpass_order
        h = np.zeros_like(f)
        pos = f > 0
        h[pos] = 1.0 / (1.0 + (self.highpass_hz / f[pos]) ** n2)
        return np.asarray(h / (1.0 + (f / self.lowpass_hz) ** n2))


@dataclass(frozen=True)
class RoadReconstruction:
    """Wheel input heights reconstructed under a run.

    Attributes
    ----------
    t_s
        (N,) the run's sample times [s].
    q_m
        (N, 4) road height under each wheel FL..RR [m], positive up.
    speed_mps
        (N,) ground speed [m/s] (the run's ``speed``, else its target speed).
    method
        ``"sensors"`` or ``"section"``.
    band_hz
        (low, high) band where the reconstruction is valid [Hz].
    run_id
        The run it came from.
    meta
        Settings and the force source.
    """

    t_s: np.ndarray
    q_m: np.ndarray
    speed_mps: np.ndarray
    method: str
    band_hz: tuple[float, float]
    run_id: str
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def fs_hz(self) -> float:
        """Sample rate [Hz]."""
        return float((self.t_s.size - 1) / (self.t_s[-1] - self.t_s[0]))

    def to_wheel_inputs(self, ramp_s: float = 0.0) -> WheelInputs:
        """The reconstruction as engine input (``t`` from 0), faded in over ``ramp_s`` [s]
        with a half-cosine so a simulation that starts at rest sees no step."""
        fs = self.fs_hz
        t = np.arange(self.t_s.size) / fs
        q = self.q_m.copy()
        qdot = np.gradient(q, 1.0 / fs, axis=0)
        if ramp_s > 0.0:
            u = np.clip(t / ramp_s, 0.0, 1.0)
            w = 0.5 - 0.5 * np.cos(np.pi * u)
            dw = np.where(t < ramp_s, 0.5 * np.pi / ramp_s * np.sin(np.pi * u), 0.0)
            qdot = qdot * w[:, None] + q * dw[:, None]
            q = q * w[:, None]
        road = f"reconstructed ({self.method}) road under run {self.run_id}"
        return WheelInputs(t, q, qdot, self.speed_mps.copy(), road, fs)

    def to_pandas(self) -> pd.DataFrame:
        """Table ``t`` [s], ``q_fl`` .. ``q_rr`` [m], ``speed`` [m/s]."""
        cols: dict[str, np.ndarray] = {"t": self.t_s}
        for i, c in enumerate(CORNERS):
            cols[f"q_{c}"] = self.q_m[:, i]
        cols["speed"] = self.speed_mps
        frame = pd.DataFrame(cols)
        frame.attrs.update({"run_id": self.run_id, "method": self.method,
                            "band_hz": self.band_hz})  # fmt: skip
        return frame

    def compare(
        self, true_q_m: np.ndarray, *, nperseg_s: float = 4.0, skip_edges: bool = True
    ) -> pd.DataFrame:
        """Agreement with a known road (a synthetic run's truth) inside :attr:`band_hz`.

        For ``"sensors"`` the truth first goes through the reconstruction's own taper and
        filter ``H`` (what the method cannot recover is not counted as its error); both are
        then compared by Welch PSD (Hann, ``nperseg_s`` segments, 50 % overlap) on the
        band's bins and, band-passed, sample by sample. ``skip_edges`` leaves out
        ``edge_s`` at each end.

        Returns
        -------
        pandas.DataFrame
            Per corner: ``psd_mean_abs_db`` and ``psd_max_abs_db`` (|10 log10 of the PSD
            ratio| over the band bins), ``correlation`` of the band-passed histories,
            ``rms_true_m`` and ``rms_error_m`` in the band.
        """
        true = np.asarray(true_q_m, dtype=np.float64)
        if true.shape != self.q_m.shape:
            raise AnalysisError(
                f"compare: true road has shape {true.shape}, the reconstruction "
                f"{self.q_m.shape}; sample the truth on the run's time base"
            )
        fs = self.fs_hz
        lo, hi = self.band_hz
        n = self.t_s.size
        sel = np.ones(n, dtype=bool)
        if skip_edges:
            e = float(self.meta.get("edge_s", 0.0))
            sel = (self.t_s >= self.t_s[0] + e) & (self.t_s <= self.t_s[-1] - e)
        settings = self.meta.get("settings")
        if isinstance(settings, RoadReconstructionSettings):
            # the truth through the reconstruction's own taper and filter
            nfft = 1 << int(np.ceil(np.log2(2 * n)))
            h = settings.response(np.fft.rfftfreq(nfft, 1.0 / fs))
            taper = _taper(n, fs, settings.taper_s)
            spec = np.fft.rfft((true - true.mean(axis=0)) * taper[:, None], nfft, axis=0)
            true = np.fft.irfft(spec * h[:, None], nfft, axis=0)[:n]
        sos = signal.butter(4, [max(lo, 1e-3), min(hi, 0.49 * fs)], btype="bandpass", fs=fs,
                            output="sos")  # fmt: skip
        rows = {}
        for i, c in enumerate(CORNERS):
            a = signal.sosfiltfilt(sos, self.q_m[:, i])[sel]
            b = signal.sosfiltfilt(sos, true[:, i])[sel]
            nper = min(round(nperseg_s * fs), a.size)
            f, pa = signal.welch(self.q_m[sel, i], fs=fs, nperseg=nper)
            _, pb = signal.welch(true[sel, i], fs=fs, nperseg=nper)
            band = (f >= lo) & (f <= hi) & (pb > 0)
            ratio_db = np.abs(10.0 * np.log10(pa[band] / pb[band]))
            rows[c] = {
                "psd_mean_abs_db": float(np.mean(ratio_db)),
                "psd_max_abs_db": float(np.max(ratio_db)),
                "correlation": float(np.corrcoef(a, b)[0, 1]),
                "rms_true_m": float(np.sqrt(np.mean(b * b))),
                "rms_error_m": float(np.sqrt(np.mean((a - b) ** 2))),
            }
        frame = pd.DataFrame.from_dict(rows, orient="index")
        frame.attrs["band_hz"] = self.band_hz
        return frame

    def plot(self, true_q_m: np.ndarray | None = None) -> Figure:
        """The four reconstructed wheel inputs against time [mm] (and the truth if given)."""
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(4, 1, sharex=True, figsize=(8.0, 7.0))
        for i, (ax, c) in enumerate(zip(axes, CORNERS, strict=True)):
            if true_q_m is not None:
                ax.plot(self.t_s, np.asarray(true_q_m)[:, i] * 1e3, lw=0.9, label="true")
            ax.plot(self.t_s, self.q_m[:, i] * 1e3, lw=0.7, label=f"reconstructed ({self.method})")
            ax.set_ylabel(f"q_{c} [mm]")
            ax.grid(True, alpha=0.3)
        axes[0].legend(loc="upper right", fontsize="small")
        axes[0].set_title(
            f"road under {self.run_id}; valid {self.band_hz[0]:g}-{self.band_hz[1]:g} Hz",
            fontsize=9,
        )
        axes[-1].set_xlabel("t [s]")
        fig.tight_layout()
        return fig


def _need(run: Run, names: list[str], why: str) -> dict[str, np.ndarray]:
    missing = [n for n in names if n not in run.data.columns]
    if missing:
        raise AnalysisError(
            f"run {run.meta.run_id!r} has no channel(s) {missing}, which {why} needs; it "
            f"holds: {', '.join(map(str, run.data.columns))}"
        )
    out = {}
    for n in names:
        x = run.data[n].to_numpy(dtype=np.float64)
        if not np.all(np.isfinite(x)):
            raise AnalysisError(
                f"run {run.meta.run_id!r} channel {n!r}: {int((~np.isfinite(x)).sum())} NaN/inf "
                f"samples; {why} needs a gap-free channel (bridge or drop the dropout first)"
            )
        out[n] = x
    return out


def _speed(run: Run) -> np.ndarray:
    n = len(run.data)
    if "speed" in run.data.columns:
        v = run.data["speed"].to_numpy(dtype=np.float64)
        if np.all(np.isfinite(v)):
            return v
    v0 = float(run.meta.target_speed_mps)
    if not (np.isfinite(v0) and v0 > 0.0):
        raise AnalysisError(
            f"run {run.meta.run_id!r}: no usable 'speed' channel and no target speed"
        )
    return np.full(n, v0)


def _active(run: Run) -> bool:
    cols = [f"valve_cmd_{c}" for c in CORNERS if f"valve_cmd_{c}" in run.data.columns]
    if not cols:
        return run.meta.controller not in ("passive", "")
    return bool(np.nanmax(np.abs(run.data[cols].to_numpy(dtype=np.float64))) > 0.0)


def _taper(n: int, fs: float, taper_s: float) -> np.ndarray:
    m = min(round(taper_s * fs), n // 2)
    w = np.ones(n)
    if m > 0:
        ramp = 0.5 - 0.5 * np.cos(np.pi * (np.arange(m) + 0.5) / m)
        w[:m] = ramp
        w[n - m :] = ramp[::-1]
    return w


def reconstruct_road(
    run: Run, plant: PlantParams, settings: RoadReconstructionSettings | None = None
) -> RoadReconstruction:
    """Method (a): the road from the run's strut-top accelerations, deflections and strut
    forces by inverting the tyre (``docs/checks.md``).

    Parameters
    ----------
    run
        The run: ``corner_acc_*`` [m/s^2], ``defl_*`` [m], and ``pressure_*`` [Pa] or (a
        passive run) ``defl_vel_*`` [m/s].
    plant
        Unsprung mass, tyre stiffness and damping, strut area and static loads, Eq. (1).
    settings
        Filter and force options.

    Raises
    ------
    AnalysisError
        A channel is missing or has gaps (named), or an active run has no pressure sensors
        and the strut model is asked for its force.
    """
    st = settings or RoadReconstructionSettings()
    fs = run.fs_hz
    t = run.data["t"].to_numpy(dtype=np.float64)
    n = t.size
    has_pressure = all(f"pressure_{c}" in run.data.columns for c in CORNERS)
    mode = st.force
    if mode == "auto":
        mode = "pressure" if has_pressure else "strut"
    if mode == "strut" and _active(run):
        raise AnalysisError(
            f"run {run.meta.run_id!r} is an active run (controller {run.meta.controller!r}) "
            "without pressure sensors: the passive strut model cannot give its strut force; "
            "ingest the pressure channels or use road_from_section"
        )
    acc = _need(run, [f"corner_acc_{c}" for c in CORNERS], "the road reconstruction")
    dfl = _need(run, [f"defl_{c}" for c in CORNERS], "the road reconstruction")
    s = plant.sprayer
    if mode == "pressure":
        prs = _need(run, [f"pressure_{c}" for c in CORNERS], "force='pressure'")
        area = plant.hps.area_rodless_m2
        force = np.column_stack(
            [prs[f"pressure_{c}"] * area - s.static_strut_load_n[i] for i, c in enumerate(CORNERS)]
        )
    else:
        vel = _need(run, [f"defl_vel_{c}" for c in CORNERS], "force='strut' (Eq. 1)")
        force = np.column_stack(
            [
                strut_force(plant.hps, -dfl[f"defl_{c}"], -vel[f"defl_vel_{c}"], end_stops=True)
                for c in CORNERS
            ]
        )
    nfft = 1 << int(np.ceil(np.log2(2 * n)))
    f = np.fft.rfftfreq(nfft, 1.0 / fs)
    w = 2.0 * np.pi * f
    h = st.response(f)
    jw = 1j * w
    inv_jw = np.zeros_like(jw)
    inv_jw[1:] = 1.0 / jw[1:]
    taper = _taper(n, fs, st.taper_s)

    def spec(x: np.ndarray) -> np.ndarray:
        return np.fft.rfft((x - np.mean(x)) * taper, nfft)

    q = np.empty((n, 4))
    kt, ct, mu = s.tyre_stiffness_npm, s.tyre_damping_Nspm, s.unsprung_mass_kg
    for i, c in enumerate(CORNERS):
        a_s = spec(acc[f"corner_acc_{c}"])
        d = spec(dfl[f"defl_{c}"])
        fz = spec(force[:, i])
        z_s = a_s * inv_jw * inv_jw  # double integral of the strut-top acceleration
        z_u = z_s - d  # Eq. (5): d = z_s - z_u
        a_u = a_s - jw * jw * d
        tyre = mu * a_u + fz  # Eq. (3)
        qq = (z_u + tyre / (kt + jw * ct)) * h
        q[:, i] = np.fft.irfft(qq, nfft)[:n]
    band = (st.band_lower_hz, min(st.band_upper_hz, 0.5 * fs))
    meta = {
        "force": mode,
        "highpass_hz": st.highpass_hz,
        "highpass_order": st.highpass_order,
        "lowpass_hz": st.lowpass_hz,
        "taper_s": st.taper_s,
        "edge_s": st.edge_s,
        "plant": plant.name,
        "settings": st,
    }
    return RoadReconstruction(t, q, _speed(run), "sensors", band, run.meta.run_id, meta)


class _Drivable(Protocol):
    def drive(
        self,
        speed_mps: np.ndarray,
        start_m: float,
        lateral_offset_m: float,
        fs_hz: float,
        *,
        wheelbase_m: float,
    ) -> WheelInputs: ...


def road_from_section(
    run: Run,
    section: RoadSection | _Drivable,
    start_position_m: float,
    lateral_offset_m: float = 0.0,
    *,
    plant: PlantParams | None = None,
) -> RoadReconstruction:
    """Method (b): the section's surface along the run's path.

    Parameters
    ----------
    run
        The run; its ``speed`` channel [m/s] gives the distance travelled (trapezoidal).
    section
        A :class:`~fieldkit.plant.road.section.RoadSection`, or any object with the
        ``drive(speed, start_m, lateral_offset_m, fs_hz, *, wheelbase_m)`` method of
        ``fieldkit.campaign.section.FieldSection`` (the campaign's section).
    start_position_m
        Rear-axle position along the section at the run's first sample [m].
    lateral_offset_m
        Sideways offset of both wheel tracks [m], left positive.
    plant
        Wheelbase source (the ``paper`` preset's 4.6 m if None).

    Raises
    ------
    AnalysisError
        The run has no usable speed, or its path leaves the section.
    """
    from fieldkit.core.errors import RoadError
    from fieldkit.plant.params import get_preset

    p = plant if plant is not None else get_preset("paper")
    v = _speed(run)
    fs = run.fs_hz
    t = run.data["t"].to_numpy(dtype=np.float64)
    try:
        if isinstance(section, RoadSection):
            inputs = drive_section(
                section, v, start_position_m, lateral_offset_m, fs,
                wheelbase_m=p.sprayer.wheelbase_m, track_m=p.sprayer.track_m,
            )  # fmt: skip
            desc = section.description
        else:
            inputs = section.drive(
                v, start_position_m, lateral_offset_m, fs, wheelbase_m=p.sprayer.wheelbase_m
            )
            desc = inputs.road
    except RoadError as err:
        raise AnalysisError(f"run {run.meta.run_id!r}: {err}") from err
    meta = {
        "section": desc,
        "start_position_m": start_position_m,
        "lateral_offset_m": lateral_offset_m,
        "edge_s": 0.0,
    }
    return RoadReconstruction(
        t, inputs.q_m.copy(), v, "section", (0.0, 0.5 * fs), run.meta.run_id, meta
    )
