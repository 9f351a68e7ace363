"""Analog sensors of Table 5 and the DAQ that samples them.

Every sensor is a linear transfer with a rated range, a rated output span, noise, bias and
a bandwidth. Two directions:

* simulation, engineering value -> volts (:meth:`AnalogSensor.simulate`): bias, white
  noise of the stated density, the sensor's low-pass (first- or second-order Butterworth),
  the linear transfer, saturation at the ends of the output span, DAQ quantisation;
* ingest, volts -> engineering value (:meth:`AnalogSensor.from_volts`, or the
  :class:`~fieldkit.sensors.calibration.ChannelCalibration` the sensor writes).

The spans and ranges are Table 5's. Noise, bias and bandwidth are not published; the
values of the sensors in :mod:`fieldkit.sensors.sensorset` are assumptions typical of
industrial sensors of these kinds, stated as such.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import signal

from fieldkit.core.errors import ParameterError
from fieldkit.sensors.calibration import ChannelCalibration

G_MPS2 = 9.80665
"""Standard gravity [m/s^2]."""


@dataclass(frozen=True)
class DaqSpec:
    """An ADC (or DAC) channel: resolution and input span.

    Assumed for the sprayer's DAQ (not published): 16 bits over +-10 V, sampling at 1 kHz,
    i.e. one LSB = 20 V / 2^16 = 0.305 mV.
    """

    adc_bits: int = 16
    """Resolution [bits]."""
    range_lo_v: float = -10.0
    """Lower end of the input span [V]."""
    range_hi_v: float = 10.0
    """Upper end of the input span [V]."""
    sample_rate_hz: float = 1000.0
    """Sample rate [Hz]."""

    def __post_init__(self) -> None:
        if not 1 <= self.adc_bits <= 32:
            raise ParameterError(f"DAQ resolution {self.adc_bits} bits must be 1..32")
        if not self.range_lo_v < self.range_hi_v:
            raise ParameterError(f"DAQ span [{self.range_lo_v}, {self.range_hi_v}] V is empty")
        if self.sample_rate_hz <= 0:
            raise ParameterError(f"DAQ sample rate {self.sample_rate_hz} Hz must be > 0")

    @property
    def lsb_v(self) -> float:
        """One quantisation step [V]."""
        return float((self.range_hi_v - self.range_lo_v) / 2**self.adc_bits)

    def quantise(self, volts: ArrayLike) -> NDArray[np.float32]:
        """Clip to the span and round to the nearest code; returned as float32 volts [V].

        Codes run 0 .. 2^bits - 1; code ``k`` reads ``range_lo_v + k * lsb_v``.
        """
        v = np.asarray(volts, dtype=np.float64)
        codes = np.clip(np.rint((v - self.range_lo_v) / self.lsb_v), 0, 2**self.adc_bits - 1)
        return (self.range_lo_v + codes * self.lsb_v).astype(np.float32)


@dataclass(frozen=True)
class AnalogSensor:
    """A sensor with a linear voltage output.

    ``volts = volts_lo + (value - range_lo) * (volts_hi - volts_lo) / (range_hi - range_lo)``,
    clipped to ``[volts_lo, volts_hi]`` (the output saturates at the ends of its span).
    """

    kind: str
    """``accelerometer``, ``displacement``, ``pressure`` or ``valve_command``."""
    unit: str
    """SI unit of the measured value."""
    range_lo: float
    """Lower end of the measuring range [unit]."""
    range_hi: float
    """Upper end of the measuring range [unit]."""
    volts_lo: float
    """Output at ``range_lo`` [V]."""
    volts_hi: float
    """Output at ``range_hi`` [V]."""
    noise_density: float = 0.0
    """White noise amplitude spectral density, one-sided [unit/sqrt(Hz)]."""
    bias_sigma: float = 0.0
    """Standard deviation of the per-run zero offset [unit]."""
    bandwidth_hz: float | None = None
    """-3 dB frequency of the sensor's low-pass [Hz]; None for no filtering."""
    filter_order: int = 2
    """Order of the Butterworth low-pass (1 or 2)."""
    model: str = ""
    """Maker and model (Table 5 / Fig. 13)."""

    def __post_init__(self) -> None:
        if not self.range_lo < self.range_hi:
            raise ParameterError(
                f"{self.kind}: range [{self.range_lo}, {self.range_hi}] {self.unit} is empty"
            )
        if self.volts_lo == self.volts_hi:
            raise ParameterError(f"{self.kind}: output span {self.volts_lo} V has zero width")
        if self.filter_order not in (1, 2):
            raise ParameterError(f"{self.kind}: filter order {self.filter_order} must be 1 or 2")
        if self.noise_density < 0 or self.bias_sigma < 0:
            raise ParameterError(f"{self.kind}: noise density and bias sigma must be >= 0")

    @property
    def gain_v_per_unit(self) -> float:
        """Sensitivity [V/unit]."""
        return (self.volts_hi - self.volts_lo) / (self.range_hi - self.range_lo)

    @property
    def offset_v(self) -> float:
        """Output for a value of zero [V] (may lie outside the span)."""
        return self.volts_lo - self.range_lo * self.gain_v_per_unit

    def to_volts(self, value: ArrayLike) -> NDArray[np.float64]:
        """Output [V] for a value [unit], saturated at the ends of the span."""
        v = self.offset_v + self.gain_v_per_unit * np.asarray(value, dtype=np.float64)
        lo, hi = min(self.volts_lo, self.volts_hi), max(self.volts_lo, self.volts_hi)
        return np.clip(v, lo, hi)

    def from_volts(self, volts: ArrayLike) -> NDArray[np.float64]:
        """Value [unit] for an output [V] (the ingest direction; no clipping)."""
        return (np.asarray(volts, dtype=np.float64) - self.offset_v) / self.gain_v_per_unit

    def calibration(self, channel: str, daq: DaqSpec | None = None) -> ChannelCalibration:
        """The calibration-sheet entry of this sensor on ``channel``."""
        return ChannelCalibration(
            channel=channel,
            kind=self.kind,
            unit=self.unit,
            gain_v_per_unit=self.gain_v_per_unit,
            offset_v=self.offset_v,
            range_lo=self.range_lo,
            range_hi=self.range_hi,
            volts_lo=self.volts_lo,
            volts_hi=self.volts_hi,
            lsb_v=daq.lsb_v if daq is not None else 0.0,
            model=self.model,
        )

    def lowpass(self, fs_hz: float) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
        """Digital Butterworth coefficients ``(b, a)`` of the sensor bandwidth at ``fs_hz``.

        The analog prototype is discretised with the bilinear transform pre-warped at the
        cut-off (``scipy.signal.butter(..., fs=fs_hz)``), so |H| = 1/sqrt(2) at
        ``bandwidth_hz`` exactly. None when the sensor has no bandwidth limit.
        """
        if self.bandwidth_hz is None:
            return None
        if not 0 < self.bandwidth_hz < fs_hz / 2:
            raise ParameterError(
                f"{self.kind}: bandwidth {self.bandwidth_hz} Hz must lie below the Nyquist "
                f"frequency {fs_hz / 2} Hz of the simulation"
            )
        b, a = signal.butter(self.filter_order, self.bandwidth_hz, fs=fs_hz)
        return np.asarray(b, dtype=np.float64), np.asarray(a, dtype=np.float64)

    def simulate(
        self,
        value: ArrayLike,
        fs_hz: float,
        rng: np.random.Generator,
        daq: DaqSpec | None = None,
        bias: float | None = None,
    ) -> NDArray[np.float32]:
        """Volts a DAQ records for the true value, sampled at ``fs_hz``.

        Parameters
        ----------
        value
            True measured value [unit], shape ``(n,)`` or ``(n, k)`` (k sensors, one
            noise and bias draw each), uniformly sampled at ``fs_hz``.
        fs_hz
            Sample rate [Hz].
        rng
            Random generator (seeded by the caller).
        daq
            Quantiser of the DAQ channel; None for unquantised float32 volts.
        bias
            Zero offset [unit]; None draws one per sensor from ``N(0, bias_sigma)``.

        Returns
        -------
        Volts [V], float32, same shape as ``value``.
        """
        x = np.asarray(value, dtype=np.float64)
        squeeze = x.ndim == 1
        x2 = x.reshape(x.shape[0], -1)
        k = x2.shape[1]
        b0 = rng.normal(0.0, self.bias_sigma, size=k) if bias is None else np.full(k, bias)
        sigma = self.noise_density * np.sqrt(fs_hz / 2.0)  # one-sided density -> per sample
        noisy = x2 + b0 + (rng.normal(0.0, sigma, size=x2.shape) if sigma > 0 else 0.0)
        coeffs = self.lowpass(fs_hz)
        if coeffs is not None and x2.shape[0] > 0:
            b, a = coeffs
            zi = signal.lfilter_zi(b, a)[:, None] * noisy[0][None, :]  # start in steady state
            noisy, _ = signal.lfilter(b, a, noisy, axis=0, zi=zi)
        volts = self.to_volts(noisy)
        out = daq.quantise(volts) if daq is not None else volts.astype(np.float32)
        return out[:, 0] if squeeze else out
