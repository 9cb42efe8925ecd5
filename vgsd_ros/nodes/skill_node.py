"""What the policy and skill-reward nodes share: a checkpoint, the current skill, ``~/reload``,
and the episode's recent observations."""

from __future__ import annotations

from collections import deque

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Int32, String
from std_srvs.srv import Trigger

from msg_adapters import JointSelector, any_image_to_array
from vgsd_ros.learning.checkpoint import load_checkpoint, resolve_model_path
from vgsd_ros.nodes.common import BadInputLog, declare_ranged, reliable_qos, service_qos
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
        self.create_subscription(Int32, "skill", self.on_skill, reliable_qos())
        self.create_service(Trigger, "~/reload", self.on_reload, qos_profile=service_qos())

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
