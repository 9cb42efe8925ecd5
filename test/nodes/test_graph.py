"""Real nodes in separate processes, talking over DDS (localhost discovery, own domain)."""

import json
import time
from pathlib import Path

import numpy as np
import pytest
from graph_utils import GraphHarness, NodeProcess
from sensor_msgs.msg import JointState
from std_msgs.msg import Float32, Float64MultiArray, Int32, String
from std_srvs.srv import Trigger

from msg_adapters import stamp_to_ns
from vgsd_ros.data.bag_reader import read_prior
from vgsd_ros.data.prior import write_pointmass_prior
from vgsd_ros.envs import make_env
from vgsd_ros.evaluation.rollouts import rollout_skills
from vgsd_ros.learning.checkpoint import load_checkpoint
from vgsd_ros.nodes.common import reliable_qos

T = 50


class StateLog:
    def __init__(self, graph: GraphHarness) -> None:
        self.states: list[tuple[int, np.ndarray]] = []
        graph.node.create_subscription(JointState, "joint_states", self.on_state, reliable_qos(100))

    def on_state(self, msg: JointState) -> None:
        self.states.append((stamp_to_ns(msg.header.stamp), np.array(msg.position)))

    def since(self, stamp_ns: int) -> list[np.ndarray]:
        return [x for t, x in list(self.states) if t >= stamp_ns]


def run_episode(graph: GraphHarness, log: StateLog, reset, skill_pub, skill: int) -> np.ndarray:
    for _ in range(10):  # a reliable message right after discovery can still miss a reader
        skill_pub.publish(Int32(data=skill))
        time.sleep(0.1)
    start = json.loads(graph.call(reset, Trigger.Request(), timeout=30, resend_every=5).message)["stamp_ns"]
    graph.wait_for(lambda: len(log.since(start)) >= T + 1, 30, f"an episode of skill {skill}")
    return np.stack(log.since(start)[: T + 1])


def test_switching_skill_changes_where_the_point_goes(graph, tmp_path, shipped_checkpoint):
    agent, _ = load_checkpoint(shipped_checkpoint)
    expected, _ = rollout_skills(agent, make_env("pointmass"), 4)
    # skills whose end does not depend on the start noise (≤ 1 cm), so the graph must match them
    stable = {
        z: np.mean([p[-1] for p in ps], 0)
        for z, ps in expected.items()
        if max(np.linalg.norm(p[-1] - ps[0][-1]) for p in ps) < 0.05
    }
    ends = stable
    a, b = max(((i, j) for i in ends for j in ends), key=lambda ij: np.linalg.norm(ends[ij[0]] - ends[ij[1]]))
    assert np.linalg.norm(ends[a] - ends[b]) > 0.5

    sim = NodeProcess("sim_node", {"lockstep": "true", "auto_reset": "false", "publish_images": "false"}, tmp_path)
    policy = NodeProcess("policy_node", {"checkpoint": shipped_checkpoint}, tmp_path)
    try:
        log = StateLog(graph)
        skill_pub = graph.node.create_publisher(Int32, "skill", reliable_qos())
        reset = graph.node.create_client(Trigger, "reset")
        graph.wait_for(lambda: skill_pub.get_subscription_count() >= 1, 30, "policy_node on skill")
        path_a = run_episode(graph, log, reset, skill_pub, a)
        path_b = run_episode(graph, log, reset, skill_pub, b)
        # the graph does what the policy does in process (start noise is at most 1 cm)
        assert np.linalg.norm(path_a[-1] - ends[a]) < 0.15
        assert np.linalg.norm(path_b[-1] - ends[b]) < 0.15
        assert np.linalg.norm(path_a[-1] - path_b[-1]) > 0.5
    finally:
        assert sim.stop() == 0
        assert policy.stop() == 0


@pytest.mark.slow
def test_bad_messages_do_not_kill_nodes(graph, tmp_path, shipped_checkpoint):
    sim = NodeProcess("sim_node", {"lockstep": "true", "auto_reset": "false", "publish_images": "false"}, tmp_path)
    policy = NodeProcess("policy_node", {"checkpoint": shipped_checkpoint}, tmp_path)
    reward = NodeProcess("skill_reward_node", {"checkpoint": shipped_checkpoint}, tmp_path)
    try:
        node = graph.node
        commands = node.create_publisher(Float64MultiArray, "commands", reliable_qos())
        skill = node.create_publisher(Int32, "skill", reliable_qos())
        states = node.create_publisher(JointState, "joint_states", reliable_qos())
        rewards = []
        node.create_subscription(Float32, "intrinsic_reward", lambda m: rewards.append(m.data), reliable_qos(100))
        graph.wait_for(
            lambda: (
                commands.get_subscription_count() >= 1
                and skill.get_subscription_count() >= 2
                and states.get_subscription_count() >= 2
            ),
            30,
            "the nodes to subscribe",
        )

        def send_bad_inputs() -> bool:
            # sent until seen: the first messages after discovery can miss a reader still matching
            commands.publish(Float64MultiArray(data=[0.1, 0.2, 0.3]))  # wrong length
            commands.publish(Float64MultiArray(data=[float("nan"), 0.0]))  # NaN
            skill.publish(Int32(data=99))  # out of range
            states.publish(JointState(name=["elbow"], position=[1.0]))  # wrong joints
            states.publish(JointState(name=["root_x", "root_y"], position=[float("nan"), 0.0]))
            # finite, but not once standardised
            states.publish(JointState(name=["root_x", "root_y"], position=[1e308, 0.0]))
            time.sleep(0.2)
            return (
                "dropped a message on commands" in sim.log()
                and "dropped a message on skill" in policy.log()
                and "dropped a message on joint_states" in reward.log()
            )

        graph.wait_for(send_bad_inputs, 30, "the bad inputs to be logged")
        assert "expected 2 values, got 3" in sim.log()
        assert "expected an integer in [0, 7], got 99" in policy.log()
        graph.wait_for(
            lambda: "expected finite joint positions near the prior's range, got [1e+308" in policy.log(),
            10,
            "the huge state to be refused",
        )
        # still working: a valid episode runs through the whole graph
        log = StateLog(graph)
        reset = node.create_client(Trigger, "reset")
        start = json.loads(graph.call(reset, Trigger.Request(), timeout=30, resend_every=5).message)["stamp_ns"]
        graph.wait_for(lambda: len(log.since(start)) >= 10, 30, "states after the bad inputs")
        graph.wait_for(lambda: len(rewards) >= 5, 10, "intrinsic rewards")
        assert all(np.isfinite(rewards))
        assert sim.alive() and policy.alive() and reward.alive()
    finally:
        for p in (sim, policy, reward):
            assert p.stop() == 0


@pytest.mark.slow
def test_bag_player_into_live_trainer_equals_reading_the_bag(graph, tmp_path):
    bag = write_pointmass_prior("bifurcate", 12, tmp_path / "prior")
    out = tmp_path / "live_run"
    status = []
    graph.node.create_subscription(
        String, "trainer/status", lambda m: status.append(json.loads(m.data)), reliable_qos()
    )
    trainer = NodeProcess(
        "trainer_node", {"mode": "live", "out": out, "pretrain_steps": 5, "idle_timeout_s": 2.0}, tmp_path
    )
    player = None
    try:
        graph.wait_for(lambda: status, 30, "trainer status")
        player = NodeProcess("bag_player", {"bag": bag, "rate": 20.0, "wait_for_subscribers": 1}, tmp_path)
        graph.wait_for(lambda: status and status[-1]["phase"] == "done", 90, "the trainer to pretrain")
        assert player.proc.wait(timeout=30) == 0
        assert (out / "model.pt").is_file()
        live = np.load(out / "dataset.npz")
        from_file = read_prior(bag)
        episodes = sorted(k for k in live.files if k.startswith("episode_"))
        assert len(episodes) == len(from_file.episodes) == 12
        for k, want in zip(episodes, from_file.episodes):
            np.testing.assert_array_equal(live[k], want)
        assert json.loads(str(live["labels"])) == from_file.labels
    finally:
        assert trainer.stop() == 0
        if player is not None and player.alive():
            player.stop()


def robot_nodes(name: str, checkpoint: Path, log_dir: Path) -> list[NodeProcess]:
    """One robot of a fleet under namespace ``name``: its sim in lockstep, its exploring policy, its reward node."""
    log_dir.mkdir(exist_ok=True)
    ns = ["-r", f"__ns:={name}"] if name else []
    return [
        NodeProcess("sim_node", {"lockstep": "true", "auto_reset": "false", "publish_images": "false"}, log_dir, ns),
        NodeProcess("policy_node", {"checkpoint": checkpoint, "explore": "true"}, log_dir, ns),
        NodeProcess("skill_reward_node", {"checkpoint": checkpoint}, log_dir, ns),
    ]


@pytest.mark.slow
def test_online_training_over_the_live_graph(graph, tmp_path, shipped_checkpoint):
    import shutil

    run = tmp_path / "run"
    shutil.copytree(shipped_checkpoint, run)
    status = []
    graph.node.create_subscription(
        String, "trainer/status", lambda m: status.append(json.loads(m.data)), reliable_qos()
    )
    sim, policy, reward = robot_nodes("", run, tmp_path)
    trainer = NodeProcess(
        "trainer_node",
        {"mode": "online", "checkpoint": run, "train_steps": 150, "seed_frames": 100, "save_every_episodes": 2},
        tmp_path,
    )
    try:
        graph.wait_for(lambda: status and status[-1]["phase"] == "done", 120, "online training to finish")
        _, meta = load_checkpoint(run)
        _, before = load_checkpoint(shipped_checkpoint)
        # 3 episodes, learning after the 2nd (75 steps in) and the 3rd
        assert meta["env_steps"] == before["env_steps"] + 150
        assert "critic_loss" in status[-1]["losses"]
        assert "actor weights received" in policy.log()  # over DDS, not from the file
        assert "dropped" not in trainer.log()
    finally:
        for p in (trainer, sim, policy, reward):
            assert p.stop() == 0


@pytest.mark.slow
def test_a_fleet_feeds_one_learner_and_a_robot_that_stops_neither_stalls_it_nor_is_lost(
    graph, tmp_path, shipped_checkpoint
):
    from vgsd_ros.cli import main

    out = tmp_path / "fleet"
    args = ["fleet", "--robots", "2", "--steps", "1500", "--out", str(out), "--quiet", "--set", "seed_frames=100"]
    args += ["--set", "robot_timeout_s=2.0", "--stop-robot", "2", "--stop-after", "300", "--restart-after", "400"]
    assert main(args) == 0
    report = json.loads((out / "fleet.json").read_text())
    stopped, restarted = report["stopped"]["env_steps_by_robot"], report["restarted"]["env_steps_by_robot"]
    final = report["env_steps_by_robot"]
    assert report["env_steps"] == 1500 == sum(final.values())
    # while robot 2's sim was down, robot 1 went on and robot 2 gave at most what it had collected
    # (the episodes waiting for the learner and the one under way); once back, it was picked up again
    assert restarted["/robot_1"] >= stopped["/robot_1"] + 100
    assert restarted["/robot_2"] <= stopped["/robot_2"] + 4 * 50
    assert final["/robot_2"] > restarted["/robot_2"]
    _, meta = load_checkpoint(out / "run")
    _, before = load_checkpoint(shipped_checkpoint)
    assert meta["env_steps"] == before["env_steps"] + 1500 and meta["env_steps_by_robot"] == final
    for robot in ("robot_1", "robot_2"):  # each read a checkpoint of its own: the weights came over DDS
        assert "actor weights received" in (out / "logs" / f"{robot}_policy_node.log").read_text()
    assert "Traceback" not in (out / "logs" / "trainer_node.log").read_text()


def test_sim_publishes_images_and_matching_camera_info(graph, tmp_path):
    from sensor_msgs.msg import CameraInfo, Image

    from msg_adapters import camera_info_to_intrinsics, image_to_array, intrinsics_from_fovy
    from vgsd_ros.nodes.common import sensor_qos

    sim = NodeProcess("sim_node", {"rate_hz": 20.0, "image_width": 48, "image_height": 32}, tmp_path)
    images, infos = [], []
    graph.node.create_subscription(Image, "camera/image_raw", images.append, sensor_qos())
    graph.node.create_subscription(CameraInfo, "camera/camera_info", infos.append, sensor_qos())
    try:
        graph.wait_for(lambda: len(images) >= 3 and len(infos) >= 3, 30, "camera messages")
        img = image_to_array(images[-1], expected_size=(32, 48))
        assert img.shape == (32, 48, 3) and images[-1].encoding == "rgb8"
        info = infos[-1]
        assert (info.width, info.height) == (48, 32)
        np.testing.assert_allclose(camera_info_to_intrinsics(info), intrinsics_from_fovy(48, 32, 45.0))
        assert stamp_to_ns(info.header.stamp) in {stamp_to_ns(m.header.stamp) for m in images}
    finally:
        assert sim.stop() == 0


@pytest.mark.slow
def test_trainer_pretrains_from_bag_files(graph, tmp_path):
    bag = write_pointmass_prior("diagonal", 8, tmp_path / "prior")
    status = []
    graph.node.create_subscription(
        String, "trainer/status", lambda m: status.append(json.loads(m.data)), reliable_qos()
    )
    trainer = NodeProcess(
        "trainer_node",
        {"mode": "bags", "prior_bags": f"['{bag}']", "out": tmp_path / "run", "pretrain_steps": 5, "num_skills": 4},
        tmp_path,
    )
    try:
        graph.wait_for(lambda: status and status[-1]["phase"] == "done", 60, "pretraining from the bag")
        agent, meta = load_checkpoint(tmp_path / "run")
        assert agent.num_skills == 4 and meta["prior"] == [str(bag)]
        assert trainer.proc.wait(timeout=10) == 0  # the job is done: the node ends by itself
    finally:
        assert trainer.stop() == 0
    # a fatal error ends the job too, with exit 1 and the cause in its log
    broken = NodeProcess(
        "trainer_node",
        {"mode": "bags", "prior_bags": f"['{tmp_path / 'missing'}']", "out": tmp_path / "run2"},
        tmp_path,
    )
    try:
        assert broken.proc.wait(timeout=30) == 1
        assert "no such file or directory" in broken.log()
    finally:
        broken.stop()
    assert not (tmp_path / "run2").exists()


def test_sim_holds_still_when_commands_stop(graph, tmp_path):
    sim = NodeProcess(
        "sim_node",
        # an episode longer than the test: a real-time sim without auto_reset publishes no state
        # after its episode's end (2.5 s at the default length), so a test that discovered the sim
        # later than that would wait for states that never come
        {
            "rate_hz": 20.0,
            "auto_reset": "false",
            "episode_length": 100000,
            "publish_images": "false",
            "command_timeout_s": 0.3,
        },
        tmp_path,
    )
    try:
        node = graph.node
        commands = node.create_publisher(Float64MultiArray, "commands", reliable_qos())
        log = StateLog(graph)
        # a sim starting on a machine whose cores are busy can take a while to import torch and MuJoCo
        graph.wait_for(lambda: commands.get_subscription_count() >= 1 and len(log.states) > 2, 90, "sim_node")
        for _ in range(10):  # a commander at 20 Hz for 0.5 s, then gone
            commands.publish(Float64MultiArray(data=[1.0, 0.0]))
            time.sleep(0.05)
        stopped = time.monotonic()
        graph.wait_for(lambda: "holding still" in sim.log(), 10, "the command timeout")
        time.sleep(0.5)
        x_then = log.states[-1][1][0]
        time.sleep(0.5)
        assert log.states[-1][1][0] == x_then  # no step since: the stale command is not applied
        # it moved while commanded, and for at most the timeout after (a step is 2.5 cm at full speed)
        assert 0.05 < x_then < 0.025 * (0.5 + 0.3 + 0.2) / 0.05
        assert time.monotonic() - stopped < 5
    finally:
        assert sim.stop() == 0


def test_sim_runs_on_its_own_time_under_use_sim_time(graph, tmp_path):
    # the simulator is the clock source: its loop must not wait on the /clock it publishes itself
    from rosgraph_msgs.msg import Clock

    sim = NodeProcess("sim_node", {"use_sim_time": "true", "rate_hz": 20.0, "publish_images": "false"}, tmp_path)
    try:
        clock = []
        graph.node.create_subscription(Clock, "/clock", lambda m: clock.append(stamp_to_ns(m.clock)), reliable_qos())
        log = StateLog(graph)
        graph.wait_for(
            lambda: len(log.states) >= 10 and len(clock) >= 10, 30, "joint_states and /clock under use_sim_time"
        )
        assert clock == sorted(clock) and clock[-1] > clock[0]
        assert {t for t, _ in log.states} & set(clock)  # states are stamped on the sim's clock
    finally:
        assert sim.stop() == 0


def test_the_shipped_parameter_file_serves_a_namespaced_robot(graph, tmp_path, repo):
    # /**/policy_node: the file's checkpoint reaches the node under /robot1 too (a relative path,
    # resolved among the shipped files from any directory); without it the node cannot start
    args = ["-r", "__ns:=/robot1", "--params-file", str(repo / "config" / "pointmass.yaml")]
    sim = NodeProcess(
        "sim_node", {"lockstep": "true", "auto_reset": "false", "publish_images": "false"}, tmp_path, args
    )
    policy = NodeProcess("policy_node", {}, tmp_path, args)
    try:
        node = graph.node
        got = []
        node.create_subscription(
            Float64MultiArray, "/robot1/commands", lambda m: got.append(list(m.data)), reliable_qos()
        )
        from rosgraph_msgs.msg import Clock

        clock = []  # at the root under any namespace, where use_sim_time reads it
        node.create_subscription(Clock, "/clock", clock.append, reliable_qos())
        skill = node.create_publisher(Int32, "/robot1/skill", reliable_qos())
        graph.wait_for(lambda: skill.get_subscription_count() >= 1, 30, "policy_node under /robot1")
        assert "loaded checkpoints/pointmass_cardinal" in policy.log()
        # the lockstep sim and policy drive each other
        graph.wait_for(lambda: len(got) >= 3, 30, "commands from the namespaced policy")
        graph.wait_for(lambda: len(clock) >= 1, 10, "the sim's /clock")
        assert sim.alive() and policy.alive()
    finally:
        for p in (sim, policy):
            assert p.stop() == 0


def test_a_burst_of_reset_calls_is_answered_every_one(graph, tmp_path):
    from vgsd_ros.nodes.common import service_qos

    sim = NodeProcess("sim_node", {"lockstep": "true", "auto_reset": "false", "publish_images": "false"}, tmp_path)
    try:
        reset = graph.node.create_client(Trigger, "reset", qos_profile=service_qos())
        graph.wait_for(reset.service_is_ready, 30, "sim_node's reset")
        futures = [reset.call_async(Trigger.Request()) for _ in range(50)]
        graph.wait_for(lambda: all(f.done() for f in futures), 30, "50 reset answers")
        episodes = [json.loads(f.result().message)["episode"] for f in futures]
        assert sorted(episodes) == list(range(episodes[0], episodes[0] + 50))  # one new episode each
    finally:
        assert sim.stop() == 0


@pytest.mark.slow
@pytest.mark.xdist_group("video_skills_run")
def test_reward_node_reads_the_camera_for_a_video_run(graph, tmp_path, video_skills_run):
    """A run pretrained on a video-only bag: the reward node encodes each camera image with the
    run's encoder and projection, and its skill estimates are the skills of `vgsd skills`."""
    from sensor_msgs.msg import Image
    from test_video_skills import behaviour

    from msg_adapters import array_to_image
    from msg_adapters.types import rclpy_types
    from vgsd_ros.nodes.common import sensor_qos
    from vgsd_ros.pipeline import skills_run

    run, prior = video_skills_run
    skill_of = {t: v["skill"] for t, v in skills_run(run, [prior])["tasks"].items()}
    assert skill_of["right"] != skill_of["down"]

    node = NodeProcess("skill_reward_node", {"checkpoint": run}, tmp_path)
    rewards, estimates = [], []
    graph.node.create_subscription(Float32, "intrinsic_reward", lambda m: rewards.append(m.data), reliable_qos(100))
    graph.node.create_subscription(Int32, "skill_estimate", lambda m: estimates.append(m.data), reliable_qos(100))
    pub = graph.node.create_publisher(Image, "camera/image_raw", sensor_qos())
    types = rclpy_types()
    try:
        graph.wait_for(lambda: pub.get_subscription_count() > 0, 30, "the reward node's camera subscription")
        time.sleep(0.5)
        for kind in ("right", "down"):
            estimates.clear()
            for _ in range(3):
                for frame in behaviour(kind, seed=50):
                    pub.publish(array_to_image(frame, types))
                    time.sleep(0.05)
            graph.wait_for(lambda: len(estimates) >= 12, 20, f"skill estimates for {kind}")
            assert np.bincount(estimates).argmax() == skill_of[kind], (kind, estimates)
        assert rewards and np.isfinite(rewards).all()
        bad = array_to_image(np.zeros((8, 8, 3), np.uint8), types)
        bad.encoding = "yuv422"
        pub.publish(bad)
        graph.wait_for(lambda: "dropped a message on camera/image_raw" in node.log(), 10, "the bad image logged")
        assert node.alive()
    finally:
        assert node.stop() == 0
