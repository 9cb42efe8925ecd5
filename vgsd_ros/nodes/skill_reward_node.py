"""skill_reward_node: the intrinsic reward of the current skill, and the skill q_enc reads.

It reads what the checkpoint's models read: ``joint_states``, or for a run pretrained on video
the camera (``sensor_msgs/Image`` on the run's ``observation_topic``, through its frozen encoder).
Online and causal: at state x_t it publishes r_t = w_v·phi(x_{t-k}, z)ᵀpsi(x_t) + sign·w_m·||z −
q_enc(x_t)||², the reward the trainer computes for the transition into x_t, seen k steps later
(x_0 stands in for x_{t-k} early in an episode). Each is computed only while something subscribes
to it. A managed node (skill_node.py): it publishes while active.
"""

from __future__ import annotations

from sensor_msgs.msg import Image, JointState
from std_msgs.msg import Float32, Int32

from vgsd_ros.nodes.common import reliable_qos, sensor_qos, spin_node
from vgsd_ros.nodes.skill_node import SkillNode


class SkillRewardNode(SkillNode):
    def __init__(self) -> None:
        super().__init__("skill_reward_node")

    def declare_node_parameters(self) -> None:
        self.reward_pub = self.create_publisher(Float32, "intrinsic_reward", reliable_qos())
        self.estimate_pub = self.create_publisher(Int32, "skill_estimate", reliable_qos())

    def configure_io(self) -> None:
        self.keep_recent_states()
        if self.observer is not None:
            self.io.append(
                self.create_subscription(
                    Image,
                    self.agent.cfg.observation_topic,
                    lambda m: self.active and self.on_observation(self.image_features(m)),
                    sensor_qos(),
                )
            )
        else:
            self.io.append(
                self.create_subscription(
                    JointState,
                    "joint_states",
                    lambda m: self.active and self.on_observation(self.observation(m)),
                    reliable_qos(),
                )
            )

    def on_observation(self, obs) -> None:
        if obs is None:
            return
        past = self.remember(obs, self.agent.cfg.reward_horizon + 1)[0]  # x_{t−k}, or x_0 early on
        # computed for whoever listens only: phase 2's learner computes its own rewards, and on a
        # fleet's shared cores this node's models took a sixth of every step's CPU
        if self.reward_pub.get_subscription_count():
            self.reward_pub.publish(Float32(data=self.agent.reward_for(past, self.skill, obs, obs)))
        if self.estimate_pub.get_subscription_count():
            self.estimate_pub.publish(Int32(data=self.agent.skill_estimate(obs)))


def main(args: list[str] | None = None) -> None:
    spin_node(SkillRewardNode, args)


if __name__ == "__main__":
    main()
