"""trainer_node: phase 1 from bag files or from live topics, and phase 2 over the live graph.

``mode``:
- ``bags``: pretrain from ``prior_bags`` into ``out``, then exit: 0 when the run is written, 1
  after an error (a bad bag, a bad setting), as a job that a launch file or a script waits on.
- ``live``: ingest the observation topic and ``episode`` markers (e.g. while ``bag_player``
  replays a bag) until ``idle_timeout_s`` of silence or a ``~/finish`` call, then pretrain.
- ``online``: phase 2 on the live graph from the pretrained run ``checkpoint``: the sim runs in
  lockstep, ``policy_node`` explores; this node picks a skill per episode, resets the sim, stores
  what happened, updates the agent, saves the checkpoint and asks the policy to reload.

Learning runs in a worker thread so that status keeps flowing; ``trainer/status`` carries JSON
{phase, step, losses}.
"""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float32, Float64MultiArray, Int32, String
from std_srvs.srv import Trigger

from msg_adapters import JointSelector, float64_multiarray_to_array
from vgsd_ros.data.live_ingestion import LiveIngestion
from vgsd_ros.data.pairs import EpisodeIndex
from vgsd_ros.envs import make_env
from vgsd_ros.learning.checkpoint import load_checkpoint, save_checkpoint
from vgsd_ros.learning.config import TRAINER_NODE_DEFAULTS, VGSDConfig
from vgsd_ros.learning.online import OnlineEpisodes
from vgsd_ros.learning.pretrain import pretrain
from vgsd_ros.nodes.common import (
    BadInputLog,
    Report,
    latched_qos,
    publish_diagnostics,
    reliable_qos,
    service_qos,
    spin_node,
    wall_timer,
)
from vgsd_ros.pipeline import load_prior_for, pretrain_run

MODES = ("bags", "live", "online")


def declare_config(node: Node) -> VGSDConfig:
    """Every VGSDConfig field as a parameter, its default taken from the dataclass."""
    overrides = {}
    for name, default in VGSDConfig().to_dict().items():
        if isinstance(default, list):
            desc = ParameterDescriptor(type=ParameterType.PARAMETER_STRING_ARRAY)
            value = node.declare_parameter(name, default or [""], desc).value
            overrides[name] = [v for v in value if v]
        else:
            overrides[name] = node.declare_parameter(name, default).value
    return VGSDConfig().updated(overrides)


class TrainerNode(Node):
    def __init__(self) -> None:
        super().__init__("trainer_node")
        self.cfg = declare_config(self)
        own = {k: self.declare_parameter(k, v).value for k, v in TRAINER_NODE_DEFAULTS.items()}
        self.mode = own["mode"]
        self.out = Path(own["out"])
        self.prior_bags = [b for b in own["prior_bags"] if b]
        self.checkpoint = own["checkpoint"]
        self.idle_timeout_s = float(own["idle_timeout_s"])
        self.save_every_episodes = int(own["save_every_episodes"])
        if self.mode not in MODES:
            raise SystemExit(f"trainer_node: mode must be one of {MODES}, got {self.mode!r}")
        self.bad = BadInputLog(self.get_logger())
        self.status_pub = self.create_publisher(String, "trainer/status", reliable_qos())
        self.status = {"phase": "starting", "step": 0, "losses": {}}
        wall_timer(self, 1.0, self.publish_status)
        publish_diagnostics(self, self.report)
        self.worker: threading.Thread | None = None
        self.done = threading.Event()
        self.exit_code: int | None = None  # set once a "bags" job ends: spin_node returns it
        if self.mode == "bags":
            self.start_worker(self.pretrain_from_bags, exit_after=True)
        elif self.mode == "live":
            self.setup_live_ingestion()
        else:
            self.setup_online()

    # ----- status -----
    def set_status(self, phase: str, step: int = 0, losses: dict | None = None) -> None:
        self.status = {"phase": phase, "step": step, "losses": losses or {}}

    def report(self) -> Report:
        """For /diagnostics: the phase, the step and the latest losses (an error is ERROR)."""
        s = self.status
        level = DiagnosticStatus.ERROR if s["phase"] == "error" else DiagnosticStatus.OK
        values = {"phase": s["phase"], "step": s["step"], **{str(k): v for k, v in s["losses"].items()}}
        return level, f"{s['phase']}, step {s['step']}", values

    def publish_status(self) -> None:
        self.status_pub.publish(String(data=json.dumps(self.status)))

    def start_worker(self, target, exit_after: bool = False) -> None:
        """Run ``target`` in a thread; with ``exit_after`` the node ends once it returns (exit 0)
        or fails (exit 1), a second after its last status so that subscribers receive it."""

        def run() -> None:
            failed = False
            try:
                target()
            except Exception as exc:  # a bad bag or config must not take the node down silently
                failed = True
                self.get_logger().error(f"{self.mode}: {exc}")
                self.set_status("error", losses={"error": str(exc)})
            finally:
                self.done.set()
                self.publish_status()
            if exit_after:
                time.sleep(1.0)
                self.exit_code = 1 if failed else 0

        self.worker = threading.Thread(target=run, daemon=True)
        self.worker.start()

    def log_metrics(self, phase: str, metrics: dict, step: int) -> None:
        self.set_status(phase, step, {k: round(float(v), 5) for k, v in metrics.items()})

    # ----- mode "bags" -----
    def pretrain_from_bags(self) -> None:
        if not self.prior_bags:
            raise ValueError("parameter prior_bags: expected at least one bag path")
        self.set_status("pretrain")
        pretrain_run(self.cfg, self.prior_bags, self.out, quiet=True)
        self.set_status("done", 2 * self.cfg.pretrain_steps)
        self.get_logger().info(f"pretrained {self.out}")

    # ----- mode "live" -----
    def setup_live_ingestion(self) -> None:
        self.ingestion = LiveIngestion(self.cfg.joint_names)
        self.last_message = None
        self.ingesting = True
        self.create_subscription(String, "episode", self.on_live_marker, reliable_qos(depth=1000))
        self.create_subscription(JointState, self.cfg.observation_topic, self.on_live_frame, reliable_qos(depth=1000))
        self.create_service(Trigger, "~/finish", self.on_finish, qos_profile=service_qos())
        wall_timer(self, 0.2, self.check_idle)
        self.set_status("ingesting")

    def on_live_frame(self, msg: JointState, info: dict) -> None:
        if not self.ingesting:
            return
        try:
            self.ingestion.add_joint_state(msg, info["source_timestamp"])
        except ValueError as exc:
            self.bad.bad_input(self.cfg.observation_topic, exc)
            return
        self.last_message = time.monotonic()
        self.set_status("ingesting", len(self.ingestion.frames))

    def on_live_marker(self, msg: String, info: dict) -> None:
        if self.ingesting:
            self.ingestion.add_marker(msg.data, info["source_timestamp"])
            self.last_message = time.monotonic()

    def check_idle(self) -> None:
        if (
            self.ingesting
            and self.last_message is not None
            and time.monotonic() - self.last_message > self.idle_timeout_s
        ):
            self.finish_ingestion()

    def on_finish(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        response.success = self.ingesting
        response.message = self.finish_ingestion() if self.ingesting else "ingestion already finished"
        return response

    def finish_ingestion(self) -> str:
        self.ingesting = False
        episodes = self.ingestion.save(self.out)
        msg = f"ingested {len(episodes)} episodes, {sum(map(len, episodes))} frames"
        self.get_logger().info(msg)
        if not episodes:
            self.set_status("error", losses={"error": "no episode ingested"})
            self.done.set()
            return msg
        self.start_worker(lambda: self.pretrain_episodes(episodes))
        return msg

    def pretrain_episodes(self, episodes: list[np.ndarray]) -> None:
        env = make_env(self.cfg.env)
        cfg = self.cfg.updated({"joint_names": list(self.ingestion.joint_names)})
        agent = pretrain(cfg, episodes, env.action_spec.dim, log=self.log_metrics)
        save_checkpoint(
            self.out, agent, {"env": cfg.env, "phase": "pretrain", "env_steps": 0, "prior": [], "source": "live topics"}
        )
        self.set_status("done", 2 * cfg.pretrain_steps)

    # ----- mode "online" -----
    def setup_online(self) -> None:
        self.agent, self.meta = load_checkpoint(self.checkpoint)
        # hyperparameters given to this node (params file, -p) override the checkpoint's
        given = {k: self.get_parameter(k).value for k in VGSDConfig.field_names() if k in self._parameter_overrides}
        self.agent.cfg = self.agent.cfg.updated(given)
        self.cfg = self.agent.cfg
        prior = EpisodeIndex(load_prior_for(self.cfg, self.meta.get("prior") or self.prior_bags).episodes)
        env = make_env(self.cfg.env)
        self.action_dim = env.action_spec.dim
        self.online = OnlineEpisodes(
            self.agent,
            prior,
            episode_length=env.episode_length,
            action_dim=self.action_dim,
            env_steps=int(self.meta.get("env_steps", 0)),
            save_every_episodes=self.save_every_episodes,
        )
        self.selector = JointSelector(self.cfg.joint_names)
        self.skill_pub = self.create_publisher(Int32, "skill", latched_qos())
        self.create_subscription(JointState, "joint_states", self.on_online_state, reliable_qos(depth=100))
        self.create_subscription(Float64MultiArray, "commands", self.on_online_command, reliable_qos(depth=100))
        self.create_subscription(
            Float32, "intrinsic_reward", lambda m: self.online.add_reward(m.data), reliable_qos(depth=100)
        )
        self.create_subscription(String, "episode", self.on_online_marker, reliable_qos())
        self.reset_client = self.create_client(Trigger, "reset", qos_profile=service_qos())
        self.reload_clients = [
            self.create_client(Trigger, n, qos_profile=service_qos())
            for n in ("policy_node/reload", "skill_reward_node/reload")
        ]
        self.awaiting_reset = False
        wall_timer(self, 0.5, self.maybe_start_episode)
        self.set_status("online", self.online.env_steps)

    def maybe_start_episode(self) -> None:
        """Pick a skill, tell the policy, reset the sim; collecting starts at its episode marker."""
        if (
            self.online.collecting
            or self.awaiting_reset
            or self.done.is_set()
            or not self.reset_client.service_is_ready()
        ):
            return
        self.skill_pub.publish(Int32(data=self.online.start_episode()))
        self.awaiting_reset = True
        self.reset_client.call_async(Trigger.Request())

    def on_online_marker(self, msg: String) -> None:
        if self.awaiting_reset:
            self.awaiting_reset = False
            self.online.begin()

    def on_online_state(self, msg: JointState) -> None:
        if not self.online.collecting:
            return
        try:
            obs = self.selector(msg)
        except ValueError as exc:
            self.bad.bad_input("joint_states", exc)
            return
        self.online.add_state(obs)
        if self.online.complete:
            self.finish_episode()

    def on_online_command(self, msg: Float64MultiArray) -> None:
        if not (self.online.collecting or self.awaiting_reset):
            return
        try:
            self.online.add_command(float64_multiarray_to_array(msg, self.action_dim, name="commands"))
        except ValueError as exc:
            self.bad.bad_input("commands", exc)

    def finish_episode(self) -> None:
        result = self.online.finish()
        if not result.kept:
            self.get_logger().warning(result.reason)
            self.maybe_start_episode()
            return
        self.log_metrics("online", result.metrics, self.online.env_steps)
        if result.save:
            self.save_and_reload()
        if result.finished:
            self.set_status("done", self.online.env_steps, self.status["losses"])
            self.done.set()
        else:
            self.maybe_start_episode()

    def save_and_reload(self) -> None:
        # online training continues the pretrained run unless another ``out`` is given
        out = self.out if str(self.out) != TRAINER_NODE_DEFAULTS["out"] else Path(self.checkpoint)
        self.meta.update(phase="train", env_steps=self.online.env_steps)
        save_checkpoint(out, self.agent, self.meta)
        for client in self.reload_clients:
            if client.service_is_ready():
                client.call_async(Trigger.Request())


def main(args: list[str] | None = None) -> None:
    raise SystemExit(spin_node(TrainerNode, args))


if __name__ == "__main__":
    main()
