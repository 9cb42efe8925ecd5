"""Franka Kitchen: the model on the installed mujoco, the experts, sim_node, and prior bags."""

import numpy as np
import pytest

from vgsd_ros.data.kitchen_experts import rollout_kitchen_expert
from vgsd_ros.envs.kitchen import OBJECT_JOINTS, ROBOT_JOINTS, TASKS, Kitchen


@pytest.fixture(scope="module")
def kitchen():
    env = Kitchen()
    yield env
    env.close()


def test_kitchen_loads_and_steps(kitchen):
    q = kitchen.reset(seed=3)
    assert q.shape == (9,) and kitchen.joint_names == ROBOT_JOINTS
    assert kitchen.object_positions().shape == (len(OBJECT_JOINTS),)
    assert kitchen.control_period == pytest.approx(0.08)
    a = np.zeros(9)
    a[0] = 0.5  # joint 1 at 1 rad/s for 5 steps
    for _ in range(5):
        kitchen.step(a)
    assert kitchen.joint_positions()[0] - q[0] == pytest.approx(0.4, abs=0.08)
    assert not any(kitchen.task_solved(t) for t in TASKS)


def test_start_pose_is_perturbed_per_seed(kitchen):
    a, b, a2 = kitchen.reset(seed=1), kitchen.reset(seed=2), kitchen.reset(seed=1)
    np.testing.assert_array_equal(a, a2)
    assert 0 < np.abs(a - b).max() <= 0.04


def test_lean_geometry_changes_the_picture_only(kitchen):
    """Lean visual geometry: the same physics to the bit (the decimated meshes never collide and
    the bodies' inertias are the model's own), a frame within a few levels of the full one, and a
    tenth of the arm's visual faces."""
    full = Kitchen(lean_geometry=False)
    try:
        m, f = kitchen.model, full.model
        for field in ("body_mass", "body_inertia", "body_ipos", "geom_contype", "geom_conaffinity"):
            np.testing.assert_array_equal(getattr(m, field), getattr(f, field), err_msg=field)
        colliding = (f.geom_contype | f.geom_conaffinity) != 0
        np.testing.assert_array_equal(m.geom_size[colliding], f.geom_size[colliding])
        np.testing.assert_array_equal(m.geom_pos[colliding], f.geom_pos[colliding])
        assert m.nmeshface < 0.2 * f.nmeshface
        rng = np.random.default_rng(0)
        kitchen.reset(seed=4), full.reset(seed=4)
        for _ in range(20):
            a = rng.uniform(-1, 1, 9)
            np.testing.assert_array_equal(kitchen.step(a), full.step(a))
        np.testing.assert_array_equal(kitchen.data.qpos, full.data.qpos)
        diff = np.abs(kitchen.render(84, 84).astype(float) - full.render(84, 84).astype(float))
        assert 0 < diff.mean() < 2.0  # levels of 255, over every pixel and channel
    finally:
        full.close()


def test_kitchen_rejects_bad_actions(kitchen):
    with pytest.raises(ValueError, match="expected 9 values"):
        kitchen.step(np.zeros(7))
    with pytest.raises(ValueError, match="finite"):
        kitchen.step(np.full(9, np.nan))


def test_render_is_the_requested_size(kitchen):
    img = kitchen.render(96, 64)
    assert img.shape == (64, 96, 3) and img.dtype == np.uint8 and img.std() > 10


def test_unknown_task_and_camera_are_clear_errors(kitchen):
    with pytest.raises(ValueError, match="task: expected one of"):
        kitchen.task_solved("make_tea")
    with pytest.raises(ValueError, match="camera: expected 'default' or one of"):
        Kitchen(camera="nope")


@pytest.mark.parametrize("task", TASKS)
def test_expert_solves_its_task(kitchen, task):
    for seed in (0, 1):
        r = rollout_kitchen_expert(kitchen, task, seed)
        assert r["success"], f"{task} seed {seed}: final object state {r['objects'][-1]}"
        assert r["joints"].shape == (TASKS[task].episode_length + 1, 9)


def test_left_door_episodes_are_longer_and_steps_override_them(kitchen):
    # the robot's own episodes are as long as the longest task's, the other tasks keep R3M's 50
    assert TASKS["ldoor_open"].episode_length == 60 and kitchen.episode_length == 60
    assert {t.episode_length for n, t in TASKS.items() if n != "ldoor_open"} == {50}
    r = rollout_kitchen_expert(kitchen, "ldoor_open", 0, steps=20)
    assert r["joints"].shape == (21, 9) and not r["success"]  # the door is only ajar by step 20


def test_prior_bag_reads_back(tmp_path):
    from vgsd_ros.data.bag_reader import read_prior
    from vgsd_ros.data.kitchen_prior import write_kitchen_prior

    bag = tmp_path / "kitchen_prior"
    report = write_kitchen_prior(["light_on", "ldoor_open"], 1, bag, width=32, height=24, compressed="png")
    assert report.episodes == {"light_on": 1, "ldoor_open": 1}
    video = read_prior(bag, topic="camera/image_raw", image_size=(24, 32))
    assert video.labels == ["light_on", "ldoor_open"]
    assert [len(e) for e in video.episodes] == [51, 61]  # each task's own episode length
    assert video.episodes[0].shape[1:] == (24, 32, 3)
    states = read_prior(bag, topic="joint_states")
    assert tuple(states.joint_names) == ROBOT_JOINTS and [len(e) for e in states.episodes] == [51, 61]
    objects = read_prior(bag, topic="object_states")
    light = objects.joint_names.index("light_switch")
    assert objects.episodes[0][-1, light] < -0.6  # the light went on in the recorded episode
    assert objects.episodes[1][-1, objects.joint_names.index("left_hinge_cabinet")] < -1.01  # and the left door opened


def test_sim_node_kitchen_publishes_camera_and_objects(tmp_path):
    from graph_utils import GraphHarness, NodeProcess
    from sensor_msgs.msg import CameraInfo, Image, JointState

    from msg_adapters import camera_info_to_intrinsics, image_to_array, intrinsics_from_fovy
    from vgsd_ros.nodes.common import reliable_qos, sensor_qos

    graph = GraphHarness()
    sim = NodeProcess("sim_node", {"env": "kitchen", "image_width": 40, "image_height": 30}, tmp_path)
    images, infos, joints, objects = [], [], [], []
    graph.node.create_subscription(Image, "camera/image_raw", images.append, sensor_qos())
    graph.node.create_subscription(CameraInfo, "camera/camera_info", infos.append, sensor_qos())
    graph.node.create_subscription(JointState, "joint_states", joints.append, reliable_qos())
    graph.node.create_subscription(JointState, "object_states", objects.append, reliable_qos())
    try:
        graph.wait_for(lambda: min(len(images), len(infos), len(joints), len(objects)) >= 3, 60, "kitchen topics")
        assert image_to_array(images[-1], expected_size=(30, 40)).shape == (30, 40, 3)
        np.testing.assert_allclose(camera_info_to_intrinsics(infos[-1]), intrinsics_from_fovy(40, 30, 45.0))
        assert tuple(joints[-1].name) == ROBOT_JOINTS and tuple(objects[-1].name) == OBJECT_JOINTS
    finally:
        code = sim.stop()
        graph.close()
    assert code == 0, sim.log()


def test_vgsd_prior_kitchen_command(tmp_path, capsys):
    from vgsd_ros.cli import main

    bag, sheet = tmp_path / "bag", tmp_path / "sheet.png"
    assert (
        main(
            [
                "prior",
                "kitchen",
                "--tasks",
                "light_on",
                "--episodes",
                "1",
                "--width",
                "24",
                "--height",
                "24",
                "--compressed",
                "jpeg",
                "--out",
                str(bag),
                "--contact-sheet",
                str(sheet),
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "light_on     expert success 1/1" in out and sheet.stat().st_size > 0
    assert main(["prior", "kitchen", "--tasks", "make_tea", "--out", str(tmp_path / "x")]) != 0


def test_commands_between_read_the_arm_speeds_and_the_grippers_last_move(kitchen):
    """Commands replayed through the arm come back from its joints: the arm's within the servos'
    lag, a finger's as the direction it last moved, held while it rests (a grasp)."""
    from vgsd_ros.envs.kitchen import VELOCITY_SCALE

    q0 = kitchen.reset(seed=0)
    commands = np.zeros((12, 9))
    commands[:, 0] = 0.5  # the first arm joint at half speed
    commands[:3, 7:] = -1.0  # close the fingers, then no command
    joints = [q0] + [kitchen.step(a) for a in commands]
    read = kitchen.commands_between(np.stack(joints))
    assert read.shape == (12, 9)
    np.testing.assert_allclose(read[3:, 0], 0.5, atol=0.05)  # after the servo's first steps
    assert np.all(read[:, 7:] == -1.0)  # closing, then closed: still the close command
    np.testing.assert_allclose(read[3:, 1:7], 0.0, atol=0.05)
    assert VELOCITY_SCALE * kitchen.control_period * 0.5 == pytest.approx(
        np.mean(np.diff(np.stack(joints)[3:, 0])), rel=0.1
    )


def test_commands_read_from_a_grasping_expert_keep_its_grasp(kitchen):
    """The microwave's handle turns in the closed fingers, pushing one open and the other shut: the
    gripper's command read from the joints stays the expert's close, and the read commands,
    replayed from the same start, open the microwave as the expert did."""
    from vgsd_ros.data.kitchen_experts import rollout_kitchen_expert

    expert = rollout_kitchen_expert(kitchen, "micro_open", seed=3)
    assert expert["success"]
    read = kitchen.commands_between(expert["joints"])
    assert np.array_equal(read[:, 7:], expert["actions"][:, 7:])
    kitchen.reset(seed=3)
    solved = 0
    for a in read:
        kitchen.step(a)
        solved += kitchen.task_solved("micro_open")
    assert solved > 5


def test_command_gains_are_the_arm_controllers_specification():
    """A command of gains · δ moves the arm's servo targets by δ in one step; the fingers' rows are
    zero (their command opens or closes, by no amount in proportion to it)."""
    env = Kitchen()
    env.reset(seed=0)
    gains = env.command_gains()
    assert gains.shape == (9, 9)
    assert not gains[7:].any()
    delta = np.array([0.01, 0.02, 0.015, 0.0, -0.01, 0.02, -0.005, 0.0, 0.0])  # joint 1 rests at its lower limit
    before = env.position_target
    env.step(delta @ gains)
    np.testing.assert_allclose((env.position_target - before)[:7], delta[:7], atol=1e-9)
    env.close()


def test_prior_through_another_camera(tmp_path):
    """`vgsd prior kitchen` through another camera: the same episode, every frame as
    ``CameraLook`` shows it; a turned view is re-rendered, not moved."""
    from vgsd_ros.cli import main
    from vgsd_ros.data.bag_reader import read_prior
    from vgsd_ros.data.camera_look import CameraLook

    common = ["prior", "kitchen", "--tasks", "light_on", "--episodes", "1", "--steps", "3", "--width", "32"]
    common += ["--height", "32", "--video-only", "--storage", "sqlite3"]
    frames = {}
    for name, options in {
        "same": [],
        "other": ["--pixel-shift=-2,1", "--colour-gain", "1.1,1.0,0.9", "--exposure", "0.8"],
        "turned": ["--view-offset=2,-1"],
    }.items():
        assert main([*common, *options, "--out", str(tmp_path / name)]) == 0
        frames[name] = read_prior(tmp_path / name, topic="camera/image_raw").episodes[0]
    look = CameraLook(shift=(-2, 1), gain=(1.1, 1.0, 0.9), exposure=0.8)
    np.testing.assert_array_equal(frames["other"], look(frames["same"]))
    assert np.abs(frames["turned"].astype(int) - frames["same"]).mean() > 1.0
    with pytest.raises(SystemExit):  # argparse: two numbers expected
        main([*common, "--pixel-shift", "1", "--out", str(tmp_path / "bad")])
    with pytest.raises(ValueError, match="turns the 'default' view only"):
        Kitchen(camera="left_cap", view_offset=(1.0, 0.0))
