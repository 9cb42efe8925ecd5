"""The prior's episodes as demonstrations: inverse dynamics, pairing frames with joints, and the
agent's updates on them (learning/prior_demos.py)."""

import numpy as np
import pytest
import torch
from learning_helpers import small_cfg

from vgsd_ros.data.bag_reader import PriorData
from vgsd_ros.data.replay import EpisodeReplay
from vgsd_ros.envs.pointmass import PointMass
from vgsd_ros.learning import agent as agent_module
from vgsd_ros.learning.agent import VGSDAgent
from vgsd_ros.learning.prior_demos import InverseDynamics, demo_observations, joint_windows
from vgsd_ros.learning.train import held_uniform_actions


def test_joint_windows_hold_the_step_and_the_step_before():
    q = torch.tensor([[0.0], [1.0], [3.0], [6.0]])
    w = joint_windows(q)
    # q_t, q_{t+1} - q_t, q_{t-1} - q_t (the first step's "before" is itself)
    torch.testing.assert_close(w, torch.tensor([[0.0, 1.0, 0.0], [1.0, 2.0, -1.0], [3.0, 3.0, -2.0]]))


def _pointmass_episodes(actions: np.ndarray, seed: int = 0) -> np.ndarray:
    env = PointMass(seed=seed)
    out = []
    for a in actions:
        q = [env.reset(seed=seed)]
        q += [env.step(x) for x in a]
        out.append(np.stack(q))
    return np.stack(out)


def test_inverse_dynamics_infers_pointmass_commands_it_never_saw():
    """Fitted on held random commands, it reads the commands of smooth paths back from the
    positions alone (PointMass snaps commands to levels 0.5 apart: within one level)."""
    rng = np.random.default_rng(0)
    actions = np.stack([held_uniform_actions(50, 2, 10, rng) for _ in range(40)])
    idm = InverseDynamics(2, 2, hidden=64)
    idm.fit(_pointmass_episodes(actions), actions, steps=1500, rng=rng)
    t = np.linspace(0, 2 * np.pi, 50)
    smooth = np.stack([np.stack([0.9 * np.sin(t), 0.9 * np.cos(2 * t)], 1)])
    inferred = idm(torch.as_tensor(_pointmass_episodes(smooth, seed=3), dtype=torch.float32)).numpy()
    # the env acts on the snapped command: compare with what it applied
    applied = np.round(np.clip(smooth, -1, 1) * 2) / 2
    moved = ~np.isclose(np.abs(applied), 0)  # away from the walls every applied level moves the point
    assert np.abs(inferred - applied).mean() < 0.2
    assert (np.sign(inferred[moved]) == np.sign(applied[moved])).mean() > 0.9


def _prior(episodes, stamps, kind):
    return PriorData(
        episodes=[np.asarray(e, np.float32) for e in episodes],
        labels=[None] * len(episodes),
        kind=kind,
        stamps_ns=[np.asarray(s, np.int64) for s in stamps],
    )


def test_demo_observations_pair_each_frame_with_the_joint_reading_of_its_stamp():
    frames = _prior([np.arange(8).reshape(4, 2) * 1.0, np.zeros((2, 2))], [[10, 20, 30, 40], [50, 60]], "features")
    # the joint readings come 1 ns later and one more besides: each frame takes the nearest
    joints = _prior([[[1.0], [2.0], [3.0], [4.0], [5.0]], [[7.0], [8.0]]], [[11, 21, 31, 41, 51], [51, 61]], "state")
    obs = demo_observations(frames, joints, length=3)
    # the second episode is shorter than a phase-2 episode: held at its last state
    np.testing.assert_array_equal(
        obs, [[[0, 1, 1], [2, 3, 2], [4, 5, 3], [6, 7, 4]], [[0, 0, 7], [0, 0, 8], [0, 0, 8], [0, 0, 8]]]
    )


def test_demo_observations_name_what_is_missing():
    frames = _prior([np.zeros((4, 2))], [[10, 20, 30, 40]], "features")
    with pytest.raises(ValueError, match="joint_states beside its frames"):
        demo_observations(frames, _prior([], [], "state"), length=3)
    two = _prior([np.zeros((4, 1)), np.zeros((4, 1))], [[10, 20, 30, 40], [50, 60, 70, 80]], "state")
    with pytest.raises(ValueError, match="1 episodes and its joint_states 2"):
        demo_observations(frames, two, length=3)
    long = demo_observations(frames, _prior([np.ones((4, 1))], [[10, 20, 30, 40]], "state"), length=10)
    assert long.shape == (1, 11, 3) and (long[0, 4:] == long[0, 3]).all()  # held to the episode's length


def test_agent_imitates_the_demonstrations_it_labelled(monkeypatch):
    """After the seed phase the agent fits its inverse dynamics model on its own replay, labels
    the demonstrations (each under q_enc's skill of its frames) and, with demo_bc, its actor moves
    towards their commands; without demonstrations no imitation term is computed."""
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    monkeypatch.setattr(agent_module, "INVERSE_DYNAMICS_STEPS", 800)  # enough for these straight runs
    cfg = small_cfg(
        history=False,
        reward_timing="forward",
        reward_horizon=3,
        demo_fraction=0.5,
        demo_bc=0.1,
        nstep=1,
        update_every=1,
    )
    agent = VGSDAgent(cfg, 2, 2)
    replay = EpisodeReplay(2000, 50, 2, 2)
    seed_actions = np.stack([held_uniform_actions(50, 2, 10, rng) for _ in range(30)])
    for obs, a in zip(_pointmass_episodes(seed_actions), seed_actions):
        replay.add_episode(obs, a, 0)
    demo_actions = np.tile([[1.0, 0.0]], (4, 50, 1))  # straight along x at full speed
    demos = _pointmass_episodes(demo_actions).astype(np.float32)
    agent.use_prior_demos(demos)
    state = agent.normalizer(torch.as_tensor(demos[:, :10].reshape(-1, 2)))
    skills = [agent.episode_skill_share(d)[0] for d in demos]

    def imitation_error():
        with torch.no_grad():
            z = torch.as_tensor(skills).repeat_interleave(10)
            return (agent.actor(state, z) - torch.tensor([0.9, 0.0])).pow(2).sum(-1).mean().item()

    before = imitation_error()
    m = agent.learn(replay, None, rng)
    assert m["demos"] == 4 and "imitation_loss" in m
    np.testing.assert_allclose(agent.demos.action[:, :10].mean((0, 1)), [1.0, 0.0], atol=0.2)
    np.testing.assert_array_equal(agent.demos.skill, skills)
    for _ in range(4):
        agent.learn(replay, None, rng)
    assert imitation_error() < 0.3 * before
    # without the imitation term the demonstrations feed the critic only
    agent.cfg = agent.cfg.updated({"demo_bc": 0.0})
    assert "imitation_loss" not in agent.learn(replay, None, rng)
    with pytest.raises(ValueError, match="episodes × steps × 2"):
        agent.use_prior_demos(demos[0])


def test_demo_fraction_leaves_the_robot_part_of_each_batch():
    with pytest.raises(ValueError, match=r"demo_fraction must be in \[0, 1\)"):
        small_cfg(demo_fraction=1.0)


def test_demonstrations_with_a_window_of_recent_states(monkeypatch):
    """With the causal reward and actor and critic reading the last k states, the demonstration
    rows carry their windows too, and the actor imitates from its window."""
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    monkeypatch.setattr(agent_module, "INVERSE_DYNAMICS_STEPS", 200)
    cfg = small_cfg(reward_horizon=3, demo_fraction=0.5, demo_bc=0.1, nstep=1, update_every=5)
    agent = VGSDAgent(cfg, 2, 2)
    assert agent.history == 3
    replay = EpisodeReplay(1000, 50, 2, 2)
    seed_actions = np.stack([held_uniform_actions(50, 2, 10, rng) for _ in range(10)])
    for obs, a in zip(_pointmass_episodes(seed_actions), seed_actions):
        replay.add_episode(obs, a, 0)
    agent.use_prior_demos(_pointmass_episodes(np.tile([[1.0, 0.0]], (2, 50, 1))).astype(np.float32))
    m = agent.learn(replay, None, rng)
    assert m["demos"] == 2 and np.isfinite(m["imitation_loss"]) and np.isfinite(m["critic_loss"])


def test_given_commands_are_the_demonstrations_labels():
    """Where the robot's controller gives the commands, they are the labels as given, and no
    inverse dynamics model is fitted."""
    cfg = small_cfg(history=False, reward_timing="forward", demo_fraction=0.5)
    agent = VGSDAgent(cfg, 2, 2)
    demos = _pointmass_episodes(np.tile([[1.0, 0.0]], (2, 50, 1))).astype(np.float32)
    commands = np.tile([[0.5, -0.5]], (2, 50, 1)).astype(np.float32)
    agent.use_prior_demos(demos, commands)
    m = agent.label_demos(EpisodeReplay(100, 50, 2, 2), np.random.default_rng(0))
    assert m == {"demos": 2.0}
    np.testing.assert_array_equal(agent.demos.action[:2], commands)
    with pytest.raises(ValueError, match="expected 2 × 50 × 2 commands"):
        agent.use_prior_demos(demos, commands[:, :10])


def test_the_robot_rehearses_demonstrations_it_cannot_execute_as_given():
    """A prior glides along 210° at a speed PointMass's snapped commands cannot give: replayed open
    loop its commands go along the 225° diagonal; rehearsed in the seed phase, the robot tracks
    the line within a centimetre with a mix of commands, and its own episodes become the
    demonstrations, commands as it gave them."""
    from vgsd_ros.data.pointmass_experts import Mode, glide_path
    from vgsd_ros.learning.train import train_skills

    env = PointMass(seed=0)
    rng = np.random.default_rng(0)
    line = Mode("ray_210", 0.85 * np.array([[np.cos(np.radians(210)), np.sin(np.radians(210))]]))
    demos = np.stack([glide_path(line, rng, 50, env.control_period, angle_jitter_deg=0.0) for _ in range(3)]).astype(
        np.float32
    )
    direction = np.array([np.cos(np.radians(210)), np.sin(np.radians(210))])

    def off_line(path):  # distance from the 210° line
        return np.abs(path @ np.array([-direction[1], direction[0]]))

    # open loop: the prior's own commands, executed snapped
    env.reset(seed=0)
    replayed = [env.step(a) for a in env.commands_between(demos[0])]
    assert off_line(np.stack(replayed))[-1] > 0.15  # ends on the diagonal, far off the line

    cfg = small_cfg(demo_fraction=0.5, seed_frames=200, train_steps=200, batch_size=16)
    agent = VGSDAgent(cfg, 2, 2)
    agent.use_prior_demos(demos, np.stack([env.commands_between(d) for d in demos]).astype(np.float32))
    replay = train_skills(agent, env, None, 150)  # three episodes, all in the seed phase
    assert agent.demos is None and agent.demo_obs.shape == demos.shape
    assert off_line(agent.demo_obs.reshape(-1, 2)).max() < 0.012
    np.testing.assert_allclose(agent.demo_obs[:, -1], demos[:, -1], atol=0.03)
    np.testing.assert_allclose(agent.demo_obs, replay.obs[:3], atol=1e-6)  # the robot's own episodes, in its replay
    np.testing.assert_allclose(agent.demo_commands, replay.action[:3], atol=1e-6)
    x_commands = set(np.round(agent.demo_commands[0, :30, 0] * 2) / 2)
    assert {-1.0, -0.5} <= x_commands  # the mix that keeps it on the line


def _camera_agent(**kw) -> VGSDAgent:
    """An agent whose observation is 3 frame features, then 2 joint readings."""
    torch.manual_seed(0)
    cfg = small_cfg(history=False, reward_timing="forward", demo_fraction=0.5, **kw)
    return VGSDAgent(cfg, 5, 2, reward_dim=3)


def test_an_actor_on_the_joints_ignores_what_the_camera_shows():
    """actor_inputs joints: the actor's commands follow the joint readings alone, the critic's
    values still the camera's features; the weights keep their names and shapes, so a checkpoint
    of either loads into the other."""
    agent = _camera_agent(actor_inputs="joints")
    x = torch.randn(6, 5)
    other_view = x.clone()
    other_view[:, :3] = torch.randn(6, 3)
    z = torch.zeros(6, dtype=torch.long)
    torch.testing.assert_close(agent.actor(x, z), agent.actor(other_view, z))
    moved = x.clone()
    moved[:, 3:] += 1.0
    assert not torch.allclose(agent.actor(x, z), agent.actor(moved, z))
    a = torch.zeros(6, 2)
    assert not torch.allclose(agent.critic_values(x, z, a)[0], agent.critic_values(other_view, z, a)[0])
    everything = _camera_agent()
    everything.load_state_dict(agent.state_dict())
    assert not torch.allclose(everything.actor(x, z), everything.actor(other_view, z))
    # a changed config reaches the actor (vgsd train --set on a pretrained run)
    everything.cfg = everything.cfg.updated({"actor_inputs": "joints"})
    torch.testing.assert_close(everything.actor(x, z), everything.actor(other_view, z))
    with pytest.raises(ValueError, match="actor_inputs: joints needs joint readings"):
        VGSDAgent(small_cfg(actor_inputs="joints"), 2, 2)
    with pytest.raises(ValueError, match="actor_inputs must be one of all, joints"):
        small_cfg(actor_inputs="camera")


def test_corrective_labels_move_the_joints_and_command_them_back():
    """demo_joint_noise: the imitated rows' joints are moved by noise where the controller moves a
    joint in proportion to its command, and each command is corrected by half the command that
    moves it back; the critic's rows and a run without noise are the demonstrations as recorded."""
    agent = _camera_agent(demo_joint_noise=0.1)
    gains = torch.tensor([[4.0, 0.0], [0.0, 0.0]])  # joint 0 velocity-controlled, joint 1 a gripper
    agent.demo_command_gains = gains
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(2, 51, 5)).astype(np.float32)
    commands = rng.uniform(-0.5, 0.5, (2, 50, 2)).astype(np.float32)
    agent.use_prior_demos(obs, commands)
    agent.label_demos(EpisodeReplay(100, 50, 5, 2), rng)
    batch = agent.sample(agent.demos, 64, rng)
    recorded = agent.step_inputs(batch)[0]
    inputs, labels = agent.imitation_rows(batch, recorded, np.random.default_rng(1))
    eps = np.random.default_rng(1).normal(0.0, 0.1, (64, 2))[:, 0]
    moved = batch.raw_seq[:, 0].clone()
    moved[:, 3] += torch.as_tensor(eps, dtype=torch.float32)
    torch.testing.assert_close(inputs, agent.normalizer(moved))
    expected = torch.as_tensor(batch.rows["action"]).clone()
    expected[:, 0] = (expected[:, 0] - 0.5 * 4.0 * torch.as_tensor(eps, dtype=torch.float32)).clamp(-1, 1)
    torch.testing.assert_close(labels, expected)
    # no noise: the rows as recorded
    agent.cfg = agent.cfg.updated({"demo_joint_noise": 0.0})
    same_inputs, same_labels = agent.imitation_rows(batch, recorded, rng)
    assert same_inputs is recorded
    np.testing.assert_array_equal(same_labels.numpy(), batch.rows["action"])
    with pytest.raises(ValueError, match="demo_joint_noise must be >= 0"):
        small_cfg(demo_joint_noise=-0.1)


def test_corrective_labels_need_a_proportional_controller():
    """PointMass snaps its commands to levels: no gains to correct a moved demonstration by."""
    from vgsd_ros.learning.prior_demos import give_prior_demos

    agent = VGSDAgent(small_cfg(demo_fraction=0.5, demo_joint_noise=0.05), 2, 2)
    episodes = list(_pointmass_episodes(np.tile([[1.0, 0.0]], (2, 50, 1))))
    prior = PriorData(episodes=episodes, labels=[None, None], kind="state")
    with pytest.raises(ValueError, match="demo_joint_noise: pointmass's controller gives no commands"):
        give_prior_demos(agent, prior, [], PointMass())
