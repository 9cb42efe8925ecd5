"""sim_node with env kitchen in lockstep against a bare step + render loop, per image size.

    MUJOCO_GL=egl ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST .venv/bin/python benchmarks/kitchen_sim.py

The bare loop is the same Kitchen stepped and rendered in this process. The node runs in its own
process; this script drives it as a policy would (a command on every joint_states it publishes)
and counts the states and images that come back. Writes benchmarks/kitchen_sim.json.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def bare_loop(size: int, steps: int) -> float:
    """Steps per second of Kitchen.step + render(size, size) in one process."""
    from vgsd_ros.envs.kitchen import Kitchen

    env = Kitchen()
    zero = np.zeros(env.action_spec.dim)
    env.render(size, size)
    t = time.perf_counter()
    for _ in range(steps):
        env.step(zero)
        env.render(size, size)
        env.joint_positions()
    rate = steps / (time.perf_counter() - t)
    env.close()
    return rate


def node_lockstep(size: int, steps: int, timeout: float = 300.0) -> dict[str, float]:
    """States per second from sim_node (lockstep) driven by a command per state."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import Image, JointState
    from std_msgs.msg import Float64MultiArray

    from vgsd_ros.nodes.common import reliable_qos, sensor_qos

    cmd = [
        sys.executable,
        "-m",
        "vgsd_ros.nodes.sim_node",
        "--ros-args",
        "-p",
        "env:=kitchen",
        "-p",
        "lockstep:=true",
        "-p",
        f"image_width:={size}",
        "-p",
        f"image_height:={size}",
        "-p",
        "episode_length:=100000",
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    ctx = Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("kitchen_bench", context=ctx)
    pub = node.create_publisher(Float64MultiArray, "commands", reliable_qos())
    counts = {"states": 0, "images": 0}
    times: list[float] = []
    done = threading.Event()

    def on_state(msg: JointState) -> None:
        counts["states"] += 1
        times.append(time.perf_counter())
        if counts["states"] > steps + 5:
            done.set()
            return
        pub.publish(Float64MultiArray(data=[0.0] * 9))

    def on_image(msg: Image) -> None:
        if (msg.width, msg.height) == (size, size):
            counts["images"] += 1

    node.create_subscription(JointState, "joint_states", on_state, reliable_qos())
    node.create_subscription(Image, "camera/image_raw", on_image, sensor_qos())
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    try:
        # the node re-publishes its state every second until a command comes: the loop starts itself
        if not done.wait(timeout):
            raise RuntimeError(f"sim_node gave {counts['states']} states in {timeout} s")
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        proc.terminate()
        proc.wait(timeout=20)
    # skip the first five (start-up, heartbeat) intervals
    t = np.array(times[5 : steps + 5])
    return {"rate": (len(t) - 1) / (t[-1] - t[0]), "images": counts["images"], "states": counts["states"]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[84, 128, 224])
    ap.add_argument("--steps", type=int, default=150)
    ap.add_argument("--out", default=str(ROOT / "benchmarks/kitchen_sim.json"))
    args = ap.parse_args()
    if os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") != "LOCALHOST":
        print("set ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST first", file=sys.stderr)
        return 2
    os.environ.setdefault("MUJOCO_GL", "egl")
    report = {}
    for size in args.sizes:
        bare = bare_loop(size, args.steps)
        node = node_lockstep(size, args.steps)
        report[f"{size}x{size}"] = {
            "bare step+render Hz": round(bare, 2),
            "sim_node lockstep Hz": round(node["rate"], 2),
            "ratio": round(node["rate"] / bare, 3),
            "real time (12.5 Hz)": bool(node["rate"] >= 12.5),
            "images received": node["images"],
        }
        print(
            f"{size}x{size}: bare {bare:.1f} Hz, sim_node lockstep {node['rate']:.1f} Hz "
            f"({node['rate'] / bare:.2f}×), {node['images']} images for {node['states']} states"
        )
    Path(args.out).write_text(json.dumps(report, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
