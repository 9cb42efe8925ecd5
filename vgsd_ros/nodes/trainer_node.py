"""trainer_node: phase 1 from bag files or from live topics, and phase 2 over the live graph.

``mode``:
- ``bags``: pretrain from ``prior_bags`` into ``out``, then exit: 0 when the run is written, 1
  after an error (a bad bag, a bad setting), as a job that a launch file or a script waits on.
- ``live``: ingest the observation topic and ``episode`` markers (e.g. while ``bag_player``
  replays a bag) until ``idle_timeout_s`` of silence or a ``~/finish`` call, then pretrain.
- ``online``: phase 2 on the live graph from the pretrained run ``checkpoint``, one robot or a
  fleet (``robots``: their namespaces, each running sim_node in lockstep, policy_node exploring
  and skill_reward_node): this node picks a skill per episode per robot, resets its sim, stores
  every robot's episodes in one replay (tagged by robot), updates one learner, sends the actor's
  weights to every robot's policy on ``actor_weights`` (over DDS, as data) and saves the
  checkpoint. A robot that stops, lags or restarts loses at most the episode under way
  (``robot_timeout_s``) and is picked up again once its sim's ``reset`` answers.

Learning runs in a worker thread so that status keeps flowing and robots keep acting;
``trainer/status`` carries JSON {phase, step, losses}.
"""

from __future__ import annotations

import json
import queue
import re
import threading
import time
from pathlib import Path

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Int32, String, UInt8MultiArray
from std_srvs.srv import Trigger

from msg_adapters import JointSelector, float64_multiarray_to_array, rclpy_types, stamp_to_ns, weights_to_msg
from vgsd_ros.data.live_ingestion import LiveIngestion
from vgsd_ros.data.pairs import EpisodeIndex
from vgsd_ros.envs import make_env
from vgsd_ros.learning.checkpoint import load_checkpoint, resolve_model_path, save_checkpoint
from vgsd_ros.learning.config import TRAINER_NODE_DEFAULTS, VGSDConfig
from vgsd_ros.learning.online import CollectedEpisode, OnlineLearner, RobotEpisode, actor_arrays
from vgsd_ros.learning.pretrain import pretrain
from vgsd_ros.learning.prior_demos import give_prior_demos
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
from vgsd_ros.pipeline import observed_prior, pretrain_run

MODES = ("bags", "live", "online")
COMMAND_WAIT_S = 0.5  # online: how long a complete episode waits for its last command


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
        self.robot_names = list(own["robots"])
        self.robot_timeout_s = float(own["robot_timeout_s"])
        self.weights_every_episodes = max(1, int(own["weights_every_episodes"]))
        self.types = rclpy_types()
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
        # the run it trains, so a listener can tell this trainer's status from another's
        self.status_pub.publish(String(data=json.dumps({**self.status, "checkpoint": self.checkpoint})))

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
        paths = [Path(p) for p in (self.meta.get("prior") or self.prior_bags)]
        # the prior as the run's models read it (a video run: through its saved projection), and
        # its episodes as demonstrations, as `vgsd train` gives them
        data = observed_prior(self.cfg, resolve_model_path(self.checkpoint).parent, paths)
        prior = EpisodeIndex(data.episodes)
        env = make_env(self.cfg.env)
        give_prior_demos(self.agent, data, paths, env)
        self.action_dim = env.action_spec.dim
        self.learner = OnlineLearner(
            self.agent,
            prior,
            episode_length=env.episode_length,
            action_dim=self.action_dim,
            env_steps=int(self.meta.get("env_steps", 0)),
            save_every_episodes=self.save_every_episodes,
        )
        self.skill_rng = np.random.default_rng(self.cfg.seed + 3)  # the executor's own: the learner's is its thread's
        self.selector = JointSelector(self.cfg.joint_names)
        try:
            names = check_robot_names(self.robot_names)
        except ValueError as exc:  # a bad parameter ends the node with one line, as a bad mode does
            raise SystemExit(f"trainer_node: {exc}") from None
        self.links = [RobotLink(self, i, name, env.episode_length) for i, name in enumerate(names)]
        self.episodes: queue.Queue[CollectedEpisode | None] = queue.Queue()  # complete, for the learner
        self.waiting = 0  # episodes in the queue or being learnt
        self.waiting_lock = threading.Lock()
        self.stopping = threading.Event()
        wall_timer(self, 0.1, self.tend_robots)
        self.set_status("online", self.learner.env_steps)
        self.get_logger().info(
            f"online: {len(self.links)} robot(s) {[link.name or '(own namespace)' for link in self.links]}, "
            f"{self.cfg.train_steps} env steps from {self.learner.env_steps}"
        )
        self.start_worker(self.learn_online)

    def tend_robots(self) -> None:
        """Drop the episode of a robot gone silent, and start one on every idle robot that can take it."""
        now = time.monotonic()
        for link in self.links:
            episode = link.episode
            if episode.complete and now - episode.heard > COMMAND_WAIT_S:
                self.maybe_hand_over(link, waited=True)
            if episode.busy and now - episode.heard > self.robot_timeout_s:
                episode.drop()
                self.get_logger().warning(
                    f"robot {link.label}: nothing heard for {self.robot_timeout_s:g} s, its episode dropped; "
                    "it is picked up again when its reset service answers"
                )
            if not episode.busy:
                self.maybe_start_episode(link)

    def maybe_start_episode(self, link: "RobotLink") -> None:
        """Pick a skill, tell the robot's policy, reset its sim; collecting starts at its episode
        marker. A robot waits while more episodes than there are robots wait for the learner, so
        every env step gets its updates (a slow learner slows the fleet instead of skipping any)."""
        if self.done.is_set() or link.episode.busy or not link.reset_client.service_is_ready():
            return
        if not link.policy_matched():
            return
        with self.waiting_lock:
            if self.waiting > len(self.links):
                return
            under_way = self.waiting + sum(other.episode.busy for other in self.links)
        if not self.learner.wants_episode(under_way):
            return
        skill = self.agent.init_meta(self.skill_rng)
        link.skill_pub.publish(Int32(data=skill))
        link.episode.start(skill, time.monotonic())
        link.reset_client.call_async(Trigger.Request()).add_done_callback(lambda f: self.on_reset_answered(link, f))

    def on_reset_answered(self, link: "RobotLink", future) -> None:
        """The sim's reset answered: the stamp of the episode's first state (sim_node's reply)."""
        try:
            first_stamp = int(json.loads(future.result().message)["stamp_ns"])
        except Exception as exc:  # a sim that cannot answer it: the episode never begins
            self.get_logger().warning(f"robot {link.label}: its reset gave no first stamp ({exc}); retrying")
            link.episode.drop()
            return
        link.episode.begin(first_stamp, time.monotonic())
        self.maybe_hand_over(link)

    def on_robot_state(self, link: "RobotLink", msg: JointState, info: dict) -> None:
        episode = link.episode
        if not episode.busy:
            return
        try:
            obs = self.selector(msg)
        except ValueError as exc:
            self.bad.bad_input(link.topic("joint_states"), exc)
            return
        episode.add_state(obs, stamp_to_ns(msg.header.stamp), info["source_timestamp"], time.monotonic())
        self.maybe_hand_over(link)

    def on_robot_command(self, link: "RobotLink", msg: Float64MultiArray, info: dict) -> None:
        try:
            command = float64_multiarray_to_array(msg, self.action_dim, name=link.topic("commands"))
        except ValueError as exc:
            self.bad.bad_input(link.topic("commands"), exc)
            return
        link.episode.add_command(command, info["source_timestamp"], time.monotonic())
        self.maybe_hand_over(link)

    def maybe_hand_over(self, link: "RobotLink", waited: bool = False) -> None:
        """A robot's episode to the learner once it is complete with every command (or, after
        waiting for them, as it is: short of one, it is dropped), and the robot's next one started."""
        episode = link.episode
        if not (episode.ready or (waited and episode.complete)):
            return
        try:
            collected = episode.take()
        except ValueError as exc:
            self.get_logger().warning(f"robot {link.label}: {exc}")
        else:
            with self.waiting_lock:
                self.waiting += 1
            self.episodes.put(collected)
        self.maybe_start_episode(link)

    def learn_online(self) -> None:
        """The learner's thread: each complete episode of any robot into the replay and its
        updates, the actor's weights to every robot, checkpoints; until the run's steps are done."""
        while (collected := self.episodes.get()) is not None and not self.stopping.is_set():
            result = self.learner.add_episode(collected)
            with self.waiting_lock:
                self.waiting -= 1
            if not result.kept:
                continue
            self.log_metrics("online", result.metrics, self.learner.env_steps)
            self.status["robots"] = self.steps_by_robot()
            self.publish_status()  # each learnt episode as it comes: what a fleet's rate is measured by
            if self.learner.episodes_done % self.weights_every_episodes == 0 or result.finished:
                self.publish_weights()
            if result.save:
                self.save_online()
            if result.finished:
                self.set_status("done", self.learner.env_steps, self.status["losses"])
                self.status["robots"] = self.steps_by_robot()
                return

    def steps_by_robot(self) -> dict[str, int]:
        """The env steps learnt from each robot, by its namespace."""
        return {link.label: self.learner.steps_by_robot.get(link.index, 0) for link in self.links}

    def publish_weights(self) -> None:
        """The actor's weights and exploration noise, as data (msg_adapters/weights.py), to every
        robot's policy_node."""
        msg = weights_to_msg(actor_arrays(self.agent, self.learner.env_steps), self.types)
        for link in self.links:
            link.weights_pub.publish(msg)

    def save_online(self) -> None:
        # online training continues the pretrained run unless another ``out`` is given
        out = self.out if str(self.out) != TRAINER_NODE_DEFAULTS["out"] else Path(self.checkpoint)
        self.meta.update(phase="train", env_steps=self.learner.env_steps, env_steps_by_robot=self.steps_by_robot())
        save_checkpoint(out, self.agent, self.meta)

    def close(self) -> None:
        """End the learner's thread after the update it is in (spin_node calls this at shutdown):
        a thread cut off inside torch or a publish as the process exits aborts it."""
        if self.mode == "online" and self.worker is not None:
            self.stopping.set()
            self.episodes.put(None)
            self.worker.join(timeout=60)


def check_robot_names(names: list[str]) -> list[str]:
    """The ``robots`` parameter: distinct namespaces ("" for the node's own, alone); a
    ValueError naming the bad one."""
    names = [n.rstrip("/") if n != "/" else "" for n in names] or [""]
    for n in names:
        if n and not re.fullmatch(r"/?[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*", n):
            raise ValueError(f"parameter robots: {n!r} is not a namespace (e.g. /robot_1)")
    if len(set(names)) != len(names) or ("" in names and len(names) > 1):
        raise ValueError(f'parameter robots: expected distinct namespaces ("" only alone), got {names}')
    return names


class RobotLink:
    """One robot's topics and services as the trainer uses them, under its namespace, and the
    episode they are filling."""

    def __init__(self, node: TrainerNode, index: int, name: str, episode_length: int) -> None:
        self.index, self.name = index, name
        self.label = name or node.get_namespace()
        self.episode = RobotEpisode(index, self.label, episode_length)
        self.skill_pub = node.create_publisher(Int32, self.topic("skill"), latched_qos())
        self.weights_pub = node.create_publisher(UInt8MultiArray, self.topic("actor_weights"), latched_qos())
        # deep queues: a robot's whole episode can arrive while the learner holds the GIL
        node.create_subscription(
            JointState,
            self.topic("joint_states"),
            lambda m, info: node.on_robot_state(self, m, info),
            reliable_qos(depth=1000),
        )
        self.commands_sub = node.create_subscription(
            Float64MultiArray,
            self.topic("commands"),
            lambda m, info: node.on_robot_command(self, m, info),
            reliable_qos(depth=1000),
        )
        self.reset_client = node.create_client(Trigger, self.topic("reset"), qos_profile=service_qos())

    def policy_matched(self) -> bool:
        """Whether the robot's policy hears the skill and its commands reach here: before discovery
        has matched both (a node still starting on a loaded machine), an episode would be dropped
        for want of its commands."""
        return self.skill_pub.get_subscription_count() > 0 and self.commands_sub.get_publisher_count() > 0

    def topic(self, name: str) -> str:
        """``name`` under this robot's namespace (relative to the node's own for "")."""
        return f"{self.name}/{name}" if self.name else name


def main(args: list[str] | None = None) -> None:
    raise SystemExit(spin_node(TrainerNode, args))


if __name__ == "__main__":
    main()
