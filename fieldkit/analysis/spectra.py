"""Power spectral density by Welch's method, with every parameter stated.

The spectra of Figs. 9b and 10b/d are acceleration PSDs [unit^2/Hz], one-sided, scaled as
a density (Parseval: the integral is the variance). The paper does not say how it computed
them; :class:`WelchSettings` holds fieldkit's choice (Hann, 10 s segments, 50 % overlap,
shorter segments for short runs) and a :class:`Spectrum` carries its settings, which
:meth:`Spectrum.describe` puts on every plot. The defaults and why: ``docs/analysis.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike
from scipy import signal

from fieldkit.analysis._validate import as_signal, check_rate
from fieldkit.core.errors import AnalysisError, ParameterError

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure


MIN_ADAPTED_NPERSEG = 16
"""Shortest segment [samples] an adapted segment may have."""


@dataclass(frozen=True)
class WelchSettings:
    """Parameters of a Welch PSD estimate.

    Give either ``segment_s`` (default) or ``nperseg``; ``nperseg`` wins when both are set.
    """

    segment_s: float = 10.0
    """Segment length [s]; the frequency resolution is 1 / segment_s [Hz]."""
    nperseg: int | None = None
    """Segment length [samples]; overrides ``segment_s`` when given."""
    overlap: float = 0.5
    """Fraction of a segment shared with the next one, 0 <= overlap < 1."""
    window: str = "hann"
    """Window name understood by :func:`scipy.signal.get_window`."""
    detrend: Literal["constant", "linear", False] = "constant"
    """What is removed from each segment before its periodogram."""
    average: Literal["mean", "median"] = "mean"
    """How segment periodograms are combined."""
    adapt: bool = True
    """Shorten the segment for a signal shorter than one segment (see :meth:`fit_segment`);
    False: such a signal is an error."""
    min_segments: int = 4
    """Averaged segments an adapted (shortened) segment must still give."""

    def __post_init__(self) -> None:
        if self.nperseg is None and not (np.isfinite(self.segment_s) and self.segment_s > 0):
            raise ParameterError(f"WelchSettings.segment_s must be > 0 s, got {self.segment_s!r}")
        if self.nperseg is not None and self.nperseg < 8:
            raise ParameterError(f"WelchSettings.nperseg must be >= 8, got {self.nperseg!r}")
        if not 0.0 <= self.overlap < 1.0:
            raise ParameterError(f"WelchSettings.overlap must be in [0, 1), got {self.overlap!r}")
        if self.min_segments < 1:
            raise ParameterError(
                f"WelchSettings.min_segments must be >= 1, got {self.min_segments!r}"
            )
        try:
            signal.get_window(self.window, 16)
        except ValueError as err:
            raise ParameterError(f"WelchSettings.window {self.window!r}: {err}") from err

    def segment_samples(self, fs_hz: float) -> int:
        """Segment length [samples] at the sample rate ``fs_hz`` [Hz]."""
        if self.nperseg is not None:
            return int(self.nperseg)
        return max(8, round(self.segment_s * fs_hz))

    def fit_segment(self, n_samples: int, fs_hz: float) -> int:
        """Segment length [samples] used for a signal of ``n_samples`` at ``fs_hz`` [Hz].

        The asked length when the signal holds one such segment. A shorter signal (with
        :attr:`adapt`) gets the largest power of two, at least :data:`MIN_ADAPTED_NPERSEG`
        and below the asked length, that averages :attr:`min_segments` segments; when none
        does, the largest power of two that fits once. Returns the asked length unchanged
        when nothing fits, so that :func:`welch_psd` reports the short signal.
        """
        asked = self.segment_samples(fs_hz)
        if n_samples >= asked or not self.adapt:
            return asked
        fitting = 0
        best = 0
        size = MIN_ADAPTED_NPERSEG
        while size < asked and size <= n_samples:
            fitting = size
            noverlap = int(np.floor(self.overlap * size))
            if 1 + (n_samples - size) // (size - noverlap) >= self.min_segments:
                best = size
            size *= 2
        return best or fitting or asked


@dataclass(frozen=True, eq=False)
class Spectrum:
    """A one-sided PSD [unit^2/Hz] on a frequency grid [Hz], with how it was computed."""

    f_hz: np.ndarray
    """Frequencies [Hz], 0 .. fs/2."""
    psd: np.ndarray
    """One-sided power spectral density [unit^2/Hz]."""
    fs_hz: float
    """Sample rate of the signal [Hz]."""
    n_samples: int
    """Length of the signal [samples]."""
    nperseg: int
    """Segment length used [samples]."""
    noverlap: int
    """Overlap used [samples]."""
    settings: WelchSettings = field(default_factory=WelchSettings)
    channel: str = ""
    """Channel name (e.g. ``body_acc``)."""
    unit: str = ""
    """Unit of the signal (e.g. ``m/s^2``); the PSD is in unit^2/Hz."""

    @property
    def df_hz(self) -> float:
        """Frequency resolution [Hz]."""
        return self.fs_hz / self.nperseg

    @property
    def n_segments(self) -> int:
        """Number of averaged segments."""
        step = self.nperseg - self.noverlap
        return 1 + (self.n_samples - self.nperseg) // step

    @property
    def psd_unit(self) -> str:
        """Unit of :attr:`psd`, e.g. ``(m/s^2)^2/Hz``."""
        return f"({self.unit})^2/Hz" if self.unit else "1/Hz"

    def band_power(self, f_lo_hz: float = 0.0, f_hi_hz: float | None = None) -> float:
        """Power in the band ``[f_lo, f_hi]`` [unit^2]: the sum of the bins in it times df.

        Over the whole band this is the variance of the detrended signal (Parseval). A bin
        counts when its centre lies in the band (closed at both ends).
        """
        hi = self.fs_hz / 2.0 if f_hi_hz is None else float(f_hi_hz)
        if hi < f_lo_hz:
            raise AnalysisError(f"{self.channel or 'spectrum'}: band [{f_lo_hz}, {hi}] Hz is empty")
        keep = (self.f_hz >= f_lo_hz) & (self.f_hz <= hi)
        return float(np.sum(self.psd[keep]) * self.df_hz)

    def rms(self, f_lo_hz: float = 0.0, f_hi_hz: float | None = None) -> float:
        """RMS in a band [unit]: ``sqrt(band_power)``."""
        return float(np.sqrt(self.band_power(f_lo_hz, f_hi_hz)))

    def main_frequency(
        self,
        f_min_hz: float | None = None,
        f_max_hz: float | None = None,
        *,
        interpolate: bool = True,
    ) -> float:
        """Frequency of the largest PSD value in ``[f_min, f_max]`` [Hz].

        Parameters
        ----------
        f_min_hz, f_max_hz
            Search band [Hz]; defaults: the first bin above 0 Hz and fs/2.
        interpolate
            Refine the peak by a parabola through the logarithms of the peak bin and its
            neighbours (exact for a Gaussian peak; for a windowed sine it lands within a few
            percent of a bin). Without it the result is a bin centre (error <= df/2).
        """
        lo = self.df_hz if f_min_hz is None else float(f_min_hz)
        hi = self.fs_hz / 2.0 if f_max_hz is None else float(f_max_hz)
        idx = np.flatnonzero((self.f_hz >= lo) & (self.f_hz <= hi))
        if idx.size == 0:
            raise AnalysisError(
                f"{self.channel or 'spectrum'}: no frequency bin in [{lo:g}, {hi:g}] Hz "
                f"(resolution {self.df_hz:g} Hz)"
            )
        k = int(idx[np.argmax(self.psd[idx])])
        if not interpolate or k == 0 or k >= self.psd.size - 1:
            return float(self.f_hz[k])
        y0, y1, y2 = np.log(np.maximum(self.psd[k - 1 : k + 2], np.finfo(float).tiny))
        denom = y0 - 2.0 * y1 + y2
        shift = 0.0 if denom >= 0.0 else 0.5 * (y0 - y2) / denom
        return float(self.f_hz[k] + np.clip(shift, -0.5, 0.5) * self.df_hz)

    @property
    def adapted(self) -> bool:
        """True when the segment is shorter than the settings asked, to fit a short signal."""
        return self.nperseg != self.settings.segment_samples(self.fs_hz)

    def describe(self) -> str:
        """The Welch parameters in one line, for plots and captions: the segment (and why
        it is shorter than asked, when it is), overlap, averages and the resolution df."""
        s = self.settings
        why = ""
        if self.adapted:
            asked = s.segment_samples(self.fs_hz)
            why = (
                f" (shortened from {asked / self.fs_hz:g} s to fit the "
                f"{self.n_samples / self.fs_hz:g} s signal)"
            )
        return (
            f"Welch PSD: {s.window} window, {self.nperseg} samples "
            f"({self.nperseg / self.fs_hz:g} s) per segment{why}, "
            f"{100.0 * self.noverlap / self.nperseg:g} % overlap, {self.n_segments} segments, "
            f"detrend {s.detrend or 'none'}, {s.average} average, one-sided density, "
            f"fs {self.fs_hz:g} Hz, resolution df {self.df_hz:.3g} Hz"
        )

    def to_pandas(self) -> pd.DataFrame:
        """Columns ``f`` [Hz] and ``psd`` [unit^2/Hz]; the settings in ``attrs``."""
        df = pd.DataFrame({"f": self.f_hz, "psd": self.psd})
        df.attrs.update({"channel": self.channel, "unit": self.psd_unit, "welch": self.describe()})
        return df

    def plot(
        self,
        ax: Axes | None = None,
        *,
        f_max_hz: float | None = 10.0,
        label: str | None = None,
        annotate: bool = True,
        **line_kwargs: Any,
    ) -> Figure:
        """Plot the PSD (linear axes, like Figs. 9b/10b/d) with the Welch parameters on it.

        Parameters
        ----------
        ax
            Axes to draw into; a new figure when omitted.
        f_max_hz
            Upper frequency limit of the plot [Hz] (``None``: fs/2).
        label
            Legend label (default: the channel name).
        annotate
            Write :meth:`describe` in the axes.
        """
        import matplotlib.pyplot as plt

        from fieldkit.core.units import axis_label

        if ax is None:
            fig, ax = plt.subplots()
        else:
            root = ax.get_figure(root=True)
            if root is None:
                raise AnalysisError("Spectrum.plot: the axes belong to no figure")
            fig = root
        ax.plot(self.f_hz, self.psd, label=label or self.channel or None, **line_kwargs)
        ax.set_xlim(0.0, self.fs_hz / 2.0 if f_max_hz is None else f_max_hz)
        ax.set_xlabel(axis_label("Frequency", "Hz"))
        ax.set_ylabel(axis_label("PSD", self.psd_unit))
        if annotate:
            ax.text(
                0.99,
                0.98,
                self.describe().replace(", one-sided", ",\none-sided"),
                transform=ax.transAxes,
                ha="right",
                va="top",
                fontsize="x-small",
            )
        return fig


def welch_psd(
    x: ArrayLike,
    fs_hz: float,
    settings: WelchSettings | None = None,
    *,
    channel: str = "",
    unit: str = "",
) -> Spectrum:
    """One-sided Welch PSD of a uniformly sampled signal.

    Parameters
    ----------
    x
        Samples [unit].
    fs_hz
        Sample rate [Hz].
    settings
        Welch parameters (default :class:`WelchSettings`: Hann, 10 s, 50 %, constant detrend;
        a shorter segment for a signal shorter than 10 s, see
        :meth:`WelchSettings.fit_segment`).
    channel, unit
        Name and unit of the signal, carried into the result, its plot and error messages.

    Raises
    ------
    AnalysisError
        If the signal is shorter than one segment it cannot be fitted to (or ``adapt`` is
        off), or holds NaN/inf.
    """
    st = settings or WelchSettings()
    name = channel or "signal"
    fs = check_rate(fs_hz, name)
    arr = as_signal(x, name, min_len=8)
    nperseg = st.fit_segment(int(arr.size), fs)
    if arr.size < nperseg:
        raise AnalysisError(
            f"{name}: {arr.size} samples ({arr.size / fs:g} s) is shorter than one PSD "
            f"segment of {nperseg} samples ({nperseg / fs:g} s); give a segment of at most "
            f"{arr.size / fs:g} s (fieldkit report --psd-segment S)"
        )
    noverlap = int(np.floor(st.overlap * nperseg))
    f, pxx = signal.welch(
        arr,
        fs=fs,
        window=st.window,
        nperseg=nperseg,
        noverlap=noverlap,
        detrend=st.detrend,
        return_onesided=True,
        scaling="density",
        average=st.average,
    )
    return Spectrum(
        f_hz=np.asarray(f, dtype=np.float64),
        psd=np.asarray(pxx, dtype=np.float64),
        fs_hz=fs,
        n_samples=int(arr.size),
        nperseg=nperseg,
        noverlap=noverlap,
        settings=st,
        channel=channel,
        unit=unit,
    )


def main_frequency(
    x: ArrayLike,
    fs_hz: float,
    settings: WelchSettings | None = None,
    *,
    f_min_hz: float | None = None,
    f_max_hz: float | None = None,
    interpolate: bool = True,
    channel: str = "",
) -> float:
    """Main (dominant) frequency of a signal [Hz]: the peak of its Welch PSD.

    See :meth:`Spectrum.main_frequency` for the search band and the interpolation.
    """
    spec = welch_psd(x, fs_hz, settings, channel=channel)
    return spec.main_frequency(f_min_hz, f_max_hz, interpolate=interpolate)


def band_power(spectrum: Spectrum, f_lo_hz: float, f_hi_hz: float) -> float:
    """Power of ``spectrum`` in ``[f_lo, f_hi]`` [unit^2]; see :meth:`Spectrum.band_power`."""
    return spectrum.band_power(f_lo_hz, f_hi_hz)
