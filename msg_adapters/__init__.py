"""ROS message ⇄ numpy conversions for rclpy messages and rosbags dataclasses alike.

Never imports rclpy: the same functions serve nodes, bag ingestion and bag writing.
"""

from msg_adapters.arrays import (
    JointSelector,
    array_to_float64_multiarray,
    array_to_joint_state,
    float64_multiarray_to_array,
    joint_state_to_array,
)
from msg_adapters.camera_info import (
    camera_info_from_intrinsics,
    camera_info_to_intrinsics,
    intrinsics_from_fovy,
)
from msg_adapters.image import (
    any_image_to_array,
    array_to_compressed,
    array_to_image,
    compressed_to_array,
    image_to_array,
)
from msg_adapters.stamps import ns_to_stamp, stamp_to_ns, stamp_to_sec
from msg_adapters.types import MessageTypes, make_header, rclpy_types, rosbags_types
from msg_adapters.weights import WEIGHTS_FORMAT, weights_from_msg, weights_spec, weights_to_msg

__all__ = [
    "WEIGHTS_FORMAT",
    "JointSelector",
    "MessageTypes",
    "any_image_to_array",
    "array_to_compressed",
    "array_to_float64_multiarray",
    "array_to_image",
    "array_to_joint_state",
    "camera_info_from_intrinsics",
    "camera_info_to_intrinsics",
    "compressed_to_array",
    "float64_multiarray_to_array",
    "image_to_array",
    "intrinsics_from_fovy",
    "joint_state_to_array",
    "make_header",
    "ns_to_stamp",
    "rclpy_types",
    "rosbags_types",
    "stamp_to_ns",
    "stamp_to_sec",
    "weights_from_msg",
    "weights_spec",
    "weights_to_msg",
]
