"""policy_node: commands the robot with the skill policy, for the skill last received on ``skill``.

The policy is one forward pass of the skill-conditioned actor. It reads ``joint_states``; for a
run pretrained on video, also the camera (``sensor_msgs/Image`` on the run's
``observation_topic``): a state is the image's features (the run's encoder) and the joints that
carry the same stamp, answered once both have come, in either order. Each state is answered with a
command while the node is active (a managed node: skill_node.py); deactivated, it commands zeros
once, holding the robot still, and answers nothing. A command published later than
``control_period_s`` after its state was (the DDS source timestamp) is counted late, and late
answers are logged, throttled, with the counts.

Driving a ros2_control arm: its joint state broadcaster publishes at 100–1000 Hz, faster than the
policy was trained to act, so with ``control_rate_hz`` the node commands at that fixed rate from
the latest state instead of answering each one. ``command_joints`` orders the command as the
controller's joints are (a forward command controller takes ``std_msgs/Float64MultiArray`` on
``<controller>/commands``: remap ``commands`` to it), and ``command_scale`` turns the policy's
bounded command (each axis clipped to [−1, 1]) into the controller's units (PointMass: 0.25 m/s
at 1; see the README).

In phase 2 over the graph (one robot or a fleet), ``trainer_node`` sends the actor's newest
weights and the exploration noise of phase 2's schedule on ``actor_weights``
(``std_msgs/UInt8MultiArray``, msg_adapters/weights.py; reliable, transient local, so a policy
that starts or restarts gets the latest): they are loaded as data only, into the actor the
checkpoint gave, and refused (logged, the actor unchanged) unless their format, names, shapes
and dtypes are that actor's. No file is shared with the trainer.
"""

from __future__ import annotations

import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from sensor_msgs.msg import Image, JointState
from std_msgs.msg import Float64MultiArray, UInt8MultiArray

from msg_adapters import array_to_float64_multiarray, rclpy_types, stamp_to_ns, weights_from_msg
from vgsd_ros.envs import control_period_of
from vgsd_ros.learning.online import actor_arrays_spec, load_actor_arrays
from vgsd_ros.nodes.common import (
    RateMeter,
    Report,
    declare_ranged,
    latched_qos,
    publish_diagnostics,
    reliable_qos,
    sensor_qos,
    spin_node,
    wall_timer,
)
from vgsd_ros.nodes.skill_node import SkillNode

LATE_LOG_PERIOD_S = 5.0


class PolicyNode(SkillNode):
    def __init__(self) -> None:
        super().__init__("policy_node")
        publish_diagnostics(self, self.report)

    def declare_node_parameters(self) -> None:
        self.explore = bool(self.declare_parameter("explore", False).value)
        self.control_period_s = declare_ranged(
            self,
            "control_period_s",
            0.0,
            0.0,
            60.0,
            "an answer later than this after its state counts late; 0: the checkpoint's env's control period",
        )
        self.control_rate_hz = declare_ranged(
            self, "control_rate_hz", 0.0, 0.0, 1e4, "commands a second from the latest state; 0: answer every state"
        )
        self.command_joints = [j for j in self.declare_parameter("command_joints", [""]).value if j]
        self.command_scale = declare_ranged(
            self, "command_scale", 1.0, 1e-9, 1e9, "the controller's command for the policy's 1 (e.g. joint speed)"
        )
        self.latest: tuple[np.ndarray, dict] | None = None  # with control_rate_hz: the newest state, unanswered
        self.answered = 0
        self.late = 0
        self.weights_loaded = 0  # actor weights received over DDS and loaded
        self.answers = RateMeter()
        self.types = rclpy_types()
        # a plain publisher, not a lifecycle one: deactivating still commands the robot to hold still
        self.command_pub = self.create_publisher(Float64MultiArray, "commands", reliable_qos())

    def configure_io(self) -> None:
        self.order = self.command_order()
        self.period_ns = int((self.control_period_s or control_period_of(self.agent.cfg.env)) * 1e9)
        if self.control_rate_hz > 0:
            self.io.append(wall_timer(self, 1.0 / self.control_rate_hz, self.on_control_tick))
        self.keep_recent_states()  # for an actor that reads the last k states (history)
        self.actor_spec = actor_arrays_spec(self.agent)
        self.io.append(self.create_subscription(UInt8MultiArray, "actor_weights", self.on_weights, latched_qos()))
        self.io.append(self.create_subscription(JointState, "joint_states", self.on_joint_state, reliable_qos()))
        # a video run: camera features and joints of one stamp, waiting for each other
        self.pending: dict[int, dict] = {}
        if self.observer is not None:
            self.io.append(
                self.create_subscription(Image, self.agent.cfg.observation_topic, self.on_image, sensor_qos())
            )

    def command_order(self) -> np.ndarray:
        """The policy's command index for each of ``command_joints`` (all, in its own order, where
        none are named); a ValueError naming both lists if one is not the policy's."""
        own = list(self.selector.joint_names)
        if not self.command_joints:
            return np.arange(self.agent.action_dim)
        if len(own) != self.agent.action_dim or sorted(self.command_joints) != sorted(own):
            raise ValueError(
                f"command_joints: expected the policy's {self.agent.action_dim} commanded joints {own} in any order, "
                f"got {self.command_joints}"
            )
        return np.array([own.index(j) for j in self.command_joints])

    def hold(self) -> None:
        if self.agent is not None:
            self.command_pub.publish(array_to_float64_multiarray(np.zeros(self.agent.action_dim), self.types))
        self.get_logger().info("inactive: commanded zeros, holding the robot still; activate to act again")

    def apply_parameter(self, name: str, value) -> None:
        super().apply_parameter(name, value)
        if name == "explore":
            self.explore = bool(value)
            self.get_logger().info(f"exploration noise {'on' if self.explore else 'off'} (parameter explore)")

    def report(self) -> Report:
        """For /diagnostics: the lifecycle state, the skill acted on, the checkpoint, late answers."""
        late_share = self.late / self.answered if self.answered else 0.0
        level = DiagnosticStatus.WARN if late_share > 0.1 or self.agent is None else DiagnosticStatus.OK
        state = "active" if self.active else ("inactive" if self.agent is not None else "unconfigured")
        values = {
            "state": state,
            "skill": self.skill,
            "checkpoint": self.checkpoint,
            "explore": self.explore,
            "answers_per_s": round(self.answers.rate(), 2),
            "answered": self.answered,
            "late": self.late,
            "weights_loaded": self.weights_loaded,
        }
        return level, f"{state}, skill {self.skill}; {self.late} of {self.answered} answers late", values

    def on_weights(self, msg: UInt8MultiArray) -> None:
        """The trainer's newest actor: loaded if it is this actor's network, else refused and said why."""
        try:
            load_actor_arrays(self.agent, weights_from_msg(msg, self.actor_spec))
        except ValueError as exc:
            self.bad.bad_input("actor_weights", exc)
            return
        self.weights_loaded += 1
        if self.weights_loaded == 1:
            self.get_logger().info("actor weights received on actor_weights: acting with the trainer's actor")

    def on_joint_state(self, msg: JointState, info: dict) -> None:
        if not self.active:
            return
        if self.observer is None:
            obs = self.observation(msg)
            if obs is not None:
                self.deliver(obs, info)
            return
        try:
            joints = self.selector(msg)
        except ValueError as exc:
            self.bad.bad_input("joint_states", exc)
            return
        self.meet(stamp_to_ns(msg.header.stamp), "joints", joints, info)

    def on_image(self, msg: Image, info: dict) -> None:
        if not self.active:
            return
        features = self.image_features(msg)
        if features is not None:
            self.meet(stamp_to_ns(msg.header.stamp), "features", features, info)

    def meet(self, stamp: int, part: str, value: np.ndarray, info: dict) -> None:
        """Keep one half of a video run's state; answer when both halves of ``stamp`` are here."""
        entry = self.pending.setdefault(stamp, {})
        entry[part] = value
        entry["info"] = max(entry.get("info", info), info, key=lambda i: i["source_timestamp"])
        if "joints" in entry and "features" in entry:
            for old in [s for s in self.pending if s <= stamp]:  # this state and any never completed
                del self.pending[old]
            try:
                obs = self.agent.check_observation(np.concatenate([entry["features"], entry["joints"]]))
            except ValueError as exc:
                self.bad.bad_input("joint_states", exc)
                return
            self.deliver(obs, entry["info"])
        while len(self.pending) > 8:  # halves whose partner never came
            del self.pending[min(self.pending)]

    def deliver(self, obs: np.ndarray, info: dict) -> None:
        """A state to act on: answered now, or with ``control_rate_hz`` kept for the next tick."""
        if self.control_rate_hz > 0:
            self.latest = (obs, info)
        else:
            self.answer(obs, info)

    def on_control_tick(self) -> None:
        """At ``control_rate_hz``: act on the newest state, if one came since the last tick."""
        if self.active and self.latest is not None:
            (obs, info), self.latest = self.latest, None
            self.answer(obs, info)

    def command(self, action: np.ndarray) -> np.ndarray:
        """The controller's command: the action within its bound, in the controller's joint order and units."""
        return np.clip(np.nan_to_num(action), -1.0, 1.0)[self.order] * self.command_scale

    def answer(self, obs: np.ndarray, info: dict) -> None:
        recent = self.remember(obs, self.agent.act_history)
        try:
            action = self.agent.act(recent, self.skill, explore=self.explore)
        except ValueError as exc:  # an observation the model cannot read: say so, keep running
            self.bad.bad_input("joint_states", exc)
            return
        self.command_pub.publish(array_to_float64_multiarray(self.command(action), self.types))
        self.answered += 1
        self.answers.tick()
        delay_ns = time.time_ns() - info["source_timestamp"]
        if delay_ns > self.period_ns:
            self.late += 1
            self.get_logger().warning(
                f"answered a state {delay_ns / 1e6:.0f} ms after it was published, later than the control period "
                f"({self.period_ns / 1e6:.0f} ms); {self.late} of {self.answered} answers late so far",
                throttle_duration_sec=LATE_LOG_PERIOD_S,
            )


def main(args: list[str] | None = None) -> None:
    spin_node(PolicyNode, args)


if __name__ == "__main__":
    main()
