"""A stand-in for a ros2_control robot, for the graph tests: a joint state broadcaster at
``rate_hz`` (200) and a forward velocity controller on ``velocity_controller/commands``
(``std_msgs/Float64MultiArray``, one speed per joint of ``joints``, in that order), its joints
integrating the last command, which it drops after ``command_timeout_s`` as a driver does; walls
at ±1. ``~/reset`` puts every joint at 0 and marks a new ``episode``.

    python test/nodes/standin_arm.py --ros-args -p joints:="[root_y, root_x]"
"""

import os
import time

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger


class StandinArm(Node):
    def __init__(self) -> None:
        super().__init__("standin_arm")
        self.joints = list(self.declare_parameter("joints", ["root_x", "root_y"]).value)
        self.rate_hz = float(self.declare_parameter("rate_hz", 200.0).value)
        self.timeout_s = float(self.declare_parameter("command_timeout_s", 0.3).value)
        self.position = np.zeros(len(self.joints))
        self.speed = np.zeros(len(self.joints))
        self.commanded_at = 0.0
        self.state_pub = self.create_publisher(JointState, "joint_states", 10)
        self.episode_pub = self.create_publisher(String, "episode", 10)
        self.create_subscription(Float64MultiArray, "velocity_controller/commands", self.on_command, 10)
        self.create_service(Trigger, "~/reset", self.on_reset)
        self.last = time.monotonic()
        self.create_timer(1.0 / self.rate_hz, self.tick)

    def on_command(self, msg: Float64MultiArray) -> None:
        if len(msg.data) == len(self.joints):
            self.speed = np.asarray(msg.data, dtype=float)
            self.commanded_at = time.monotonic()

    def tick(self) -> None:
        now = time.monotonic()
        speed = self.speed if now - self.commanded_at < self.timeout_s else 0.0
        self.position = np.clip(self.position + speed * (now - self.last), -1.0, 1.0)
        self.last = now
        msg = JointState(name=self.joints, position=self.position.tolist())
        msg.header.stamp = self.get_clock().now().to_msg()
        self.state_pub.publish(msg)

    def on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self.position = np.zeros(len(self.joints))
        self.speed = np.zeros(len(self.joints))
        self.episode_pub.publish(String(data="reset"))
        response.success = True
        return response


def main() -> None:
    assert os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE"), "ROS_AUTOMATIC_DISCOVERY_RANGE must be set"
    rclpy.init()
    node = StandinArm()
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == "__main__":
    main()
