"""sim_node: a MuJoCo robot on ROS topics, in real time at ``rate_hz`` or in lockstep."""

from __future__ import annotations

import json
import time

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger

from msg_adapters import (
    array_to_image,
    array_to_joint_state,
    camera_info_from_intrinsics,
    float64_multiarray_to_array,
    intrinsics_from_fovy,
    ns_to_stamp,
    rclpy_types,
)
from vgsd_ros.envs import ENV_NAMES, make_env
from vgsd_ros.nodes.common import (
    BadInputLog,
    RateMeter,
    Report,
    declare_choice,
    declare_ranged,
    publish_diagnostics,
    reliable_qos,
    sensor_qos,
    service_qos,
    spin_node,
    wall_timer,
)


class SimNode(Node):
    def __init__(self) -> None:
        super().__init__("sim_node")
        p = self.declare_parameter
        self.env_name = declare_choice(self, "env", "pointmass", ENV_NAMES, "the simulated robot")
        env_kwargs = {}
        if self.env_name == "kitchen":
            # camera: "default" (a free view of the whole workspace) or a camera of the model;
            # fast_render: shadows, reflections and multisampling off (several times faster on a CPU);
            # lean_geometry: lighter visual meshes (4x faster again; the physics is the same)
            env_kwargs = {
                "camera": p("camera", "default").value,
                "fast_render": bool(p("fast_render", True).value),
                "lean_geometry": bool(p("lean_geometry", True).value),
            }
        self.env = make_env(self.env_name, **env_kwargs)
        self.lockstep = bool(p("lockstep", False).value)
        self.rate_hz = declare_ranged(
            self, "rate_hz", 1.0 / self.env.control_period, 1e-3, 1e4, "steps a second in real time"
        )
        self.publish_images = bool(p("publish_images", True).value)
        self.width = declare_ranged(self, "image_width", 64, 1, 4096, "camera image width, pixels")
        self.height = declare_ranged(self, "image_height", 64, 1, 4096, "camera image height, pixels")
        self.frame_id = p("frame_id", "camera").value
        self.auto_reset = bool(p("auto_reset", True).value)
        self.seed = int(p("seed", 0).value)
        self.episode_length = declare_ranged(
            self, "episode_length", self.env.episode_length, 1, 10**7, "control steps an episode"
        )
        # Real time: a command older than this is not applied (the robot holds still), as robot
        # drivers do when their commander stops: a policy that died must not steer the robot.
        self.command_timeout_s = declare_ranged(
            self, "command_timeout_s", 3 * self.env.control_period, 1e-3, 3600.0, "seconds a command is applied for"
        )
        self.types = rclpy_types()
        self.bad = BadInputLog(self.get_logger())

        self.joint_pub = self.create_publisher(JointState, "joint_states", reliable_qos())
        self.object_pub = None
        if self.env.object_joint_names:
            self.object_pub = self.create_publisher(JointState, "object_states", reliable_qos())
        self.image_pub = self.create_publisher(Image, "camera/image_raw", sensor_qos())
        self.info_pub = self.create_publisher(CameraInfo, "camera/camera_info", sensor_qos())
        self.episode_pub = self.create_publisher(String, "episode", reliable_qos())
        # /clock at the root, under any namespace: nodes with use_sim_time read the clock there
        self.clock_pub = self.create_publisher(Clock, "/clock", reliable_qos())
        self.create_subscription(Float64MultiArray, "commands", self.on_command, reliable_qos())
        self.create_service(Trigger, "reset", self.on_reset, qos_profile=service_qos())
        self._k = intrinsics_from_fovy(self.width, self.height, self.env.camera_fovy)

        self.command = [0.0] * self.env.action_spec.dim
        self.episode = -1
        self.step_in_episode = 0
        self.sim_time_ns = 0
        self.last_command_wall = time.monotonic()
        self.reset_episode()
        if self.lockstep:
            # Re-publish the current state while no command comes, so a policy that subscribed
            # after the first publish still gets the observation it must answer.
            wall_timer(self, 1.0, self.heartbeat)
        else:
            wall_timer(self, 1.0 / self.rate_hz, self.tick)
        self.steps = RateMeter()
        publish_diagnostics(self, self.report)
        mode = "lockstep" if self.lockstep else f"real time at {self.rate_hz} Hz"
        self.get_logger().info(f"{self.env_name} in {mode}, joints {list(self.env.joint_names)}")

    def reset_episode(self) -> None:
        if self.episode >= 0:
            # A reset takes one control period of sim time, so that every published state has a
            # stamp of its own and an episode's first state is newer than the last one's end.
            self.sim_time_ns += int(round(self.env.control_period * 1e9))
        self.episode += 1
        self.step_in_episode = 0
        self.env.reset(seed=self.seed + self.episode)
        self.episode_pub.publish(String(data=f"episode:{self.episode}"))
        self.publish_state()

    def publish_state(self) -> None:
        ns = self.sim_time_ns
        stamp = ns_to_stamp(ns, self.types.Time)
        if self.clock_pub.get_subscription_count():  # nodes on use_sim_time; a message a step costs
            self.clock_pub.publish(Clock(clock=stamp))
        self.joint_pub.publish(
            array_to_joint_state(self.env.joint_names, self.env.joint_positions(), self.types, stamp_ns=ns)
        )
        if self.object_pub is not None:
            self.object_pub.publish(
                array_to_joint_state(self.env.object_joint_names, self.env.object_positions(), self.types, stamp_ns=ns)
            )
        if self.publish_images:
            rgb = self.env.render(self.width, self.height)
            self.image_pub.publish(array_to_image(rgb, self.types, stamp_ns=ns, frame_id=self.frame_id))
            self.info_pub.publish(
                camera_info_from_intrinsics(
                    self._k, self.width, self.height, self.types, stamp_ns=ns, frame_id=self.frame_id
                )
            )

    def step_once(self) -> None:
        if self.step_in_episode >= self.episode_length:
            if not self.auto_reset:
                return
            self.reset_episode()
            if self.lockstep:
                return  # the command answered the last state; the new episode's first state is out
        self.env.step(self.command)
        self.steps.tick()
        self.step_in_episode += 1
        self.sim_time_ns += int(round(self.env.control_period * 1e9))
        self.publish_state()

    def on_command(self, msg: Float64MultiArray) -> None:
        try:
            values = float64_multiarray_to_array(msg, self.env.action_spec.dim, name="commands")
        except ValueError as exc:
            self.bad.bad_input("commands", exc)
            return
        self.command = values.tolist()
        self.last_command_wall = time.monotonic()
        if self.lockstep:
            self.step_once()

    def tick(self) -> None:
        stale = time.monotonic() - self.last_command_wall
        if stale > self.command_timeout_s and any(self.command):
            self.command = [0.0] * self.env.action_spec.dim
            self.get_logger().warning(
                f"no command for {stale:.2f} s (command_timeout_s {self.command_timeout_s:.2f}): holding still",
                throttle_duration_sec=5.0,
            )
        self.step_once()

    def report(self) -> Report:
        """For /diagnostics: whether real time holds its rate (within 10 %), the episode and step."""
        rate = self.steps.rate()
        values = {"env": self.env_name, "episode": self.episode, "step": self.step_in_episode, "steps_per_s": rate}
        if self.lockstep:
            return DiagnosticStatus.OK, f"lockstep, {rate:.1f} steps/s", values | {"mode": "lockstep"}
        held = rate >= 0.9 * self.rate_hz
        level = DiagnosticStatus.OK if held else DiagnosticStatus.WARN
        message = f"{rate:.1f} of {self.rate_hz:g} steps/s" + ("" if held else ": the rate is not held")
        return level, message, values | {"mode": "real time", "rate_hz": self.rate_hz}

    def heartbeat(self) -> None:
        if time.monotonic() - self.last_command_wall > 1.0:
            self.publish_state()

    def on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self.command = [0.0] * self.env.action_spec.dim
        self.reset_episode()
        response.success = True
        # Subscribers cannot rely on the order of messages across topics, so the reply says
        # which stamp the new episode's first state carries.
        response.message = json.dumps({"episode": self.episode, "stamp_ns": self.sim_time_ns})
        return response

    def close(self) -> None:
        self.env.close()


def main(args: list[str] | None = None) -> None:
    spin_node(SimNode, args)


if __name__ == "__main__":
    main()
