"""policy_node: commands the robot with the skill policy, for the skill last received on ``skill``."""

from __future__ import annotations

from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from msg_adapters import array_to_float64_multiarray, rclpy_types
from vgsd_ros.nodes.common import reliable_qos, spin_node
from vgsd_ros.nodes.skill_node import SkillNode


class PolicyNode(SkillNode):
    def __init__(self) -> None:
        super().__init__("policy_node")
        self.explore = bool(self.declare_parameter("explore", False).value)
        self.types = rclpy_types()
        self.command_pub = self.create_publisher(Float64MultiArray, "commands", reliable_qos())
        self.keep_recent_states()  # for an actor that reads the last k states (actor_history)
        self.create_subscription(JointState, "joint_states", self.on_joint_state, reliable_qos())

    def on_joint_state(self, msg: JointState) -> None:
        obs = self.observation(msg)
        if obs is None:
            return
        recent = self.remember(obs, self.agent.act_history)
        action = self.agent.act(recent, self.skill, explore=self.explore)
        self.command_pub.publish(array_to_float64_multiarray(action, self.types))


def main(args: list[str] | None = None) -> None:
    spin_node(PolicyNode, args)


if __name__ == "__main__":
    main()
