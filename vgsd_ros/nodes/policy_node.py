"""policy_node: commands the robot with the skill policy, for the skill last received on ``skill``.

The policy is one forward pass of the skill-conditioned actor. Each state is answered with a
command; a command published later than ``control_period_s`` after its state was (the DDS source
timestamp) is counted late, and late answers are logged, throttled, with the counts.
"""

from __future__ import annotations

import time

from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from msg_adapters import array_to_float64_multiarray, rclpy_types
from vgsd_ros.envs import control_period_of
from vgsd_ros.nodes.common import reliable_qos, spin_node
from vgsd_ros.nodes.skill_node import SkillNode

LATE_LOG_PERIOD_S = 5.0


class PolicyNode(SkillNode):
    def __init__(self) -> None:
        super().__init__("policy_node")
        self.explore = bool(self.declare_parameter("explore", False).value)
        period = float(self.declare_parameter("control_period_s", control_period_of(self.agent.cfg.env)).value)
        if not period > 0:
            raise SystemExit(f"policy_node: control_period_s must be > 0, got {period}")
        self.period_ns = int(period * 1e9)
        self.answered = 0
        self.late = 0
        self.types = rclpy_types()
        self.command_pub = self.create_publisher(Float64MultiArray, "commands", reliable_qos())
        self.keep_recent_states()  # for an actor that reads the last k states (actor_history)
        self.create_subscription(JointState, "joint_states", self.on_joint_state, reliable_qos())

    def on_joint_state(self, msg: JointState, info: dict) -> None:
        obs = self.observation(msg)
        if obs is None:
            return
        recent = self.remember(obs, self.agent.act_history)
        action = self.agent.act(recent, self.skill, explore=self.explore)
        self.command_pub.publish(array_to_float64_multiarray(action, self.types))
        self.answered += 1
        delay_ns = time.time_ns() - info["source_timestamp"]
        if delay_ns > self.period_ns:
            self.late += 1
            self.get_logger().warning(
                f"answered a state {delay_ns / 1e6:.0f} ms after it was published, later than the control period "
                f"({self.period_ns / 1e6:.0f} ms); {self.late} of {self.answered} answers late so far",
                throttle_duration_sec=LATE_LOG_PERIOD_S)


def main(args: list[str] | None = None) -> None:
    spin_node(PolicyNode, args)


if __name__ == "__main__":
    main()
