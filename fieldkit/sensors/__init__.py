"""Sensor models of the field-test platform (Table 5) and their calibration.

Transfer functions both ways: engineering units to volts for simulation
(:meth:`AnalogSensor.simulate`, :meth:`SensorSet.simulate`, which returns arrays;
:mod:`fieldkit.campaign.daq` makes them recording streams), volts to SI units for ingest
(:meth:`AnalogSensor.from_volts`, :class:`Calibration`).
"""

from fieldkit.sensors.analog import G_MPS2, AnalogSensor, DaqSpec
from fieldkit.sensors.calibration import Calibration, ChannelCalibration
from fieldkit.sensors.imu import N100_MINI, ImuAxisSpec, ImuReadings, ImuSpec, simulate_imu
from fieldkit.sensors.sensorset import (
    ANALOG_CHANNELS,
    PRESETS,
    SensorReadings,
    SensorSet,
    SensorTruth,
    sensor_set,
)

__all__ = [
    "ANALOG_CHANNELS",
    "G_MPS2",
    "N100_MINI",
    "PRESETS",
    "AnalogSensor",
    "Calibration",
    "ChannelCalibration",
    "DaqSpec",
    "ImuAxisSpec",
    "ImuReadings",
    "ImuSpec",
    "SensorReadings",
    "SensorSet",
    "SensorTruth",
    "sensor_set",
    "simulate_imu",
]
