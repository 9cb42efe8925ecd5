"""What the policy and skill-reward nodes share: a managed (lifecycle) node with a checkpoint, the
current skill, ``~/reload``, and the episode's recent observations.

Its lifecycle, through the standard ``~/change_state`` and ``~/get_state`` services (``ros2
lifecycle set NODE configure``): *configure* loads and checks the checkpoint (a missing or bad one
fails the transition, and says why) and subscribes; *activate* starts acting; *deactivate* stops
acting and says so (``policy_node`` commands the robot to hold still); *cleanup* frees the model.
With ``autostart`` (the default) the node configures and activates itself as it starts.

The skill comes on ``skill`` (``std_msgs/Int32``), subscribed twice: transient local, so a node
started after the skill was published gets the last one from a latching publisher (``vgsd demo``,
``trainer_node``), and volatile, so a plain ``ros2 topic pub /skill std_msgs/msg/Int32 "{data: 2}"``
reaches it too; or by ``ros2 param set NODE default_skill 2``, which takes effect at once. A skill
the checkpoint does not offer is refused with the ones it does."""

from __future__ import annotations

from collections import deque

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.lifecycle import LifecycleState, TransitionCallbackReturn
from rclpy.lifecycle import Node as LifecycleNode
from sensor_msgs.msg import JointState
from std_msgs.msg import Int32, String
from std_srvs.srv import Trigger

from msg_adapters import JointSelector, any_image_to_array
from vgsd_ros.learning.checkpoint import load_checkpoint, resolve_model_path
from vgsd_ros.nodes.common import BadInputLog, declare_ranged, latched_qos, reliable_qos, service_qos
from vgsd_ros.paths import resolve_shipped


class SkillNode(LifecycleNode):
    """A managed node acting for the skill last received on ``skill``, with a reloadable checkpoint.
    Subclasses create what reads the model in ``configure_io`` and act only while ``active``."""

    def __init__(self, name: str) -> None:
        super().__init__(name)
        # One torch thread by default: the robot's other processes share the cores, and two
        # threads competing for one busy core made a command take 1.1 s instead of milliseconds.
        self.torch_threads = declare_ranged(self, "torch_threads", 1, 1, 256, "torch's threads in this node")
        import torch

        torch.set_num_threads(self.torch_threads)
        self.checkpoint = self.declare_parameter("checkpoint", "").value
        self.skill = int(self.declare_parameter("default_skill", 0).value)
        autostart = bool(self.declare_parameter("autostart", True).value)
        self.bad = BadInputLog(self.get_logger())
        self.agent = self.observer = None
        self.active = False
        self.io: list = []  # the subscriptions, publishers and services of the configured model
        self.declare_node_parameters()
        self.add_on_set_parameters_callback(self.on_set_parameters)
        if autostart:
            self.trigger_configure()
            if self.agent is None:
                raise SystemExit(
                    f"{name}: cannot start without a checkpoint (parameter checkpoint={self.checkpoint!r})"
                )
            self.trigger_activate()

    # ----- the lifecycle -----
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        if self.load() is None:
            return TransitionCallbackReturn.FAILURE
        for qos in (latched_qos(), reliable_qos()):  # a latching publisher's last skill, and any other's
            self.io.append(self.create_subscription(Int32, "skill", self.on_skill, qos))
        self.io.append(self.create_service(Trigger, "~/reload", self.on_reload, qos_profile=service_qos()))
        try:
            self.configure_io()
        except ValueError as exc:  # a setting that does not fit the checkpoint (policy_node's command_joints)
            self.get_logger().error(str(exc))
            self.on_cleanup(state)
            return TransitionCallbackReturn.FAILURE
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.active = True
        self.get_logger().info(f"active: acting on skill {self.skill}")
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.active = False
        self.hold()
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        for entity in self.io:
            destroy = {
                "Subscription": self.destroy_subscription,
                "Service": self.destroy_service,
                "Timer": self.destroy_timer,
            }.get(type(entity).__name__, self.destroy_publisher)
            destroy(entity)
        self.io = []
        self.agent = self.observer = None
        self.get_logger().info("cleaned up: the model is freed; configure loads it again")
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.active = False
        return TransitionCallbackReturn.SUCCESS

    def declare_node_parameters(self) -> None:
        """A subclass's own parameters, declared before the node configures itself."""

    def configure_io(self) -> None:
        """Subscriptions and publishers that need the loaded model (into ``self.io``); a
        ValueError fails the configure transition with its message."""

    def hold(self) -> None:
        """What deactivating does beside no longer acting: say so."""
        self.get_logger().info("inactive: no longer acting on any skill")

    # ----- the model -----
    def load(self) -> str | None:
        """Load the checkpoint and say what it is; on failure keep the model already loaded, say
        why and return None."""
        try:
            path = resolve_shipped(self.checkpoint)
            agent, meta = load_checkpoint(path)
            observer = None
            if meta.get("observation") == "features":  # a video run: frames through its encoder
                from vgsd_ros.learning.frame_features import FrameObserver

                observer = FrameObserver.for_run(resolve_model_path(path).parent, agent.cfg)
        except (FileNotFoundError, ValueError) as exc:
            self.get_logger().error(str(exc))
            return None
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
        self.io.append(self.create_subscription(String, "episode", lambda _: self.recent.clear(), reliable_qos()))

    def remember(self, obs: np.ndarray, count: int) -> np.ndarray:
        """``obs`` added to the recent observations, of which the last ``count`` are kept;
        returns those, oldest first."""
        self.recent.append(obs)
        while len(self.recent) > count:
            self.recent.popleft()
        return np.stack(self.recent)

    # ----- the control surface -----
    def on_skill(self, msg: Int32) -> None:
        try:
            self.skill = self.agent.check_skill(int(msg.data))
        except ValueError as exc:
            self.bad.bad_input("skill", exc)

    def on_reload(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        before = self.agent
        response.message = self.load() or f"kept the model loaded before: {self.checkpoint!r} did not load"
        response.success = self.agent is not before
        return response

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
        if name == "default_skill":
            self.skill = int(value)
            if self.agent is not None:
                self.get_logger().info(f"acting on skill {self.skill} (parameter default_skill)")
        if name == "checkpoint":
            self.checkpoint = value
            self.get_logger().info(f"checkpoint is {value!r}: ~/reload (or configure) loads it")
