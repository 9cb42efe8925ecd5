"""What the policy and skill-reward nodes share: a checkpoint, the current skill, ``~/reload``,
and the episode's recent observations.

The skill comes on ``skill`` (``std_msgs/Int32``), subscribed twice: transient local, so a node
started after the skill was published gets the last one from a latching publisher (``vgsd demo``,
``trainer_node``), and volatile, so a plain ``ros2 topic pub /skill std_msgs/msg/Int32 "{data: 2}"``
reaches it too; or by ``ros2 param set NODE default_skill 2``, which takes effect at once. A skill
the checkpoint does not offer is refused with the ones it does."""

from __future__ import annotations

from collections import deque

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Int32, String
from std_srvs.srv import Trigger

from msg_adapters import JointSelector, any_image_to_array
from vgsd_ros.learning.checkpoint import load_checkpoint, resolve_model_path
from vgsd_ros.nodes.common import BadInputLog, declare_ranged, latched_qos, reliable_qos, service_qos
from vgsd_ros.paths import resolve_shipped


class SkillNode(Node):
    """A node acting for the skill last received on ``skill``, with a reloadable checkpoint."""

    def __init__(self, name: str) -> None:
        super().__init__(name)
        # One torch thread by default: the robot's other processes share the cores, and two
        # threads competing for one busy core made a command take 1.1 s instead of milliseconds.
        self.torch_threads = declare_ranged(self, "torch_threads", 1, 1, 256, "torch's threads in this node")
        import torch

        torch.set_num_threads(self.torch_threads)
        self.checkpoint = self.declare_parameter("checkpoint", "").value
        self.skill = int(self.declare_parameter("default_skill", 0).value)
        self.bad = BadInputLog(self.get_logger())
        self.agent = None
        self.load()
        if self.agent is None:
            raise SystemExit(f"{name}: cannot start without a checkpoint (parameter checkpoint={self.checkpoint!r})")
        for qos in (latched_qos(), reliable_qos()):  # a latching publisher's last skill, and any other's
            self.create_subscription(Int32, "skill", self.on_skill, qos)
        self.create_service(Trigger, "~/reload", self.on_reload, qos_profile=service_qos())
        self.add_on_set_parameters_callback(self.on_set_parameters)

    def on_set_parameters(self, params: list) -> SetParametersResult:
        """``ros2 param set``: a change this node can make at once is made, else refused with the reason."""
        for param in params:
            reason = self.refuse_parameter(param.name, param.value)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
        for param in params:
            self.apply_parameter(param.name, param.value)
        return SetParametersResult(successful=True)

    def refuse_parameter(self, name: str, value) -> str | None:
        """Why ``name`` cannot be set to ``value`` while running, or None."""
        if name == "default_skill" and self.agent is not None:
            try:
                self.agent.check_skill(int(value))
            except (TypeError, ValueError) as exc:
                return str(exc)
        if name == "torch_threads":
            return "torch_threads is set at start; restart the node to change it"
        return None

    def apply_parameter(self, name: str, value) -> None:
        if name == "default_skill" and self.agent is not None:
            self.skill = int(value)
            self.get_logger().info(f"acting on skill {self.skill} (parameter default_skill)")
        if name == "checkpoint":
            self.checkpoint = value
            self.get_logger().info(f"checkpoint is {value!r}: ~/reload loads it")

    def load(self) -> str:
        """Load the checkpoint; on failure keep the model already loaded and say why."""
        try:
            path = resolve_shipped(self.checkpoint)
            agent, meta = load_checkpoint(path)
            observer = None
            if meta.get("observation") == "features":  # a video run: frames through its encoder
                from vgsd_ros.learning.frame_features import FrameObserver

                observer = FrameObserver.for_run(resolve_model_path(path).parent, agent.cfg)
        except (FileNotFoundError, ValueError) as exc:
            self.get_logger().error(str(exc))
            return str(exc)
        self.agent, self.observer = agent, observer
        # the run's meta names the robot's joints where a video run's settings did not (before they did)
        self.selector = JointSelector(agent.cfg.joint_names or meta.get("joint_names", []))
        if self.skill not in agent.live_skills:
            self.skill = agent.live_skills[0]
        reads = (
            f"{agent.cfg.observation_topic} through {observer.encoder.name}"
            if observer
            else f"joints {agent.cfg.joint_names}"
        )
        msg = (
            f"loaded {self.checkpoint} from {resolve_model_path(path)}: skills {agent.live_skills} of "
            f"{agent.num_skills}, {reads}, "
            f"env steps {meta.get('env_steps', 0)}"
        )
        self.get_logger().info(msg)
        return msg

    def observation(self, msg: JointState) -> np.ndarray | None:
        """The checkpoint's joints from a JointState, or None (logged, throttled) if it does not fit
        or the model cannot read it."""
        try:
            return self.agent.check_observation(self.selector(msg))
        except ValueError as exc:
            self.bad.bad_input("joint_states", exc)
            return None

    def image_features(self, msg) -> np.ndarray | None:
        """A video run's reading of an Image or CompressedImage (its encoder's projected
        features, what the skill and value models read), or None (logged, throttled) if the
        image cannot be read."""
        try:
            return self.observer(np.asarray(any_image_to_array(msg)))
        except ValueError as exc:
            self.bad.bad_input(self.agent.cfg.observation_topic, exc)
            return None

    def keep_recent_states(self) -> None:
        """Keep the latest observations for ``remember``, forgotten at each ``episode`` marker."""
        self.recent: deque = deque()
        self.create_subscription(String, "episode", lambda _: self.recent.clear(), reliable_qos())

    def remember(self, obs: np.ndarray, count: int) -> np.ndarray:
        """``obs`` added to the recent observations, of which the last ``count`` are kept;
        returns those, oldest first."""
        self.recent.append(obs)
        while len(self.recent) > count:
            self.recent.popleft()
        return np.stack(self.recent)

    def on_skill(self, msg: Int32) -> None:
        try:
            self.skill = self.agent.check_skill(int(msg.data))
        except ValueError as exc:
            self.bad.bad_input("skill", exc)

    def on_reload(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        before = self.agent
        response.message = self.load()
        response.success = self.agent is not before
        return response
