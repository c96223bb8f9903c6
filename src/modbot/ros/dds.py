"""ROS 2 on the DDS wire: the standard messages as CycloneDDS IDL types, names, QoS, config.

A ROS 2 node (rmw_cyclonedds, the default middleware) publishes topic ``/joint_states`` as
DDS topic ``rt/joint_states`` of type ``sensor_msgs::msg::dds_::JointState_``, serialised
as XCDR1 with the fields of the ``.msg`` definition in order. The dataclasses below are
those definitions written as `cyclonedds.idl.IdlStruct`s, so a modbot process and a ROS 2
node understand each other without a ROS installation.

Discovery stays on this computer unless asked otherwise: `loopback_config` binds to
127.0.0.1 with multicast off and the local unicast peer only; `lan_config` lets DDS pick
an interface and use multicast, as a stock ROS 2 install does.

(No ``from __future__ import annotations`` here: cyclonedds reads the field annotations as
types at run time.)
"""


from dataclasses import dataclass, field

from cyclonedds.core import Policy, Qos
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import float64, int32, sequence, uint8, uint32
from cyclonedds.util import duration


def topic_name(ros_topic: str) -> str:
    """The DDS topic of a ROS 2 topic: ``/joint_states`` → ``rt/joint_states``."""
    return "rt" + ros_topic if ros_topic.startswith("/") else "rt/" + ros_topic


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Duration(IdlStruct, typename="builtin_interfaces::msg::dds_::Duration_"):
    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class String(IdlStruct, typename="std_msgs::msg::dds_::String_"):
    data: str = ""


@dataclass
class JointState(IdlStruct, typename="sensor_msgs::msg::dds_::JointState_"):
    header: Header = field(default_factory=Header)
    name: sequence[str] = field(default_factory=list)
    position: sequence[float64] = field(default_factory=list)
    velocity: sequence[float64] = field(default_factory=list)
    effort: sequence[float64] = field(default_factory=list)


@dataclass
class JointTrajectoryPoint(
    IdlStruct, typename="trajectory_msgs::msg::dds_::JointTrajectoryPoint_"
):
    positions: sequence[float64] = field(default_factory=list)
    velocities: sequence[float64] = field(default_factory=list)
    accelerations: sequence[float64] = field(default_factory=list)
    effort: sequence[float64] = field(default_factory=list)
    time_from_start: Duration = field(default_factory=Duration)


@dataclass
class JointTrajectory(IdlStruct, typename="trajectory_msgs::msg::dds_::JointTrajectory_"):
    header: Header = field(default_factory=Header)
    joint_names: sequence[str] = field(default_factory=list)
    points: sequence[JointTrajectoryPoint] = field(default_factory=list)


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0
    w: float64 = 1.0


@dataclass
class Transform(IdlStruct, typename="geometry_msgs::msg::dds_::Transform_"):
    translation: Vector3 = field(default_factory=Vector3)
    rotation: Quaternion = field(default_factory=Quaternion)


@dataclass
class TransformStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TransformStamped_"):
    header: Header = field(default_factory=Header)
    child_frame_id: str = ""
    transform: Transform = field(default_factory=Transform)


@dataclass
class TFMessage(IdlStruct, typename="tf2_msgs::msg::dds_::TFMessage_"):
    transforms: sequence[TransformStamped] = field(default_factory=list)


@dataclass
class Log(IdlStruct, typename="rcl_interfaces::msg::dds_::Log_"):
    stamp: Time = field(default_factory=Time)
    level: uint8 = 0
    name: str = ""
    msg: str = ""
    file: str = ""
    function: str = ""
    line: uint32 = 0


#: What ``rclcpp`` offers by default for a stream (reliable, volatile, keep last 10).
STREAM_QOS = Qos(
    Policy.Reliability.Reliable(duration(milliseconds=100)),
    Policy.Durability.Volatile,
    Policy.History.KeepLast(10),
)
#: Latched, as robot_state_publisher offers /robot_description: a late joiner gets it.
LATCHED_QOS = Qos(
    Policy.Reliability.Reliable(duration(milliseconds=100)),
    Policy.Durability.TransientLocal,
    Policy.History.KeepLast(1),
)


def loopback_config(domain_id: int) -> str:
    """CycloneDDS configuration: 127.0.0.1 only, no multicast, the local unicast peer."""
    return (
        f'<CycloneDDS><Domain id="{domain_id}"><General>'
        '<Interfaces><NetworkInterface address="127.0.0.1"/></Interfaces>'
        "<AllowMulticast>false</AllowMulticast></General>"
        "<Discovery><ParticipantIndex>auto</ParticipantIndex>"
        "<MaxAutoParticipantIndex>60</MaxAutoParticipantIndex>"
        '<Peers><Peer address="127.0.0.1"/></Peers></Discovery>'
        "</Domain></CycloneDDS>"
    )


def lan_config(domain_id: int) -> str:
    """CycloneDDS configuration as a stock ROS 2 install has it: automatic interface, SPDP
    multicast (only on an explicit ``--lan``)."""
    return f'<CycloneDDS><Domain id="{domain_id}"></Domain></CycloneDDS>'
