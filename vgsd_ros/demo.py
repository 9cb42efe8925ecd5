"""``vgsd demo``: the node graph switching between learned skills, recorded to a bag.

Starts sim_node, policy_node and skill_reward_node as separate processes; publishes each skill on
``skill`` for one episode; records every topic to ``OUT/demo_bag`` (MCAP, opens in Foxglove);
prints a table per skill. PointMass: ``OUT/trajectories.png`` over the prior data, and the modes
each skill reproduced. Kitchen (a run pretrained on video): ``OUT/contact_sheet.png``, a row of
camera frames per skill, and the tasks each skill achieved.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

from msg_adapters import image_to_array, stamp_to_ns
from vgsd_ros.nodes.common import DISCOVERY_VAR
from vgsd_ros.paths import resolve_shipped, shipped_path

SHIPPED_CHECKPOINT = "checkpoints/pointmass_cardinal"

RECORDED = {
    "joint_states": "sensor_msgs/msg/JointState",
    "commands": "std_msgs/msg/Float64MultiArray",
    "skill": "std_msgs/msg/Int32",
    "intrinsic_reward": "std_msgs/msg/Float32",
    "skill_estimate": "std_msgs/msg/Int32",
    "episode": "std_msgs/msg/String",
    "object_states": "sensor_msgs/msg/JointState",
    "camera/image_raw": "sensor_msgs/msg/Image",
    "camera/camera_info": "sensor_msgs/msg/CameraInfo",
}


def start_node(module: str, params: dict, log_dir: Path, namespace: str = "", log_suffix: str = "") -> subprocess.Popen:
    """The node ``module`` of this package as a process of its own (in ``namespace``), its
    output to ``LOG_DIR/[NAMESPACE_]MODULE[_SUFFIX].log``."""
    cmd = [sys.executable, "-m", f"vgsd_ros.nodes.{module}", "--ros-args"]
    if namespace:
        cmd += ["-r", f"__ns:={namespace}"]
    for k, v in params.items():
        cmd += ["-p", f"{k}:={v}"]
    stem = "_".join(part for part in (namespace.strip("/").replace("/", "_"), module, log_suffix) if part)
    log = open(log_dir / f"{stem}.log", "w")
    return subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=os.environ.copy())


def stop_nodes(procs: list[subprocess.Popen]) -> None:
    """SIGINT (the nodes' clean shutdown path), then terminate whatever is left."""
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    deadline = time.monotonic() + 10
    for p in procs:
        try:
            p.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


class DemoDriver:
    """An rclpy node that drives the skills and records every topic of the graph raw."""

    def __init__(self, bag_path: Path, period_s: float) -> None:
        import rclpy
        from lifecycle_msgs.srv import ChangeState
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.serialization import deserialize_message
        from sensor_msgs.msg import Image, JointState
        from std_msgs.msg import Float32, Int32, String
        from std_srvs.srv import Trigger

        from vgsd_ros.data.bag_writer import BagWriter
        from vgsd_ros.nodes.bag_player import message_class
        from vgsd_ros.nodes.common import latched_qos, reliable_qos, sensor_qos, service_qos

        self._deserialize = deserialize_message
        self._types = {
            "joint_states": JointState,
            "object_states": JointState,
            "intrinsic_reward": Float32,
            "skill_estimate": Int32,
            "episode": String,
            "camera/image_raw": Image,
        }
        self.Trigger, self.Int32 = Trigger, Int32
        self.node = rclpy.create_node("vgsd_demo")
        self.period_ns = int(period_s * 1e9)
        self.bag = BagWriter(bag_path).__enter__()
        self.lock = threading.Lock()
        self.states: list[tuple[int, int, np.ndarray]] = []  # (stamp, received, position)
        self.stamped: dict[str, dict[int, np.ndarray]] = {"object_states": {}, "camera/image_raw": {}}  # by stamp
        self.scalars: dict[str, list] = {"intrinsic_reward": [], "skill_estimate": []}
        self.command_times: list[int] = []  # when each command arrived
        self.episodes: list[dict] = []
        for topic, msgtype in RECORDED.items():
            qos = sensor_qos() if topic.startswith("camera") else reliable_qos(depth=100)
            self.node.create_subscription(message_class(msgtype), topic, self._make_cb(topic, msgtype), qos, raw=True)
        self.skill_pub = self.node.create_publisher(Int32, "skill", latched_qos())
        self.reset = self.node.create_client(Trigger, "reset", qos_profile=service_qos())
        self.policy_state = self.node.create_client(ChangeState, "policy_node/change_state", qos_profile=service_qos())
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _make_cb(self, topic: str, msgtype: str):
        def cb(raw: bytes) -> None:
            t = time.time_ns()
            with self.lock:
                self.bag.write_raw("/" + topic, msgtype, raw, t)
                if topic == "joint_states":
                    msg = self._deserialize(raw, self._types[topic])
                    self.states.append(
                        (stamp_to_ns(msg.header.stamp), t, np.frombuffer(msg.position, np.float64).copy())
                    )
                elif topic == "commands":
                    self.command_times.append(t)
                elif topic == "object_states":
                    msg = self._deserialize(raw, self._types[topic])
                    self.stamped[topic][stamp_to_ns(msg.header.stamp)] = np.frombuffer(msg.position, np.float64).copy()
                elif topic == "camera/image_raw":
                    msg = self._deserialize(raw, self._types[topic])
                    self.stamped[topic][stamp_to_ns(msg.header.stamp)] = np.array(image_to_array(msg))
                elif topic in ("intrinsic_reward", "skill_estimate"):
                    self.scalars[topic].append((t, self._deserialize(raw, self._types[topic]).data))

        return cb

    def _spin(self) -> None:
        from rclpy.executors import ExternalShutdownException

        try:
            self.executor.spin()
        except ExternalShutdownException:
            pass

    def _check_alive(self) -> None:
        if not self.node.context.ok():
            raise KeyboardInterrupt

    def wait_for_graph(self, timeout: float = 60.0) -> None:
        """Wait for the sim's reset and the reward node; bring the managed policy up through its
        ``~/change_state`` service (configure, then activate), as a system integrator does."""
        from lifecycle_msgs.msg import Transition
        from lifecycle_msgs.srv import ChangeState

        deadline = time.monotonic() + timeout
        self._wait(lambda: self.reset.service_is_ready() and self.policy_state.service_is_ready(), deadline)
        for transition in (Transition.TRANSITION_CONFIGURE, Transition.TRANSITION_ACTIVATE):
            future = self.policy_state.call_async(ChangeState.Request(transition=Transition(id=transition)))
            self._wait(future.done, deadline)
            if not future.result().success:
                raise RuntimeError(
                    f"policy_node refused transition {transition} (see policy_node.log in the output folder)"
                )
        # the policy and the reward node each listen on skill twice (latched and volatile)
        self._wait(lambda: self.skill_pub.get_subscription_count() >= 4, deadline)
        time.sleep(1.0)  # a writer matches its readers before they all match it: give discovery a moment

    def _wait(self, ready, deadline: float) -> None:
        while time.monotonic() < deadline:
            self._check_alive()
            if ready():
                return
            time.sleep(0.1)
        raise RuntimeError("the node graph did not come up in time (see the node logs in the output folder)")

    def run_skill(self, skill: int, steps: int, progress, timeout_s: float) -> dict:
        """One episode of ``skill``: the T+1 states from the reset on, and what was said meanwhile."""
        for _ in range(3):  # a reliable message right after discovery can still miss a reader
            self.skill_pub.publish(self.Int32(data=skill))
            time.sleep(0.07)
        future = self.reset.call_async(self.Trigger.Request())
        deadline = time.monotonic() + timeout_s
        while not future.done() and time.monotonic() < deadline:
            self._check_alive()
            time.sleep(0.005)
        if not future.done():
            raise RuntimeError("sim_node did not answer the reset call")
        start_ns = json.loads(future.result().message)["stamp_ns"]
        seen = 0
        while time.monotonic() < deadline:
            self._check_alive()
            with self.lock:
                states = [s for s in self.states if s[0] >= start_ns][: steps + 1]
            if len(states) > seen:
                progress(len(states) - seen)
                seen = len(states)
            if seen == steps + 1:
                break
            time.sleep(0.02)
        t_first, t_last = (states[0][1], states[-1][1]) if states else (0, 0)
        with self.lock:
            self.states = [s for s in self.states if s[0] > (states[-1][0] if states else start_ns)]
            window = {k: [v for t, v in vals if t_first <= t <= t_last] for k, vals in self.scalars.items()}
            # the commands that answered this episode's states: after its first one arrived,
            # up to the last state's answer (one control period after it at most)
            commands = sum(t_first <= t <= t_last + self.period_ns for t in self.command_times)
            stamps = [s[0] for s in states]
            stamped = {k: [v[t] for t in stamps if t in v] for k, v in self.stamped.items()}
            for v in self.stamped.values():
                v.clear()
        ep = {
            "skill": skill,
            "positions": [s[2] for s in states],
            "rewards": window["intrinsic_reward"],
            "estimates": window["skill_estimate"],
            "commands": min(commands, len(states)),
            "objects": stamped["object_states"],
            "frames": stamped["camera/image_raw"],
        }
        self.episodes.append(ep)
        return ep

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        with self.lock:
            self.bag.__exit__(None, None, None)


def run_demo(args) -> int:
    import shutil

    from tqdm import tqdm

    if not os.environ.get(DISCOVERY_VAR):
        os.environ[DISCOVERY_VAR] = "LOCALHOST"  # the demo's whole graph is on this machine
        print(f"{DISCOVERY_VAR} was unset: the demo runs its graph with LOCALHOST discovery")
    os.environ.setdefault("MUJOCO_GL", "egl")
    import rclpy

    from vgsd_ros.data.bag_reader import read_prior
    from vgsd_ros.envs import control_period_of, env_class
    from vgsd_ros.evaluation.metrics import evaluate_skills, mode_mean_paths
    from vgsd_ros.evaluation.plots import plot_trajectories
    from vgsd_ros.learning.checkpoint import load_checkpoint

    t0 = time.perf_counter()
    checkpoint = Path(args.checkpoint) if args.checkpoint else shipped_path(SHIPPED_CHECKPOINT)
    agent, meta = load_checkpoint(checkpoint)
    video = meta.get("observation") == "features"
    prior_path = Path(args.prior) if args.prior else resolve_shipped(meta["prior"][0])
    prior = None if video else read_prior(prior_path, joint_names=agent.cfg.joint_names)
    env_name = agent.cfg.env
    rate_hz = args.rate_hz or 1.0 / control_period_of(env_name)  # real time by default
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    bag_path = out / "demo_bag"
    if bag_path.exists():
        shutil.rmtree(bag_path)
    T = env_class(env_name).episode_length
    skills = agent.live_skills
    print(
        f"checkpoint {checkpoint}: skills {skills} (of K = {agent.num_skills}); prior {prior_path}; graph at "
        f"{rate_hz:g} Hz"
    )
    sim = {"env": env_name, "rate_hz": rate_hz, "auto_reset": "false", "publish_images": "true"}
    if video:  # the camera as the prior was recorded
        height, width = meta["frame_size"]
        sim |= {"image_width": width, "image_height": height}

    procs = [
        start_node("sim_node", sim, out),
        start_node(
            "policy_node", {"checkpoint": str(checkpoint), "autostart": "false"}, out
        ),  # the driver activates it
        start_node("skill_reward_node", {"checkpoint": str(checkpoint)}, out),
    ]
    rclpy.init()
    driver = None
    try:
        driver = DemoDriver(bag_path, 1.0 / rate_hz)
        print("starting sim_node, policy_node, skill_reward_node ...")
        driver.wait_for_graph()
        with tqdm(total=len(skills) * (T + 1), desc="skills", unit="step", dynamic_ncols=True) as bar:
            for z in skills:
                bar.set_postfix_str(f"skill {z}")
                driver.run_skill(z, T, bar.update, timeout_s=10 + 3 * T / rate_hz)
    except KeyboardInterrupt:
        print("\ninterrupted: stopping the graph; the bag so far is kept")
        return 130
    finally:
        if driver is not None:
            driver.close()
        stop_nodes(procs)
        if rclpy.ok():
            rclpy.shutdown()

    episodes = driver.episodes
    if video:
        return _kitchen_report(episodes, out, bag_path, checkpoint, t0)
    paths = {e["skill"]: [np.array(e["positions"])] for e in episodes if len(e["positions"]) > 1}
    rewards = {e["skill"]: [float(np.mean(e["rewards"]))] for e in episodes if e["rewards"]}
    metrics = evaluate_skills(paths, mode_mean_paths(prior.episodes, prior.labels), rewards)
    print()
    print(
        "| skill | steps | commands answered | end (x, y) m | prior mode | path distance m | mean intrinsic "
        "reward | q_enc reads |"
    )
    print("|---|---|---|---|---|---|---|---|")
    by_skill = {s["skill"]: s for s in metrics["skills"]}
    for e in episodes:
        s = by_skill.get(e["skill"])
        if s is None:  # no state came back for this skill
            print(f"| {e['skill']} | 0 | 0 | - | none | - | - | - |")
            continue
        est = max(set(e["estimates"]), key=e["estimates"].count) if e["estimates"] else "-"
        reward = f"{s['mean_intrinsic_reward']:+.3f}" if s["mean_intrinsic_reward"] is not None else "-"
        print(
            f"| {s['skill']} | {len(e['positions']) - 1} | {e['commands']}/{len(e['positions'])} | "
            f"({s['end'][0]:+.2f}, {s['end'][1]:+.2f}) | "
            f"{s['mode'] or 'none'} | {s['path_distance']:.3f} | {reward} | {est} |"
        )
    covered = [m for m, v in metrics["modes"].items() if v["skills"]]
    answered = sum(e["commands"] for e in episodes)
    states = sum(len(e["positions"]) for e in episodes)
    metrics["commands_answered"] = {"commands": answered, "states": states}
    print(f"\nprior modes reproduced: {len(covered)}/{len(metrics['modes'])} ({', '.join(covered)})")
    print(f"commands answered per state: {answered}/{states} ({answered / max(states, 1):.0%})")
    plot_trajectories(
        out / "trajectories.png",
        prior.episodes,
        paths,
        {s["skill"]: s["mode"] for s in metrics["skills"]},
        title=f"vgsd demo: {checkpoint.name} over {prior_path.name}",
    )
    (out / "demo_metrics.json").write_text(json.dumps(metrics, indent=2))
    print(f"bag: {bag_path}  plot: {out / 'trajectories.png'}  ({time.perf_counter() - t0:.0f} s)")
    expected = min(len(skills), len(metrics["modes"]))
    if len(covered) < expected:
        missed = [
            f"skill {s['skill']} ended at ({s['end'][0]:+.2f}, {s['end'][1]:+.2f}), on no mode"
            for s in metrics["skills"]
            if not s["mode"]
        ]
        print(
            f"FAILED: {len(covered)} prior modes reproduced, {expected} expected (the checkpoint's "
            f"{len(skills)} live skills "
            f"over {len(metrics['modes'])} modes); {'; '.join(missed) or 'skills share modes'}. "
            f"Commands answered {answered} of {states} states (see {out}/policy_node.log).",
            file=sys.stderr,
        )
        return 1
    return 0


def _kitchen_report(episodes: list[dict], out: Path, bag_path: Path, checkpoint: Path, t0: float) -> int:
    """Which tasks each skill achieved in its episode, and a contact sheet of the camera."""
    from vgsd_ros.envs.kitchen import tasks_achieved
    from vgsd_ros.evaluation.plots import contact_sheet

    print()
    print("| skill | steps | commands answered | tasks achieved | mean intrinsic reward | q_enc reads |")
    print("|---|---|---|---|---|---|")
    rows = []
    for e in episodes:
        done = tasks_achieved(np.stack(e["objects"])) if e["objects"] else []
        est = max(set(e["estimates"]), key=e["estimates"].count) if e["estimates"] else "-"
        reward = f"{np.mean(e['rewards']):+.3f}" if e["rewards"] else "-"
        print(
            f"| {e['skill']} | {len(e['positions']) - 1} | {e['commands']}/{len(e['positions'])} | "
            f"{', '.join(done) or 'none'} | {reward} | {est} |"
        )
        rows.append({"skill": e["skill"], "steps": len(e["positions"]) - 1, "commands": e["commands"], "tasks": done})
    answered, states = sum(e["commands"] for e in episodes), sum(len(e["positions"]) for e in episodes)
    print(f"\ncommands answered per state: {answered}/{states} ({answered / max(states, 1):.0%})")
    with_frames = [e for e in episodes if e["frames"]]
    if with_frames:
        contact_sheet(
            out / "contact_sheet.png",
            [np.stack(e["frames"]) for e in with_frames],
            [f"skill {e['skill']}" for e in with_frames],
        )
    (out / "demo_metrics.json").write_text(
        json.dumps({"skills": rows, "commands_answered": {"commands": answered, "states": states}}, indent=2)
    )
    print(f"bag: {bag_path}  contact sheet: {out / 'contact_sheet.png'}  ({time.perf_counter() - t0:.0f} s)")
    return 0
