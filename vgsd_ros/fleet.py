"""``vgsd fleet``: phase 2 with several robots feeding one learner over DDS, on this machine.

For each robot ``/robot_i`` it starts sim_node (in lockstep), policy_node (exploring) and
skill_reward_node under that namespace, each robot with its own copy of the checkpoint, and one
trainer_node in ``online`` mode with ``robots`` set to their namespaces, training a copy of its
own (``OUT/run``): the policies get the learner's weights over DDS only, never from its files.
It follows ``trainer/status`` until the run's steps are done and writes ``OUT/fleet.json``: the
env steps a second the learner received once it learnt (after the seed steps), and each robot's
share. ``--stop-robot I --stop-after S`` stops robot I's sim once the learner has S of the run's
env steps (the others go on), and ``--restart-after R`` starts it again R env steps later (it
is picked up again). What
``launch/fleet.launch.py`` starts, without ``ros2 launch``.
"""

from __future__ import annotations

import json
import os
import shutil
import threading
import time
from pathlib import Path

from vgsd_ros.demo import start_node, stop_nodes
from vgsd_ros.nodes.common import DISCOVERY_VAR

ROBOT_NODES = ("sim_node", "policy_node", "skill_reward_node")


def robot_names(count: int) -> list[str]:
    """The fleet's namespaces: /robot_1 … /robot_N (as launch/fleet.launch.py names them)."""
    if count < 1:
        raise ValueError(f"--robots: expected at least 1 robot, got {count}")
    return [f"/robot_{i}" for i in range(1, count + 1)]


def robot_params(node: str, checkpoint: Path, sim: dict) -> dict:
    """One robot's node's parameters: the sim in lockstep, resets only when the trainer asks."""
    if node == "sim_node":
        return {"lockstep": "true", "auto_reset": "false", "publish_images": "false", **sim}
    if node == "policy_node":
        return {"checkpoint": str(checkpoint), "explore": "true"}
    return {"checkpoint": str(checkpoint)}


class StatusFollower:
    """An rclpy node keeping each ``trainer/status`` of the trainer training ``checkpoint`` with
    the time it came (another graph in the domain has trainers of its own)."""

    def __init__(self, checkpoint: str) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from std_msgs.msg import String

        from vgsd_ros.nodes.common import reliable_qos

        self.node = rclpy.create_node("vgsd_fleet")
        self.checkpoint = checkpoint
        self.lock = threading.Lock()
        self.statuses: list[tuple[float, dict]] = []
        self.node.create_subscription(String, "trainer/status", self._on_status, reliable_qos(depth=1000))
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _on_status(self, msg) -> None:
        status = json.loads(msg.data)
        if status.get("checkpoint") != self.checkpoint:
            return
        with self.lock:
            self.statuses.append((time.monotonic(), status))

    def _spin(self) -> None:
        from rclpy.executors import ExternalShutdownException

        try:
            self.executor.spin()
        except ExternalShutdownException:
            pass

    def latest(self) -> dict:
        with self.lock:
            return self.statuses[-1][1] if self.statuses else {}

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


def learner_rate(statuses: list[tuple[float, dict]], from_step: int) -> tuple[float, int, float]:
    """Env steps a second the learner received after ``from_step`` (steps, seconds with them):
    from the first status at or past it to the last."""
    learnt = [(t, s["step"]) for t, s in statuses if s.get("phase") in ("online", "done") and s["step"] >= from_step]
    if len(learnt) < 2 or learnt[-1][0] <= learnt[0][0]:
        return 0.0, 0, 0.0
    steps, seconds = learnt[-1][1] - learnt[0][1], learnt[-1][0] - learnt[0][0]
    return steps / seconds, steps, seconds


def run_fleet(
    robots: int,
    checkpoint: Path,
    out: Path,
    steps: int,
    *,
    trainer_params: dict | None = None,
    sim_params: dict | None = None,
    stop_robot: int | None = None,
    stop_after: int = 0,
    restart_after: int | None = None,
    timeout_s: float = 3600.0,
    quiet: bool = False,
) -> dict:
    """Phase 2 from ``checkpoint`` with ``robots`` robots for ``steps`` env steps in all; returns
    (and writes to ``OUT/fleet.json``) what the learner received."""
    import rclpy
    from tqdm import tqdm

    from vgsd_ros.learning.checkpoint import load_checkpoint, resolve_model_path

    if not os.environ.get(DISCOVERY_VAR):
        os.environ[DISCOVERY_VAR] = "LOCALHOST"  # the whole fleet runs on this machine
        print(f"{DISCOVERY_VAR} was unset: the fleet runs with LOCALHOST discovery")
    names = robot_names(robots)
    if stop_robot is not None and not 1 <= stop_robot <= robots:
        raise ValueError(f"--stop-robot: expected a robot 1 … {robots}, got {stop_robot}")
    source = resolve_model_path(checkpoint).parent
    agent, meta = load_checkpoint(source)
    start_steps = int(meta.get("env_steps", 0))
    params = {"seed_frames": agent.cfg.seed_frames, **(trainer_params or {})}
    learn_from = start_steps + min(int(params["seed_frames"]), steps // 2)  # as OnlineLearner starts
    out.mkdir(parents=True, exist_ok=True)
    run = out / "run"
    copies = [out / name.strip("/") / "checkpoint" for name in names]
    for target in (run, *copies):  # the learner's run and each robot's own copy: no file is shared
        if target.exists():
            shutil.rmtree(target)
        shutil.copytree(source, target, ignore=shutil.ignore_patterns("replay.npz", "eval*", "tb"))
    logs = out / "logs"
    logs.mkdir(exist_ok=True)
    procs: dict[str, object] = {}
    for name, copy in zip(names, copies):
        for node in ROBOT_NODES:
            procs[f"{name}/{node}"] = start_node(node, robot_params(node, copy, sim_params or {}), logs, namespace=name)
    trainer = {
        "mode": "online",
        "checkpoint": str(run),
        "out": str(run),
        "train_steps": steps,
        "robots": "[" + ",".join(f"'{n}'" for n in names) + "]",
        **params,
    }
    procs["trainer_node"] = start_node("trainer_node", trainer, logs)
    rclpy.init()
    follower = None
    stopped_at = None  # the sim stopped, while it is down
    events: dict[str, dict] = {}  # what each robot had given when one was stopped and restarted
    t0 = time.monotonic()
    try:
        follower = StatusFollower(trainer["checkpoint"])
        with tqdm(total=steps, desc=f"fleet of {robots}", unit="step", disable=quiet, dynamic_ncols=True) as bar:
            while True:
                status = follower.latest()
                learnt = status.get("step", start_steps) - start_steps
                bar.n = max(0, learnt)
                bar.refresh()
                if status.get("phase") == "done":
                    break
                if status.get("phase") == "error":
                    raise RuntimeError(
                        f"trainer_node: {status['losses'].get('error')} (see {logs / 'trainer_node.log'})"
                    )
                dead = [k for k, p in procs.items() if p.poll() is not None and k != stopped_at]
                if dead:
                    raise RuntimeError(f"{', '.join(dead)} stopped (see its log in {logs})")
                if stop_robot is not None and "stopped" not in events and learnt >= stop_after:
                    stopped_at = f"{names[stop_robot - 1]}/sim_node"
                    stop_nodes([procs[stopped_at]])
                    events["stopped"] = {"env_steps": learnt, "env_steps_by_robot": status.get("robots", {})}
                    print(f"\nstopped {stopped_at} at {learnt} env steps; the other robots go on")
                if (
                    "stopped" in events
                    and restart_after is not None
                    and "restarted" not in events
                    and learnt >= events["stopped"]["env_steps"] + restart_after
                ):
                    name = names[stop_robot - 1]
                    sim = robot_params("sim_node", copies[stop_robot - 1], sim_params or {})
                    procs[stopped_at] = start_node("sim_node", sim, logs, namespace=name, log_suffix="restarted")
                    stopped_at = None
                    events["restarted"] = {"env_steps": learnt, "env_steps_by_robot": status.get("robots", {})}
                    print(f"\nrestarted {name}/sim_node at {learnt} env steps")
                if time.monotonic() - t0 > timeout_s:
                    raise RuntimeError(f"the fleet did not finish {steps} steps in {timeout_s:g} s")
                time.sleep(0.2)
        with follower.lock:
            statuses = list(follower.statuses)
    finally:
        if follower is not None:
            follower.close()
        stop_nodes(list(procs.values()))
        if rclpy.ok():
            rclpy.shutdown()
    rate, learnt, seconds = learner_rate(statuses, learn_from)
    final = statuses[-1][1]
    report = {
        "robots": robots,
        "env_steps": final["step"] - start_steps,
        "env_steps_by_robot": final.get("robots", {}),
        "learner_env_steps_per_s": round(rate, 2),
        "measured_steps": learnt,
        "measured_seconds": round(seconds, 2),
        "wall_seconds": round(time.monotonic() - t0, 1),
        "run": str(run),
        "stopped_robot": None if stop_robot is None else names[stop_robot - 1],
        **events,
    }
    (out / "fleet.json").write_text(json.dumps(report, indent=2) + "\n")
    return report
