"""Reading a video's joints off its frames, from what the robot sees of itself
(learning/joint_reading.py), and where phase 2's demonstrations take their joints from."""

from pathlib import Path

import numpy as np
import pytest

from vgsd_ros.data.bag_reader import PriorData
from vgsd_ros.envs.kitchen import Kitchen
from vgsd_ros.envs.pointmass import PointMass
from vgsd_ros.learning.config import VGSDConfig
from vgsd_ros.learning.joint_reading import (
    JointReader,
    VideoJointReading,
    compared,
    compared_posture,
    explained_variance,
    save_readings,
    smoothed,
)
from vgsd_ros.learning.prior_demos import demo_joint_source, imitated_commands


def test_the_reader_learns_joints_it_was_not_shown():
    """Fitted on frames that show the joints (a bright square whose place is two joints' values),
    it reads held-out frames' joints far better than their mean does, and refining goes on from
    what it learnt."""
    rng = np.random.default_rng(0)
    q = rng.uniform(0.0, 1.0, (600, 2))
    frames = np.zeros((600, 24, 24, 3), np.uint8)
    for f, (r, c) in zip(frames, (3 + q * 16).astype(int)):
        f[r : r + 4, c : c + 4] = 255
    reader = JointReader(frames[:500], q[:500], 400, rng)
    baseline = np.abs(q[500:] - q[:500].mean(0)).mean()
    err = np.abs(reader(frames[500:]) - q[500:]).mean()
    assert err < 0.3 * baseline
    reader.refine(frames[:500], q[:500], 200)
    assert np.abs(reader(frames[500:]) - q[500:]).mean() < 0.3 * baseline


def _blob(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A toy camera: a soft bright spot whose place is two joints' values (each in [0, 1])."""
    q = np.clip(q, 0.0, 1.0)
    r, c = 4 + q * 16
    y, x = np.mgrid[:24, :24]
    spot = 255 * np.exp(-((y - r) ** 2 + (x - c) ** 2) / 8.0)
    return np.repeat(spot[..., None], 3, 2).astype(np.uint8), q


def test_render_and_compare_finds_the_posture_a_frame_shows():
    """From a reading 0.15 off, moving a joint at a time while the rendering comes closer finds
    the posture the frame was rendered at; a start out of range is brought into it."""
    truth = np.array([0.4, 0.7])
    frame = _blob(truth)[0]
    found = compared_posture(frame, truth + [0.15, -0.15], _blob)
    assert np.abs(found - truth).max() < 0.02
    assert (compared_posture(_blob(np.array([1.0, 0.0]))[0], np.array([1.3, -0.2]), _blob) == [1.0, 0.0]).all()


def _two_spots(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A toy camera with a false match: two narrow spots 0.35 apart along a row, placed by the
    wrist's first joint (each joint in [0, 1]); a posture 0.35 too far matches one of them."""
    q = np.clip(q, 0.0, 1.0)
    y, x = np.mgrid[:24, :40]
    spots = sum(255 * np.exp(-((x - 4 - 20 * c) ** 2 + (y - 12) ** 2)) for c in (q[4], q[4] + 0.35))
    return np.repeat(np.clip(spots, 0, 255)[..., None], 3, 2).astype(np.uint8), q


def test_basin_hops_leave_a_false_match_that_descent_stays_in():
    """Started on the false match, a joint at a time (and the grid of wrist turns) stays there;
    kicked at random and descended again, the hops find the posture the frame shows."""
    truth = np.full(7, 0.5)
    truth[4] = 0.2
    frame, start = _two_spots(truth)[0], truth.copy()
    start[4] = 0.55
    assert compared_posture(frame, start, _two_spots)[4] == pytest.approx(0.55)
    for seed in range(3):
        found = compared_posture(frame, start, _two_spots, hops=20, rng=np.random.default_rng(seed))
        assert abs(found[4] - 0.2) < 0.01
    with pytest.raises(ValueError, match="hops need an rng"):
        compared_posture(frame, start, _two_spots, hops=1)


def test_render_and_compare_corrects_an_episode_between_its_key_frames():
    """Compared at every 4th frame (and the last), an episode's readings come close to the postures
    shown all along it, the frames between corrected by interpolation."""
    t = np.linspace(0.0, 1.0, 11)[:, None]
    truth = np.concatenate([0.2 + 0.5 * t, 0.8 - 0.4 * t], 1)
    frames = np.stack([_blob(q)[0] for q in truth])
    read = truth + [0.12, 0.1]
    out = compared(frames, read, _blob, every=4)
    assert out.shape == read.shape
    assert np.abs(out - truth).mean() < 0.2 * np.abs(read - truth).mean()


def test_smoothing_averages_along_each_episode_and_holds_its_ends():
    q = np.array([[[0.0], [0.0], [3.0], [0.0], [0.0]]])
    out = smoothed(q, window=3)
    np.testing.assert_allclose(out[0, :, 0], [0.0, 1.0, 1.0, 1.0, 0.0])


def test_a_joint_the_reading_does_not_explain_is_not_imitated():
    """explained_variance: 1 for a joint read exactly, about 0 for one read as its mean; the joints
    below joint_reader_min_explained get weight 0 in the imitation term, the rest 1."""
    rng = np.random.default_rng(0)
    truth = rng.normal(size=(500, 3))
    read = np.stack([truth[:, 0], np.zeros(500) + truth[:, 1].mean(), truth[:, 2] + rng.normal(0, 0.5, 500)], 1)
    np.testing.assert_allclose(explained_variance(read, truth), [1.0, 0.0, 0.75], atol=0.08)
    env = Kitchen()
    reading = VideoJointReading([], env, play=0, rounds=0, fit_steps=1, refine_steps=0, rng=rng)
    default = VGSDConfig().joint_reader_min_explained
    assert imitated_commands(reading, default, 9) is None  # not scored: every command imitated
    # as the kitchen's reader scored on seed 0: the big joints, the wrist, the fingers no better than their mean
    reading.explained = np.array([0.97, 0.94, 0.89, 0.84, 0.29, 0.51, 0.33, -0.03, -0.04])
    assert reading.unread(default) == ["robot:panda0_finger_joint1", "robot:panda0_finger_joint2"]
    assert imitated_commands(reading, default, 9).tolist() == [1.0] * 7 + [0.0, 0.0]
    assert imitated_commands(reading, 0.5, 9).tolist() == [1.0] * 4 + [0.0, 1.0, 0.0, 0.0, 0.0]
    assert imitated_commands(reading, 0.0, 9) is None  # 0: every command imitated
    assert imitated_commands(reading, default, 4) is None  # commands that are not its joints: all imitated


def test_reaching_postures_are_within_the_arm_s_range():
    env = Kitchen(seed=0)
    q = env.reaching_postures(5, np.random.default_rng(0))
    assert q.shape == (5, 9)
    assert (q >= env.joint_low - 1e-9).all() and (q <= env.joint_high + 1e-9).all()
    assert np.abs(q[:, :7] - env.model.key_qpos[0][env.robot_qpos][:7]).max() > 0.1  # not the start pose
    assert env.reaching_postures(0, np.random.default_rng(0)).shape == (0, 9)
    # shown at a posture, the robot reads that posture, and objects were moved at random
    rng = np.random.default_rng(1)
    read = [env.show_posture(p, rng, moved=1.0) for p in q]
    np.testing.assert_allclose(read[-1], q[-1], atol=1e-9)
    assert np.abs(env.object_positions()).max() > 0.01


def _video(kind: str = "features") -> PriorData:
    return PriorData([np.zeros((4, 2))], [None], kind)


@pytest.mark.xdist_group("video_run")
def test_the_demonstrations_joints_come_from_where_the_prior_and_env_allow(tmp_path: Path, video_run):
    """auto: recorded where the bag has joint_states, else read where the robot sees itself
    through the run's camera (vgsd train's CameraEnv), else none (the reward alone: PointMass,
    or the trainer node's bare env); read and recorded as asked, a clear error where impossible."""
    from test_video_skills import write_video_bag

    from vgsd_ros.learning.checkpoint import load_checkpoint
    from vgsd_ros.pipeline import run_env

    bag = write_video_bag(tmp_path / "video", range(1), compressed=False)  # no joint_states
    agent, meta = load_checkpoint(video_run)
    camera = run_env(agent.cfg, video_run, meta)
    cfg = VGSDConfig(env="kitchen")
    assert demo_joint_source(cfg, _video(), [bag], camera) == "read"
    assert demo_joint_source(cfg, _video(), [bag], Kitchen(seed=0)) is None
    assert demo_joint_source(cfg, _video(), [bag], PointMass(seed=0)) is None
    assert demo_joint_source(cfg.updated({"demo_joints": "recorded"}), _video(), [bag], camera) is None
    assert demo_joint_source(cfg, _video("state"), [bag], PointMass(seed=0)) == "state"
    with pytest.raises(ValueError, match="demo_joints: read reads joints off a video"):
        demo_joint_source(cfg.updated({"demo_joints": "read"}), _video("state"), [bag], PointMass(seed=0))
    with pytest.raises(ValueError, match="cannot see itself through the run's camera"):
        demo_joint_source(cfg.updated({"demo_joints": "read"}), _video(), [bag], Kitchen(seed=0))
    with pytest.raises(ValueError, match="demo_joints must be one of auto, recorded, read"):
        cfg.updated({"demo_joints": "guess"})


@pytest.mark.xdist_group("video_run")
def test_a_reading_bootstraps_from_play_and_re_enactment(video_run, tmp_path):
    """Play, a round of re-enactment and render and compare give every video episode a reading of the robot's joints;
    saved, a reading of the same video goes on from it, of another is refused."""
    from vgsd_ros.learning.checkpoint import load_checkpoint
    from vgsd_ros.pipeline import run_env

    agent, meta = load_checkpoint(video_run)
    env = run_env(agent.cfg, video_run, meta)
    rng = np.random.default_rng(0)
    video = [rng.integers(0, 256, (7, env.height, env.width, 3), dtype=np.uint8) for _ in range(2)]
    frame, at = env.frame_at(np.full(9, 9.0))  # render and compare's view: in range, as the prior's frames
    assert frame.shape == video[0].shape[1:] and frame.dtype == np.uint8
    np.testing.assert_allclose(at, env.env.joint_high)
    reading = VideoJointReading(
        video, env, play=12, rounds=1, fit_steps=5, refine_steps=5, rng=rng, compare_every=3, compare_hops=1
    )
    reading.bootstrap()
    assert reading.seen == 12 + 5  # play, then a round of 5/12 as many re-enactments
    assert [r.shape for r in reading.readings] == [(7, 9), (7, 9)]
    assert np.isfinite(np.concatenate(reading.readings)).all()
    features = [rng.normal(size=(7, env.feature_dim)) for _ in video]
    paired = reading.paired(features)
    assert paired[0].shape == (7, env.obs_dim)
    np.testing.assert_allclose(paired[1][:, -9:], reading.readings[1])
    reading.save(tmp_path / "reading.npz")
    again = VideoJointReading(video, env, play=12, rounds=1, fit_steps=5, refine_steps=5, rng=rng)
    again.load(tmp_path / "reading.npz")
    np.testing.assert_array_equal(np.concatenate(again.readings), np.concatenate(reading.readings))
    assert again.seen == 17
    # each joint scored on fresh postures of its own, and the score kept with the reading
    assert reading.explained.shape == (9,) and (reading.explained <= 1.0).all()
    np.testing.assert_array_equal(again.explained, reading.explained)
    assert again.unread(1.5) == list(env.joint_names) and again.unread(-np.inf) == []
    save_readings(tmp_path / "unscored.npz", reading.readings, 17)  # as saved before the score
    again.load(tmp_path / "unscored.npz")
    assert again.explained is None and again.unread(1.5) == []
    other = VideoJointReading(video[:1], env, play=12, rounds=1, fit_steps=5, refine_steps=5, rng=rng)
    with pytest.raises(ValueError, match="remove it to read the prior afresh"):
        other.load(tmp_path / "reading.npz")
    (tmp_path / "bad.npz").write_bytes(b"not a reading")
    with pytest.raises(ValueError, match="not a saved reading"):
        other.load(tmp_path / "bad.npz")
    with pytest.raises(ValueError, match="joint_reader_rounds: expected 0..5"):
        VideoJointReading(video, env, play=12, rounds=6, fit_steps=5, refine_steps=5, rng=rng)
