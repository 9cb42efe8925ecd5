"""skill_reward_node: the intrinsic reward of the current skill, and the skill q_enc reads.

Online and causal: at state x_t it publishes r_t = w_v·phi(x_{t-k}, z)ᵀpsi(x_t) + sign·w_m·||z −
q_enc(x_t)||², the same reward the trainer computes for the transition into x_t, seen k steps
later (x_0 stands in for x_{t-k} early in an episode).
"""

from __future__ import annotations

from collections import deque

from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float32, Int32, String
from std_srvs.srv import Trigger

from vgsd_ros.learning.checkpoint import load_checkpoint
from msg_adapters import JointSelector
from vgsd_ros.nodes.common import OnceLogger, reliable_qos, spin_node
from vgsd_ros.nodes.policy_node import check_skill


class SkillRewardNode(Node):
    def __init__(self) -> None:
        super().__init__("skill_reward_node")
        self.checkpoint = self.declare_parameter("checkpoint", "").value
        self.skill = int(self.declare_parameter("default_skill", 0).value)
        self.bad = OnceLogger(self.get_logger())
        self.agent = None
        self.load()
        if self.agent is None:
            raise SystemExit(f"skill_reward_node: cannot start without a checkpoint (parameter checkpoint={self.checkpoint!r})")
        self.history: deque = deque(maxlen=self.agent.cfg.reward_horizon + 1)
        self.reward_pub = self.create_publisher(Float32, "intrinsic_reward", reliable_qos())
        self.estimate_pub = self.create_publisher(Int32, "skill_estimate", reliable_qos())
        self.create_subscription(JointState, "joint_states", self.on_joint_state, reliable_qos())
        self.create_subscription(Int32, "skill", self.on_skill, reliable_qos())
        self.create_subscription(String, "episode", self.on_episode, reliable_qos())
        self.create_service(Trigger, "~/reload", self.on_reload)

    def load(self) -> str:
        try:
            agent, _ = load_checkpoint(self.checkpoint)
        except (FileNotFoundError, ValueError) as exc:
            self.get_logger().error(str(exc))
            return str(exc)
        self.agent = agent
        self.selector = JointSelector(agent.cfg.joint_names)
        return f"loaded {self.checkpoint}"

    def on_skill(self, msg: Int32) -> None:
        try:
            self.skill = check_skill(int(msg.data), self.agent.num_skills)
        except ValueError as exc:
            self.bad.bad_input("skill", exc)

    def on_episode(self, msg: String) -> None:
        self.history.clear()

    def on_joint_state(self, msg: JointState) -> None:
        try:
            obs = self.selector(msg)
        except ValueError as exc:
            self.bad.bad_input("joint_states", exc)
            return
        self.history.append(obs)
        anchor = self.history[0]
        reward = self.agent.reward_for(anchor, self.skill, obs, obs)
        self.reward_pub.publish(Float32(data=reward))
        self.estimate_pub.publish(Int32(data=self.agent.skill_estimate(obs)))

    def on_reload(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        before = self.agent
        response.message = self.load()
        response.success = self.agent is not before
        return response


def main(args: list[str] | None = None) -> None:
    spin_node(SkillRewardNode, args)


if __name__ == "__main__":
    main()
