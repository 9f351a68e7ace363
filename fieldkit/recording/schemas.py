"""ROS 2 message definitions a fieldkit recording uses, and the typestores that know them.

The standard types (``sensor_msgs/msg/Imu``, ``sensor_msgs/msg/MagneticField``,
``geometry_msgs/msg/TwistStamped``, ``sensor_msgs/msg/NavSatFix``,
``sensor_msgs/msg/Temperature``) come from rosbags' ROS 2 Humble store. fieldkit adds three
types in the ``fieldkit_msgs`` package; their definitions below are embedded verbatim
(with their dependencies) in every MCAP and bag fieldkit writes, so the mcap tools, rosbags
and Foxglove decode the files without fieldkit installed.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from functools import cache

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from fieldkit.core.errors import RecordingError

ANALOG_BLOCK = "fieldkit_msgs/msg/AnalogBlock"
"""Batched raw DAQ volts: one message carries ``n_samples x n_channels`` samples."""
VALVE_COMMAND = "fieldkit_msgs/msg/ValveCommand"
"""Proportional valve command voltages of the four struts."""
CONTROLLER_STATE = "fieldkit_msgs/msg/ControllerState"
"""Controller internals: expansion factors, mode, free diagnostic slots."""

IMU = "sensor_msgs/msg/Imu"
MAGNETIC_FIELD = "sensor_msgs/msg/MagneticField"
TWIST_STAMPED = "geometry_msgs/msg/TwistStamped"
NAV_SAT_FIX = "sensor_msgs/msg/NavSatFix"
TEMPERATURE = "sensor_msgs/msg/Temperature"

ANALOG_BLOCK_MSG = """\
# A block of raw DAQ samples, n_samples x n_channels, sample-major.
# header.stamp is the DAQ time of the block's first sample; sample k of the block was
# taken at header.stamp + k * sample_period_ns.
std_msgs/Header header
uint64 sample_period_ns    # time between two samples of one channel [ns]
string[] channel_names     # column names, e.g. acc_fl, disp_fl, press_fl
float32[] volts            # raw volts [V]: volts[k * n_channels + j] is sample k of channel j
"""

VALVE_COMMAND_MSG = """\
# Proportional valve command voltages, corners in the order FL, FR, RL, RR.
std_msgs/Header header
float32[4] lift_v          # proportional lift valve command [V], 0..24 V
float32[4] drop_v          # proportional drop valve command [V], 0..24 V
"""

CONTROLLER_STATE_MSG = """\
# Controller internals at one control tick.
std_msgs/Header header
float32 alpha1             # input expansion factor alpha_1 (variable universe) [-]
float32 alpha2             # input expansion factor alpha_2 [-]
float32 beta               # output expansion factor beta [-]
uint8 mode                 # 0 = off / passive, 1 = active
float32[] diagnostics      # the controller's own diagnostic slots (meaning per controller)
"""

CUSTOM_TYPES: dict[str, str] = {
    ANALOG_BLOCK: ANALOG_BLOCK_MSG,
    VALVE_COMMAND: VALVE_COMMAND_MSG,
    CONTROLLER_STATE: CONTROLLER_STATE_MSG,
}
"""fieldkit's own message types, name -> ros2msg definition."""


def _register(store: Typestore) -> Typestore:
    for name, text in CUSTOM_TYPES.items():
        store.register(get_types_from_msg(text, name))
    return store


@cache
def ros2_typestore() -> Typestore:
    """The ROS 2 (Humble) typestore with fieldkit's types registered (built once)."""
    return _register(get_typestore(Stores.ROS2_HUMBLE))


@cache
def ros1_typestore() -> Typestore:
    """The ROS 1 (Noetic) typestore with fieldkit's types registered (built once)."""
    return _register(get_typestore(Stores.ROS1_NOETIC))


@cache
def ros2_msgdef(msgtype: str) -> str:
    """The ``ros2msg`` schema text of ``msgtype`` with its dependencies, as MCAP embeds it.

    Raises
    ------
    RecordingError
        If the type is unknown to the ROS 2 typestore.
    """
    store = ros2_typestore()
    if msgtype not in store.fielddefs:
        raise RecordingError(
            f"message type {msgtype!r} is unknown to fieldkit's ROS 2 typestore; "
            "register it or map the topic with a channel map"
        )
    text, _ = store.generate_msgdef(msgtype, ros_version=2)
    return text


def register_schema(store: Typestore, msgtype: str, text: str) -> None:
    """Register a schema read from a file (``ros2msg`` text with dependencies) in ``store``.

    Types already known are kept; new ones are added. Used for foreign recordings whose
    types fieldkit does not ship.

    Raises
    ------
    RecordingError
        If the text cannot be parsed as a ``ros2msg`` definition.
    """
    if msgtype in store.fielddefs:
        return
    try:
        types = get_types_from_msg(text, msgtype)
        # Dependencies follow '=====' separators with a 'MSG: pkg/Name' line each.
        for part in text.split("=" * 80)[1:]:
            lines = part.strip().splitlines()
            if lines and lines[0].startswith("MSG: "):
                dep = lines[0][5:].strip()
                if "/msg/" not in dep:
                    pkg, _, nm = dep.partition("/")
                    dep = f"{pkg}/msg/{nm}"
                if dep not in store.fielddefs:
                    types.update(get_types_from_msg("\n".join(lines[1:]), dep))
        store.register(types)
    except Exception as err:  # rosbags raises several parser error types
        raise RecordingError(
            f"cannot parse the embedded schema of {msgtype!r}: {err}; "
            "the file's schema record is damaged or not ros2msg"
        ) from err


def typestore_for(
    ros1: bool,
    types: Iterable[tuple[str, str | None, Sequence[str]]],
    problem: Callable[[str, str], None],
) -> Typestore:
    """The typestore a file's messages decode with.

    ``types`` holds, per message type of the file, its name, the schema text the file
    carries (None: none) and the topics using it. The shared store is returned when it knows
    every type; else a fresh store (the shared one stays clean) with the file's unknown
    types registered from their text. ``problem(topic, what)`` is called on every topic of
    a type that cannot be registered.
    """
    shared = ros1_typestore() if ros1 else ros2_typestore()
    unknown = [t for t in types if t[0] not in shared.fielddefs]
    if not unknown:
        return shared
    fresh = _register(get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE))
    for msgtype, text, topics in unknown:
        if text is None:
            what = f"unknown schema {msgtype!r}"
        else:
            try:
                register_schema(fresh, msgtype, text)
                continue
            except RecordingError as err:
                what = f"unknown schema {msgtype!r}: {err}"
        for topic in topics:
            problem(topic, what)
    return fresh
