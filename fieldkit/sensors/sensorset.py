"""The sprayer's sensor set (Table 5) as one object: calibration and simulation.

:data:`PRESETS` ``["table5"]`` is the field-test platform of Fig. 13: four strut-top
accelerometers (+-5 g, 1-5 V), four displacement sensors (0-1000 mm, 0-5 V), four oil
pressure sensors (0-30 MPa, 0-5 V), the proportional valve commands (0-24 V) and the
N100 MINI body IMU. Ranges and spans are Table 5's; noise, bias and bandwidth are
assumptions (see each entry).

``SensorSet.simulate(truth, seed=...)`` turns the true signals of a simulated run into what
the DAQ and the IMU would record, as arrays (:class:`SensorReadings`: volts [V], stamps and
log times [ns], the IMU outputs); :func:`fieldkit.campaign.daq.sensor_streams` puts them on
the recording's ``/daq/analog``, ``/imu`` and ``/imu/mag`` topics.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from fieldkit.core.errors import ParameterError, unknown_name
from fieldkit.core.signals import CORNERS
from fieldkit.sensors.analog import G_MPS2, AnalogSensor, DaqSpec
from fieldkit.sensors.calibration import Calibration
from fieldkit.sensors.imu import (
    N100_MINI,
    ImuReadings,
    ImuSpec,
    quat_from_rpy,
    rotate_to_body,
    simulate_imu,
)

ACC_CHANNELS = tuple(f"acc_{c}" for c in CORNERS)
DISP_CHANNELS = tuple(f"disp_{c}" for c in CORNERS)
PRESS_CHANNELS = tuple(f"press_{c}" for c in CORNERS)
ANALOG_CHANNELS: tuple[str, ...] = ACC_CHANNELS + DISP_CHANNELS + PRESS_CHANNELS
"""Column order of the ``/daq/analog`` blocks."""

STRUT_ACCELEROMETER = AnalogSensor(
    kind="accelerometer",
    unit="m/s^2",
    range_lo=-5 * G_MPS2,
    range_hi=5 * G_MPS2,
    volts_lo=1.0,
    volts_hi=5.0,  # Table 5: +-5 g, DC24 V, output 1-5 V
    noise_density=300e-6 * G_MPS2,  # assumed: 300 ug/sqrt(Hz), industrial MEMS
    bias_sigma=0.01 * G_MPS2,  # assumed: 10 mg zero-g offset per run
    bandwidth_hz=100.0,  # assumed: 100 Hz, 2nd order
    filter_order=2,
    model="Zesain, +-5 g, 1-5 V",
)
DISPLACEMENT_SENSOR = AnalogSensor(
    kind="displacement",
    unit="m",
    range_lo=0.0,
    range_hi=1.0,
    volts_lo=0.0,
    volts_hi=5.0,  # Table 5: 0-1000 mm, 24 V supply, 0-5 V
    noise_density=5e-5,  # assumed: 0.05 mm/sqrt(Hz)
    bias_sigma=1e-3,  # assumed: 1 mm mounting / zero offset per run
    bandwidth_hz=50.0,  # assumed: 50 Hz, 1st order
    filter_order=1,
    model="Milont, 0-1000 mm, 0-5 V",
)
PRESSURE_SENSOR = AnalogSensor(
    kind="pressure",
    unit="Pa",
    range_lo=0.0,
    range_hi=30e6,
    volts_lo=0.0,
    volts_hi=5.0,  # Table 5: 0-30 MPa, 24 V supply, 0-5 V
    noise_density=1e3,  # assumed: 1 kPa/sqrt(Hz)
    bias_sigma=30e3,  # assumed: 0.1 % FS zero offset
    bandwidth_hz=200.0,  # assumed: 200 Hz, 1st order (about 1 ms response)
    filter_order=1,
    model="Asmik, 0-30 MPa, 0-5 V",
)
VALVE_COMMAND = AnalogSensor(
    kind="valve_command",
    unit="V",
    range_lo=0.0,
    range_hi=24.0,
    volts_lo=0.0,
    volts_hi=24.0,  # Table 5: proportional valve group, 0-24 V (250 bar, 60 L/min)
    model="Doylepacific proportional valve group, 0-24 V",
)
"""The valve command as the controller writes it: gain 1, saturated at 0 and 24 V,
quantised by the valve driver's DAC (:data:`VALVE_DAC`); no noise, no filter (the valve's
own dynamics are the plant's actuator model)."""

DAQ = DaqSpec()
"""The DAQ of :class:`~fieldkit.sensors.analog.DaqSpec`'s defaults (16 bit, +-10 V, 1 kHz)."""

VALVE_DAC = DaqSpec(adc_bits=12, range_lo_v=0.0, range_hi_v=24.0, sample_rate_hz=1000.0)
"""Assumed valve-driver DAC: 12 bits over 0-24 V (5.9 mV per step)."""


@dataclass
class SensorTruth:
    """True signals of a simulated run, uniformly sampled at ``fs_hz``.

    Signs follow :mod:`fieldkit.core.signals`; corners FL, FR, RL, RR.
    """

    fs_hz: float
    """Sample rate [Hz] (the DAQ rate, 1 kHz in the recording contract)."""
    body_acc: NDArray[np.float64]
    """Vertical acceleration of the centre of mass, gravity excluded [m/s^2], (n,)."""
    pitch: NDArray[np.float64]
    """Pitch angle [rad], (n,)."""
    roll: NDArray[np.float64]
    """Roll angle [rad], (n,)."""
    pitch_rate: NDArray[np.float64]
    """Pitch rate [rad/s], (n,)."""
    roll_rate: NDArray[np.float64]
    """Roll rate [rad/s], (n,)."""
    corner_acc: NDArray[np.float64]
    """Vertical acceleration of the strut tops, gravity excluded [m/s^2], (n, 4)."""
    defl: NDArray[np.float64]
    """Strut deflection from static equilibrium, positive in extension [m], (n, 4)."""
    pressure: NDArray[np.float64]
    """Rodless-chamber pressures [Pa], (n, 4)."""
    heading_rad: float = 0.0
    """Heading in ENU (0 = driving east) [rad]."""
    forward_acc: NDArray[np.float64] | None = None
    """Longitudinal acceleration [m/s^2], (n,); None for constant speed."""

    def __post_init__(self) -> None:
        n = self.body_acc.shape[0]
        for name in ("pitch", "roll", "pitch_rate", "roll_rate"):
            if getattr(self, name).shape != (n,):
                raise ParameterError(f"SensorTruth.{name} must have shape ({n},)")
        for name in ("corner_acc", "defl", "pressure"):
            if getattr(self, name).shape != (n, 4):
                raise ParameterError(f"SensorTruth.{name} must have shape ({n}, 4)")

    def __len__(self) -> int:
        return int(self.body_acc.shape[0])


@dataclass
class SensorReadings:
    """What the DAQ and the IMU recorded in one simulated run, as arrays.

    The analog part is what ``/daq/analog`` carries (volts in :data:`ANALOG_CHANNELS` order,
    per-sample DAQ stamps and log times, block starts); the IMU part is what ``/imu`` and
    ``/imu/mag`` carry. :func:`fieldkit.campaign.daq.sensor_streams` turns it into
    recording streams.
    """

    sample_period_ns: int
    """DAQ sample period [ns]."""
    stamp_ns: NDArray[np.int64]
    """DAQ time of each analog sample [ns], (n,)."""
    log_time_ns: NDArray[np.int64]
    """Log time of each analog sample (its block's log time plus its offset) [ns], (n,)."""
    volts: NDArray[np.float32]
    """Raw analog volts [V], (n, len(channels))."""
    block_starts: NDArray[np.int64]
    """Index of the first sample of each DAQ block."""
    imu: ImuReadings
    """The IMU outputs at its output rate."""
    imu_stamp_ns: NDArray[np.int64]
    """Stamp of each IMU output [ns]."""
    imu_log_time_ns: NDArray[np.int64]
    """Log time of each IMU output [ns]."""
    channels: tuple[str, ...] = ANALOG_CHANNELS
    """Names of the columns of :attr:`volts`."""
    bias: dict[str, NDArray[np.float64]] = field(default_factory=dict)
    """The biases drawn (true values, for tests; ingest never sees them)."""

    def channel(self, name: str) -> NDArray[np.float32]:
        """Volts of one analog channel [V]."""
        if name not in self.channels:
            raise unknown_name("analog channel", name, list(self.channels))
        return self.volts[:, self.channels.index(name)]


@dataclass(frozen=True)
class SensorSet:
    """Sensors of one sprayer, their DAQ and the body IMU."""

    name: str
    accelerometer: AnalogSensor
    displacement: AnalogSensor
    pressure: AnalogSensor
    valve: AnalogSensor
    imu: ImuSpec
    daq: DaqSpec = DAQ
    valve_dac: DaqSpec = VALVE_DAC
    displacement_static_m: float = 0.5
    """Displacement-sensor reading at static equilibrium [m] (assumed: mid-stroke)."""
    block_size: int = 10
    """DAQ samples per ``/daq/analog`` block (10 ms at 1 kHz, the recording contract)."""
    log_latency_ns: int = 1_000_000
    """Delay from a block's last sample (IMU: from the sample) to its log time [ns]."""

    def sensor_of(self, channel: str) -> AnalogSensor:
        """The sensor behind an analog channel name."""
        kinds = {
            "acc": self.accelerometer,
            "disp": self.displacement,
            "press": self.pressure,
            "lift": self.valve,
            "drop": self.valve,
        }
        prefix = channel.split("_", 1)[0]
        if prefix not in kinds:
            raise unknown_name("analog channel prefix", prefix, list(kinds))
        return kinds[prefix]

    def calibration(self) -> Calibration:
        """The calibration of every analog channel (what the recording carries)."""
        chans = [self.sensor_of(c).calibration(c, self.daq) for c in ANALOG_CHANNELS]
        chans += [
            self.valve.calibration(f"{k}_{c}", self.valve_dac)
            for k in ("lift", "drop")
            for c in CORNERS
        ]
        return Calibration(
            tuple(chans),
            sensor_set=self.name,
            notes={
                "daq": f"{self.daq.adc_bits} bit, {self.daq.range_lo_v}..{self.daq.range_hi_v} V, "
                f"{self.daq.sample_rate_hz} Hz"
            },
        )

    def command_volts(self, command_v: NDArray[np.float64]) -> NDArray[np.float32]:
        """Valve command voltages as the driver outputs them: saturated, DAC-quantised [V]."""
        return self.valve_dac.quantise(self.valve.to_volts(command_v))

    def simulate(self, truth: SensorTruth, *, seed: int, t0_ns: int = 0) -> SensorReadings:
        """Simulate every sensor of the set for one run.

        Parameters
        ----------
        truth
            True signals at the DAQ rate.
        seed
            Seed of the run's noise and biases (same seed, same volts).
        t0_ns
            DAQ time of the first sample [ns since the Unix epoch].
        """
        if abs(truth.fs_hz - self.daq.sample_rate_hz) > 1e-9:
            raise ParameterError(
                f"truth sampled at {truth.fs_hz} Hz, but the DAQ samples at "
                f"{self.daq.sample_rate_hz} Hz"
            )
        rng = np.random.default_rng(seed)
        fs = truth.fs_hz
        tilt = np.cos(truth.pitch) * np.cos(truth.roll)
        acc_true = truth.corner_acc + G_MPS2 * tilt[:, None]  # sensing axis along the strut
        disp_true = self.displacement_static_m + truth.defl
        volts = np.concatenate(
            [
                self.accelerometer.simulate(acc_true, fs, rng, self.daq),
                self.displacement.simulate(disp_true, fs, rng, self.daq),
                self.pressure.simulate(truth.pressure, fs, rng, self.daq),
            ],
            axis=1,
        )
        n = len(truth)
        period_ns = round(1e9 / fs)
        stamp = t0_ns + np.arange(n, dtype=np.int64) * period_ns
        starts = np.arange(0, n, self.block_size, dtype=np.int64)
        block_last = np.minimum(starts + self.block_size, n) - 1
        block_log = stamp[block_last] + period_ns + self.log_latency_ns
        offset_in_block = np.arange(n, dtype=np.int64) - np.repeat(
            starts, np.diff(np.append(starts, n))
        )
        log = np.repeat(block_log, np.diff(np.append(starts, n))) + offset_in_block * period_ns
        imu = self._simulate_imu(truth, rng)
        istamp = stamp[imu.index]
        return SensorReadings(
            sample_period_ns=period_ns,
            stamp_ns=stamp,
            log_time_ns=log,
            volts=volts,
            block_starts=starts,
            imu=imu,
            imu_stamp_ns=istamp,
            imu_log_time_ns=istamp + self.log_latency_ns,
            bias=dict(imu.bias),
        )

    def _simulate_imu(self, truth: SensorTruth, rng: np.random.Generator) -> ImuReadings:
        yaw = np.full(len(truth), truth.heading_rad)
        q = quat_from_rpy(truth.roll, truth.pitch, yaw)
        fwd = truth.forward_acc if truth.forward_acc is not None else np.zeros(len(truth))
        # World-frame specific force a + g z_up; the body's horizontal position only moves
        # forward along the heading.
        f_world = np.stack(
            [
                fwd * np.cos(truth.heading_rad),
                fwd * np.sin(truth.heading_rad),
                truth.body_acc + G_MPS2,
            ],
            axis=1,
        )
        f_body = rotate_to_body(q, f_world)
        # Body rates from Euler rates (ZYX, constant yaw): w = (roll', pitch' cos r, -pitch' sin r)
        omega = np.stack(
            [
                truth.roll_rate,
                truth.pitch_rate * np.cos(truth.roll),
                -truth.pitch_rate * np.sin(truth.roll),
            ],
            axis=1,
        )
        return simulate_imu(self.imu, truth.fs_hz, f_body, omega, q, rng)


PRESETS: dict[str, SensorSet] = {
    "table5": SensorSet(
        name="table5",
        accelerometer=STRUT_ACCELEROMETER,
        displacement=DISPLACEMENT_SENSOR,
        pressure=PRESSURE_SENSOR,
        valve=VALVE_COMMAND,
        imu=N100_MINI,
    )
}
"""Named sensor sets."""


def sensor_set(name: str = "table5") -> SensorSet:
    """Look a sensor set up by name (error lists the valid names)."""
    if name not in PRESETS:
        raise unknown_name("sensor set", name, list(PRESETS))
    return PRESETS[name]
