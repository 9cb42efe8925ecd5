"""The message classes an adapter builds: rclpy's generated classes or rosbags' dataclasses."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any


@dataclass(frozen=True)
class MessageTypes:
    """One namespace of message classes, so adapters build either kind with the same code."""

    Time: type
    Header: type
    Image: type
    CompressedImage: type
    CameraInfo: type
    RegionOfInterest: type
    JointState: type
    Float64MultiArray: type
    UInt8MultiArray: type
    MultiArrayLayout: type
    MultiArrayDimension: type
    String: type
    Int32: type
    Float32: type
    rosbags: bool


@lru_cache(maxsize=1)
def rclpy_types() -> MessageTypes:
    """The rclpy message classes (importing them does not start rclpy)."""
    from builtin_interfaces.msg import Time
    from sensor_msgs.msg import CameraInfo, CompressedImage, Image, JointState, RegionOfInterest
    from std_msgs.msg import (
        Float32,
        Float64MultiArray,
        Header,
        Int32,
        MultiArrayDimension,
        MultiArrayLayout,
        String,
        UInt8MultiArray,
    )

    return MessageTypes(
        Time=Time,
        Header=Header,
        Image=Image,
        CompressedImage=CompressedImage,
        CameraInfo=CameraInfo,
        RegionOfInterest=RegionOfInterest,
        JointState=JointState,
        Float64MultiArray=Float64MultiArray,
        UInt8MultiArray=UInt8MultiArray,
        MultiArrayLayout=MultiArrayLayout,
        MultiArrayDimension=MultiArrayDimension,
        String=String,
        Int32=Int32,
        Float32=Float32,
        rosbags=False,
    )


def rosbags_types(typestore: Any = None) -> MessageTypes:
    """The rosbags dataclasses of ``typestore`` (ROS 2 Jazzy by default)."""
    if typestore is None:
        typestore = default_typestore()
    t = typestore.types
    return MessageTypes(
        Time=t["builtin_interfaces/msg/Time"],
        Header=t["std_msgs/msg/Header"],
        Image=t["sensor_msgs/msg/Image"],
        CompressedImage=t["sensor_msgs/msg/CompressedImage"],
        CameraInfo=t["sensor_msgs/msg/CameraInfo"],
        RegionOfInterest=t["sensor_msgs/msg/RegionOfInterest"],
        JointState=t["sensor_msgs/msg/JointState"],
        Float64MultiArray=t["std_msgs/msg/Float64MultiArray"],
        UInt8MultiArray=t["std_msgs/msg/UInt8MultiArray"],
        MultiArrayLayout=t["std_msgs/msg/MultiArrayLayout"],
        MultiArrayDimension=t["std_msgs/msg/MultiArrayDimension"],
        String=t["std_msgs/msg/String"],
        Int32=t["std_msgs/msg/Int32"],
        Float32=t["std_msgs/msg/Float32"],
        rosbags=True,
    )


@lru_cache(maxsize=1)
def default_typestore() -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def make_header(types: MessageTypes, stamp_ns: int = 0, frame_id: str = "") -> Any:
    from msg_adapters.stamps import ns_to_stamp

    return types.Header(stamp=ns_to_stamp(stamp_ns, types.Time), frame_id=frame_id)
