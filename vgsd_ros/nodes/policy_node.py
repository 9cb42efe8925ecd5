"""policy_node: commands the robot with the skill policy, for the skill last received on ``skill``."""

from __future__ import annotations

from collections import deque

import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from msg_adapters import array_to_float64_multiarray, rclpy_types
from vgsd_ros.nodes.common import reliable_qos, spin_node
from vgsd_ros.nodes.skill_node import SkillNode


class PolicyNode(SkillNode):
    def __init__(self) -> None:
        super().__init__("policy_node")
        self.explore = bool(self.declare_parameter("explore", False).value)
        self.types = rclpy_types()
        self.command_pub = self.create_publisher(Float64MultiArray, "commands", reliable_qos())
        # the recent states, for an actor that reads them (actor_history); a new episode starts afresh
        self.history: deque = deque(maxlen=self.agent.policy_history)
        self.create_subscription(JointState, "joint_states", self.on_joint_state, reliable_qos())
        self.create_subscription(String, "episode", lambda _: self.history.clear(), reliable_qos())

    def on_joint_state(self, msg: JointState) -> None:
        obs = self.observation(msg)
        if obs is None:
            return
        if self.history.maxlen != self.agent.policy_history:  # a reloaded checkpoint may read more or fewer
            self.history = deque(self.history, maxlen=self.agent.policy_history)
        self.history.append(obs)
        action = self.agent.act(np.stack(self.history), self.skill, explore=self.explore)
        self.command_pub.publish(array_to_float64_multiarray(action, self.types))


def main(args: list[str] | None = None) -> None:
    spin_node(PolicyNode, args)


if __name__ == "__main__":
    main()
