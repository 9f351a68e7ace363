"""The simulated sensor readings as the recording streams the DAQ and the IMU write.

:meth:`fieldkit.sensors.SensorSet.simulate` returns arrays; :func:`sensor_streams` puts
them on the topics of the recording contract: ``/daq/analog`` (raw volts in blocks),
``/imu`` (``sensor_msgs/msg/Imu``) and ``/imu/mag`` (``sensor_msgs/msg/MagneticField``).
"""

from __future__ import annotations

from fieldkit.recording import schemas
from fieldkit.recording.model import AnalogStream, MessageStream, Stream
from fieldkit.sensors import SensorReadings

__all__ = ["sensor_streams"]


def sensor_streams(readings: SensorReadings) -> dict[str, Stream]:
    """The ``/daq/analog``, ``/imu`` and ``/imu/mag`` streams of one run's readings, by topic."""
    analog = AnalogStream(
        topic="/daq/analog",
        channels=readings.channels,
        sample_period_ns=readings.sample_period_ns,
        stamp_ns=readings.stamp_ns,
        log_time_ns=readings.log_time_ns,
        volts=readings.volts,
        block_starts=readings.block_starts,
        frame_id="daq",
    )
    imu = readings.imu
    imu_stream = MessageStream(
        topic="/imu",
        msgtype=schemas.IMU,
        log_time_ns=readings.imu_log_time_ns,
        stamp_ns=readings.imu_stamp_ns,
        fields={
            "orientation": imu.orientation,
            "angular_velocity": imu.angular_velocity,
            "linear_acceleration": imu.linear_acceleration,
        },
        frame_id="imu_link",
        units={"orientation": "1", "angular_velocity": "rad/s", "linear_acceleration": "m/s^2"},
    )
    mag_stream = MessageStream(
        topic="/imu/mag",
        msgtype=schemas.MAGNETIC_FIELD,
        log_time_ns=readings.imu_log_time_ns.copy(),
        stamp_ns=readings.imu_stamp_ns.copy(),
        fields={"magnetic_field": imu.magnetic_field},
        frame_id="imu_link",
        units={"magnetic_field": "T"},
    )
    return {analog.topic: analog, imu_stream.topic: imu_stream, mag_stream.topic: mag_stream}
