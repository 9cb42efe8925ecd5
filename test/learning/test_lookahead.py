"""The opt-in planner and its dynamics model (learning/lookahead.py)."""

import numpy as np
import pytest
import torch
from learning_helpers import small_cfg

from vgsd_ros.learning.agent import VGSDAgent
from vgsd_ros.learning.config import VGSDConfig


def test_lookahead_picks_the_command_with_the_highest_modelled_reward():
    from vgsd_ros.learning.lookahead import candidate_commands

    torch.manual_seed(0)
    agent = VGSDAgent(small_cfg(lookahead="reward", reward_horizon=3), 2, 2)
    commands = candidate_commands(2, 5)
    assert commands.shape == (25, 2) and torch.equal(agent.commands, commands)
    x, past = torch.randn(6, 2), torch.randn(6, 2)
    skill = torch.arange(6) % 4
    chosen = agent.planner.lookahead(x, past, skill, None)
    for i in range(6):  # the same choice, one row and one command at a time
        with torch.no_grad():
            nxt = agent.dynamics(x[i].expand(25, 2), commands)
            r = agent.compute_intr_reward(past[i].expand(25, 2), skill[i].expand(25), nxt, nxt)
        torch.testing.assert_close(chosen[i], commands[r.argmax()])
    assert candidate_commands(9, 5).shape == (256, 9)  # too many for a grid: samples


def test_act_by_lookahead_plans_from_the_last_k_states():
    torch.manual_seed(0)
    agent = VGSDAgent(small_cfg(reward_horizon=3, plan_horizon=1, lookahead="reward", act_by="lookahead"), 2, 2)
    assert agent.act_history == 3
    obs = np.cumsum(np.random.default_rng(0).normal(scale=0.3, size=(6, 2)), 0)
    n = lambda a: agent.normalizer(torch.as_tensor(a, dtype=torch.float32)[None])  # noqa: E731
    for recent, past in ((obs, obs[-3]), (obs[:2], obs[0])):  # fewer than k: the episode's first state
        for z in range(4):
            expected = agent.planner.lookahead(n(recent[-1]), n(past), torch.tensor([z]), n(recent[-3:] if len(recent) >= 3 else np.concatenate([recent[:1], recent])).reshape(1, -1))[0]
            np.testing.assert_allclose(agent.act(recent, z), expected.numpy(), atol=1e-6)
    agent.ddpg.stddev = 0.5
    explored = np.stack([agent.act(obs, 1, explore=True) for _ in range(20)])
    assert np.abs(explored).max() <= 1.0 and len(np.unique(explored.round(6), axis=0)) > 1
    actor = VGSDAgent(small_cfg(reward_horizon=3, act_by="actor", actor_history=False, teacher_every=0, plan_labels=0), 2, 2)
    assert actor.act_history == 1
    taught = VGSDAgent(small_cfg(reward_horizon=3, lookahead="reward", act_by="actor", actor_history=False), 2, 2)
    assert taught.act_history == 3  # its teacher plans from the last k states
    np.testing.assert_allclose(actor.act(obs, 2), actor.ddpg.actor(actor.policy_input(obs[-1]), torch.tensor([2]))[0].detach().numpy(), atol=1e-6)
    with pytest.raises(ValueError, match="act_by lookahead needs lookahead"):
        VGSDConfig(lookahead="none", act_by="lookahead")


def test_plan_is_the_best_two_segment_sequence_over_the_horizon():
    from vgsd_ros.learning.lookahead import imagine

    torch.manual_seed(0)
    agent = VGSDAgent(small_cfg(reward_horizon=4, lookahead_levels=3, lookahead="reward", act_by="lookahead", plan_first_candidates=9), 2, 2)
    assert agent.planner.steps == 4 and agent.planner.switch_steps == [1, 2]
    commands = agent.commands
    # every sequence, written out: each command held, or switched to another at step 1 or 2
    seqs = [torch.stack([a] * 4) for a in commands]
    seqs += [torch.stack([a] * s + [b] * (4 - s)) for s in (1, 2) for a in commands for b in commands]
    seqs = torch.stack(seqs)
    obs = np.cumsum(np.random.default_rng(1).normal(scale=0.3, size=(7, 2)), 0)
    for recent in (obs, obs[:2]):  # fewer than k: padded with the episode's first state
        window = agent.recent_window(recent, agent.act_history)
        for z in range(4):
            with torch.no_grad():
                states = imagine(agent.dynamics, window[-1], seqs)
                reward = sum(agent.compute_intr_reward(window[i].expand(len(seqs), 2), torch.full((len(seqs),), z), states[:, i], states[:, i])
                             for i in range(4))
            np.testing.assert_allclose(agent.act(recent, z), seqs[reward.argmax(), 0].numpy(), atol=1e-6)
    # exploring, the command is the one-step lookahead's plus noise
    agent.ddpg.stddev = 1e-6
    np.testing.assert_allclose(agent.act(obs, 1, explore=True), agent.planner.plan(agent.recent_window(obs, 4), torch.tensor([1]), one_step=True).numpy(), atol=1e-4)
    # a batch of windows plans each row as it would alone (the actor's labels in training)
    windows = torch.stack([agent.recent_window(obs[:n], 4) for n in (2, 5, 7)])
    skills = torch.tensor([0, 3, 1])
    batch = agent.planner.plan_batch(windows, skills)
    for w, z, a in zip(windows, skills, batch):
        torch.testing.assert_close(a, agent.planner.plan(w, z))
    # with fewer first candidates, each switch starts from the best commands held so far
    pruned = VGSDAgent(small_cfg(reward_horizon=4, lookahead_levels=3, lookahead="reward", act_by="lookahead", plan_first_candidates=2), 2, 2)
    pruned.load_state_dict(agent.state_dict())
    window = agent.recent_window(obs, 4)
    for z in range(4):
        with torch.no_grad():
            states = imagine(agent.dynamics, window[-1], seqs)
            reward = torch.stack([agent.compute_intr_reward(window[i].expand(len(seqs), 2), torch.full((len(seqs),), z), states[:, i], states[:, i])
                                  for i in range(4)], 1)
        allowed = torch.zeros(len(seqs), dtype=torch.bool)
        allowed[:9] = True  # every command held
        for j, s in enumerate((1, 2)):
            top = reward[:9, :s].sum(1).topk(2).indices
            for f in top:
                allowed[9 + 81 * j + 9 * f: 9 + 81 * j + 9 * f + 9] = True
        best = torch.where(allowed, reward.sum(1), -torch.inf).argmax()
        np.testing.assert_allclose(pruned.act(obs, z), seqs[best, 0].numpy(), atol=1e-6)
    with pytest.raises(ValueError, match="plan_horizon must be in 0..reward_horizon"):
        small_cfg(reward_horizon=4, plan_horizon=5)


def test_dynamics_model_learns_pointmass_steps():
    from vgsd_ros.envs import make_env
    from vgsd_ros.learning.lookahead import DynamicsModel, candidate_commands

    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    env = make_env("pointmass")
    x, a, nxt = [], [], []
    for _ in range(4000):
        env.set_position(rng.uniform(-0.9, 0.9, 2))
        x.append(env.joint_positions())
        a.append(rng.uniform(-1, 1, 2))
        nxt.append(env.step(a[-1]))
    x, a, nxt = (torch.as_tensor(np.stack(v), dtype=torch.float32) for v in (x, a, nxt))
    model = DynamicsModel(2, 2, 64)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    for _ in range(3000):
        i = torch.randint(len(x), (256,))
        loss = model.loss(x[i], a[i], nxt[i])
        opt.zero_grad()
        loss.backward()
        opt.step()
    commands = candidate_commands(2, 5)  # PointMass's own levels
    errors = []
    for start in ([0.3, -0.2], [-0.6, 0.5], [0.0, 0.0]):
        expected = []
        for c in commands.numpy():
            env.set_position(np.array(start))
            expected.append(env.step(c))
        with torch.no_grad():
            predicted = model(torch.tensor(start, dtype=torch.float32).expand(25, 2), commands).numpy()
        errors.append(np.abs(predicted - np.stack(expected)))
    errors = np.stack(errors)
    # a level is 0.0125 m a step: the commands' outcomes stay apart, though the snapping's
    # staircase in the command is smoothed
    assert errors.mean() < 0.003 and errors.max() < 0.0125


def test_actor_regresses_onto_lookahead_targets_and_config_checks():
    from vgsd_ros.learning.ddpg import DDPG

    torch.manual_seed(0)
    ddpg = DDPG(2, 4, 2, 32, 1e-3, 1e-3, 0.9, 1, 0.01, 0.2, 0.3)
    obs, skill = torch.randn(64, 2), torch.arange(64) % 4
    target = torch.where(skill[:, None] < 2, 1.0, -1.0).repeat(1, 2)
    for _ in range(600):
        ddpg.update(obs, skill, torch.zeros(64, 2), torch.zeros(64, 1), obs, actor_target=(obs[:32], skill[:32], target[:32]))
    with torch.no_grad():
        torch.testing.assert_close(ddpg.actor(obs[:32], skill[:32]), 0.9 * target[:32], atol=0.05, rtol=0)
    with pytest.raises(ValueError, match="lookahead 'reward' needs reward_timing causal"):
        VGSDConfig(lookahead="reward", reward_timing="forward")
    with pytest.raises(ValueError, match="finetune_critic_warmup must be >= 0"):
        VGSDConfig(finetune_critic_warmup=-1)
