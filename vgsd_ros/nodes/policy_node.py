"""policy_node: commands the robot with the skill policy, for the skill last received on ``skill``."""

from __future__ import annotations

from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Int32
from std_srvs.srv import Trigger

from msg_adapters import JointSelector, array_to_float64_multiarray, rclpy_types
from vgsd_ros.learning.checkpoint import load_checkpoint
from vgsd_ros.nodes.common import OnceLogger, reliable_qos, spin_node


def check_skill(skill: int, num_skills: int) -> int:
    if not 0 <= skill < num_skills:
        raise ValueError(f"skill: expected an integer in [0, {num_skills - 1}], got {skill}")
    return skill


class PolicyNode(Node):
    def __init__(self) -> None:
        super().__init__("policy_node")
        self.checkpoint = self.declare_parameter("checkpoint", "").value
        self.skill = int(self.declare_parameter("default_skill", 0).value)
        self.explore = bool(self.declare_parameter("explore", False).value)
        self.types = rclpy_types()
        self.bad = OnceLogger(self.get_logger())
        self.agent = None
        self.load()
        if self.agent is None:
            raise SystemExit(f"policy_node: cannot start without a checkpoint (parameter checkpoint={self.checkpoint!r})")
        self.command_pub = self.create_publisher(Float64MultiArray, "commands", reliable_qos())
        self.create_subscription(JointState, "joint_states", self.on_joint_state, reliable_qos())
        self.create_subscription(Int32, "skill", self.on_skill, reliable_qos())
        self.create_service(Trigger, "~/reload", self.on_reload)

    def load(self) -> str:
        """Load the checkpoint; on failure keep the policy already loaded and say why."""
        try:
            agent, meta = load_checkpoint(self.checkpoint)
        except (FileNotFoundError, ValueError) as exc:
            self.get_logger().error(str(exc))
            return str(exc)
        self.agent = agent
        self.selector = JointSelector(agent.cfg.joint_names)
        self.skill = check_skill(self.skill, agent.num_skills) if 0 <= self.skill < agent.num_skills else 0
        msg = f"loaded {self.checkpoint}: {agent.num_skills} skills, joints {agent.cfg.joint_names}, env steps {meta.get('env_steps', 0)}"
        self.get_logger().info(msg)
        return msg

    def on_skill(self, msg: Int32) -> None:
        try:
            self.skill = check_skill(int(msg.data), self.agent.num_skills)
        except ValueError as exc:
            self.bad.bad_input("skill", exc)

    def on_joint_state(self, msg: JointState) -> None:
        try:
            obs = self.selector(msg)
        except ValueError as exc:
            self.bad.bad_input("joint_states", exc)
            return
        action = self.agent.act(obs, self.skill, explore=self.explore)
        self.command_pub.publish(array_to_float64_multiarray(action, self.types))

    def on_reload(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        before = self.agent
        response.message = self.load()
        response.success = self.agent is not before
        return response


def main(args: list[str] | None = None) -> None:
    spin_node(PolicyNode, args)


if __name__ == "__main__":
    main()
