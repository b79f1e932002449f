"""Topic names, message types and versions of PX4's uXRCE-DDS bridge (pure naming, no DDS).

As ROS 2 sees the bridge (``docs/facts.md``, PX4 v1.15 over uXRCE-DDS): topic ``rt`` + optional
namespace + ``/fmu/out/NAME`` (PX4 publishes) or ``/fmu/in/NAME`` (PX4 subscribes), type name
``px4_msgs::msg::dds_::Name_``. From PX4 v1.16 a message with ``MESSAGE_VERSION = N > 0`` has the
topic ``NAME_vN``; the version comes from the vendored ``.msg`` files of that release, so the
table below is the only place a new release is added.
"""

from __future__ import annotations

from dataclasses import dataclass

from flight.errors import ConfigError
from flight.link.dds.msgdefs import MsgDef, load_msg

PX4_VERSIONS: dict[str, str] = {"1.15": "v1_15", "1.16": "v1_16"}
"""``--px4-version`` -> folder of vendored ``.msg`` files (``flight/link/dds/msg/README.md``)."""
DEFAULT_PX4_VERSION = "1.15"


@dataclass(frozen=True, slots=True)
class TopicSpec:
    """One bridge topic: its base name, message, and which way it flows (``out``: from PX4)."""

    name: str
    msg: str
    direction: str


TOPICS: tuple[TopicSpec, ...] = (
    TopicSpec("vehicle_odometry", "VehicleOdometry", "out"),
    TopicSpec("vehicle_status", "VehicleStatus", "out"),
    TopicSpec("vehicle_attitude", "VehicleAttitude", "out"),
    TopicSpec("vehicle_local_position", "VehicleLocalPosition", "out"),
    TopicSpec("battery_status", "BatteryStatus", "out"),
    TopicSpec("vehicle_command_ack", "VehicleCommandAck", "out"),
    TopicSpec("offboard_control_mode", "OffboardControlMode", "in"),
    TopicSpec("vehicle_thrust_setpoint", "VehicleThrustSetpoint", "in"),
    TopicSpec("vehicle_torque_setpoint", "VehicleTorqueSetpoint", "in"),
    TopicSpec("actuator_motors", "ActuatorMotors", "in"),
    TopicSpec("vehicle_command", "VehicleCommand", "in"),
)
TOPIC_BY_NAME = {t.name: t for t in TOPICS}
MESSAGES = tuple(sorted({t.msg for t in TOPICS}))

OUT_RATES_HZ: dict[str, float] = {
    "vehicle_odometry": 100.0,
    "vehicle_attitude": 50.0,
    "vehicle_local_position": 50.0,
    "vehicle_status": 5.0,
    "battery_status": 1.0,
}
"""Rates PX4's bridge publishes at (the ``rate_limit`` of PX4's ``dds_topics.yaml``); the link
check compares what it sees against them."""


def version_dir(px4_version: str) -> str:
    """Folder of the vendored definitions of ``px4_version`` (``1.15`` or ``1.16``)."""
    try:
        return PX4_VERSIONS[px4_version]
    except KeyError:
        raise ConfigError(
            f"PX4 version {px4_version!r}: expected one of {', '.join(PX4_VERSIONS)}"
        ) from None


def message_def(msg: str, px4_version: str = DEFAULT_PX4_VERSION) -> MsgDef:
    return load_msg(version_dir(px4_version), msg)


def normalize_namespace(namespace: str) -> str:
    """``px4_1``, ``/px4_1`` or ``/px4_1/`` -> ``/px4_1``; empty stays empty."""
    ns = namespace.strip().strip("/")
    if ns and not all(part.replace("_", "").isalnum() for part in ns.split("/")):
        raise ConfigError(
            f"DDS namespace {namespace!r}: expected names of letters, digits and '_' "
            "separated by '/' (e.g. /px4_1)"
        )
    return f"/{ns}" if ns else ""


def ros_topic(name: str, px4_version: str = DEFAULT_PX4_VERSION, namespace: str = "") -> str:
    """The ROS 2 topic name, e.g. ``/px4_1/fmu/out/vehicle_status_v1``."""
    spec = TOPIC_BY_NAME[name]
    version = message_def(spec.msg, px4_version).message_version
    suffix = f"_v{version}" if version > 0 else ""
    return f"{normalize_namespace(namespace)}/fmu/{spec.direction}/{name}{suffix}"


def dds_topic(name: str, px4_version: str = DEFAULT_PX4_VERSION, namespace: str = "") -> str:
    """The DDS topic name ROS 2 uses for it (``rt`` + the ROS name)."""
    return "rt" + ros_topic(name, px4_version, namespace)


def dds_type_name(msg: str) -> str:
    """The DDS type name of a px4_msgs message as ROS 2 registers it."""
    return f"px4_msgs::msg::dds_::{msg}_"
