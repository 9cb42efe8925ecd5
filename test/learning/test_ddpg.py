"""The skill-conditioned DDPG core (learning/ddpg.py)."""

import torch


def test_ddpg_critic_only_steps_leave_the_actor():
    """Phase 3's warm-up: with ``learn_actor`` off an update trains the critic alone."""
    from vgsd_ros.learning.ddpg import DDPG

    torch.manual_seed(0)
    ddpg = DDPG(2, 4, 2, 32, 1e-3, 1e-3, 0.9, 1, 0.01, 0.2, 0.3)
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
