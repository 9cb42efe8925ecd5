"""The skill-conditioned DDPG core (learning/ddpg.py)."""

import torch


def small_ddpg(actor_lr: float):
    """A DDPG core for a 2-D state, 4 skills and 2-D commands."""
    from vgsd_ros.learning.ddpg import DDPG

    return DDPG(
        2,
        4,
        2,
        hidden=32,
        actor_lr=actor_lr,
        critic_lr=1e-3,
        gamma=0.9,
        nstep=1,
        critic_tau=0.01,
        stddev=0.2,
        stddev_clip=0.3,
    )


def test_ddpg_critic_only_steps_leave_the_actor():
    """Phase 3's warm-up: with ``learn_actor`` off an update trains the critic alone."""
    torch.manual_seed(0)
    ddpg = small_ddpg(actor_lr=1e-3)
    actor = {k: v.clone() for k, v in ddpg.actor.state_dict().items()}
    critic = {k: v.clone() for k, v in ddpg.critic.state_dict().items()}
    obs, skill = torch.randn(64, 2), torch.arange(64) % 4
    ddpg.learn_actor = False
    metrics = ddpg.update(obs, skill, torch.zeros(64, 2), torch.ones(64, 1), obs)
    assert "actor_loss" not in metrics
    for k, v in ddpg.actor.state_dict().items():
        torch.testing.assert_close(v, actor[k])
    assert any(not torch.equal(v, critic[k]) for k, v in ddpg.critic.state_dict().items())
    ddpg.learn_actor = True
    assert "actor_loss" in ddpg.update(obs, skill, torch.zeros(64, 2), torch.ones(64, 1), obs)
    assert any(not torch.equal(v, actor[k]) for k, v in ddpg.actor.state_dict().items())


def test_td3_bc_actor_step_imitates_the_demonstrations():
    """With demonstrations (imitate) and a small alpha, TD3+BC's actor step regresses the actor
    onto their commands under their own inputs and skills; alpha 0 leaves the imitation out."""
    torch.manual_seed(0)
    ddpg = small_ddpg(actor_lr=3e-3)
    obs, skill = torch.randn(64, 2), torch.arange(64) % 4
    demos = (obs + 3.0, skill, torch.stack([torch.full((64,), -0.5), torch.full((64,), 0.5)], 1))
    for _ in range(300):
        metrics = ddpg.update(obs, skill, torch.zeros(64, 2), torch.ones(64, 1), obs, imitate=demos, imitate_alpha=0.02)
    assert metrics["imitation_loss"] < 0.01
    with torch.no_grad():
        torch.testing.assert_close(ddpg.actor(*demos[:2]).mean(0), torch.tensor([-0.5, 0.5]), atol=0.05, rtol=0)
    # imitate_alpha 0 (demo_bc 0): the demonstrations feed the critic only
    assert "imitation_loss" not in ddpg.update(
        obs, skill, torch.zeros(64, 2), torch.ones(64, 1), obs, imitate=demos, imitate_alpha=0.0
    )


def test_a_command_weighted_zero_is_left_to_the_critic():
    """``imitate_weights``: the demonstrations say +0.5 on the second command, the reward says
    −0.5. Imitated there, the actor follows the demonstrations; weighted 0, it follows the critic,
    and still imitates the first command."""
    for weights, second in ((torch.tensor([1.0, 1.0]), 0.5), (torch.tensor([1.0, 0.0]), -0.5)):
        torch.manual_seed(0)
        ddpg = small_ddpg(actor_lr=3e-3)
        obs, skill = torch.randn(128, 2), torch.arange(128) % 4
        demos = (obs, skill, torch.stack([torch.full((128,), -0.5), torch.full((128,), 0.5)], 1))
        for _ in range(300):
            action = torch.rand(128, 2) * 2 - 1  # the robot's commands, all over the range
            reward = -(action[:, 1:] + 0.5).pow(2)
            ddpg.update(obs, skill, action, reward, obs, imitate=demos, imitate_alpha=0.05, imitate_weights=weights)
        with torch.no_grad():
            acted = ddpg.actor(obs, skill).mean(0)
        assert abs(acted[0] + 0.5) < 0.1, (weights, acted)
        assert abs(acted[1] - second) < 0.2, (weights, acted)


def test_a_skill_set_to_a_code_acts_as_that_input_would():
    """``set_skill_code``: skill 1 then acts exactly as the actor fed the K weights ``code`` in
    place of a one-hot; the other skills, and the observation's weights, are untouched."""
    import copy

    import pytest

    from vgsd_ros.learning.ddpg import Actor

    torch.manual_seed(0)
    actor = Actor(3, 4, 2, hidden=32)
    before = copy.deepcopy(actor)
    obs, code = torch.randn(16, 3), torch.tensor([0.0, 0.75, 0.5, 0.0])
    actor.set_skill_code(1, code, actor.skill_columns())
    torch.testing.assert_close(
        actor(obs, torch.ones(16, dtype=torch.long)), torch.tanh(before.net(torch.cat([obs, code.expand(16, 4)], -1)))
    )
    for z in (0, 2, 3):
        torch.testing.assert_close(actor(obs, torch.full((16,), z)), before(obs, torch.full((16,), z)))
    # from the same columns, a second code replaces the first rather than mixing with it
    actor.set_skill_code(1, torch.tensor([0.0, 1.0, 0.0, 0.0]), before.skill_columns())
    torch.testing.assert_close(
        actor(obs, torch.ones(16, dtype=torch.long)), before(obs, torch.ones(16, dtype=torch.long))
    )
    with pytest.raises(ValueError, match="4 weights"):
        actor.set_skill_code(1, torch.zeros(3), actor.skill_columns())
