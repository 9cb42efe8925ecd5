"""Any learner saved and loaded back: VGSD and every baseline, without its prior (learning/checkpoint.py)."""

import numpy as np
import pytest
import torch
from learning_helpers import agent_on_a_line_prior, small_cfg

from vgsd_ros.data.pairs import EpisodeIndex
from vgsd_ros.learning.ablations import AdaptingVGSD, VGSDWithoutFill
from vgsd_ros.learning.agent import VGSDAgent
from vgsd_ros.learning.baselines import BASELINES, ScratchDDPG, make_baseline
from vgsd_ros.learning.checkpoint import CHECKPOINT_FORMAT, load_checkpoint, load_learner, save_checkpoint
from vgsd_ros.learning.config import VGSDConfig


def _prior() -> EpisodeIndex:
    angles = np.linspace(0, 2 * np.pi, 6, endpoint=False)
    return EpisodeIndex([np.outer(np.linspace(0, 0.8, 21), [np.cos(a), np.sin(a)]).astype(np.float32) for a in angles])


def _learner(method: str, cfg: VGSDConfig):
    torch.manual_seed(1)
    if method == "vgsd":
        agent = VGSDAgent(cfg, 2, 2)
        agent.fit_normalizer(_prior())
        return agent
    if method == "scratch":
        return ScratchDDPG(cfg, 2, 2)
    return make_baseline(method, cfg, _prior(), 2)


@pytest.mark.parametrize("method", ["vgsd", "scratch", *BASELINES])
def test_every_learner_acts_the_same_after_a_save_and_load(tmp_path, method):
    cfg = VGSDConfig(num_skills=4, hidden=32, repr_dim=8, batch_size=32, seed=3)
    learner = _learner(method, cfg)
    # weights unlike a fresh learner's, so that a load that kept the fresh ones would fail
    with torch.no_grad():
        for p in learner.actor.parameters():
            p.add_(torch.randn_like(p))
    save_checkpoint(tmp_path, learner, {"env": "pointmass"})
    loaded, meta = load_learner(tmp_path)
    assert type(loaded) is type(learner) and meta == {"env": "pointmass"}
    assert loaded.eval_skills() == learner.eval_skills()
    obs = np.array([0.3, -0.2])
    for skill in learner.eval_skills():
        np.testing.assert_array_equal(loaded.act(obs, skill), learner.act(obs, skill))
    if method in ("gcrl", "discern"):  # the goal bank, the prior's states, came with the weights
        torch.testing.assert_close(loaded.goals, learner.goals)


def test_load_checkpoint_names_a_baseline_it_cannot_read_as_vgsd(tmp_path):
    save_checkpoint(tmp_path, _learner("diayn", VGSDConfig(num_skills=4, hidden=32)), {})
    with pytest.raises(ValueError, match="holds a diayn learner, not a VGSD agent; load it with load_learner"):
        load_checkpoint(tmp_path)


def test_checkpoint_round_trip_and_errors(tmp_path):
    agent = VGSDAgent(small_cfg(), 2, 2)
    save_checkpoint(tmp_path / "run", agent, {"env_steps": 5})
    assert not list((tmp_path / "run").glob("*.tmp"))
    loaded, meta = load_checkpoint(tmp_path / "run")
    assert meta["env_steps"] == 5 and loaded.num_skills == 4
    for k, v in agent.state_dict().items():
        torch.testing.assert_close(loaded.state_dict()[k], v)
    with pytest.raises(FileNotFoundError, match="no model.pt"):
        load_checkpoint(tmp_path / "nowhere")
    (tmp_path / "bad.pt").write_bytes(b"garbage")
    with pytest.raises(ValueError, match="not a vgsd_ros model"):
        load_checkpoint(tmp_path / "bad.pt")
    # the DDPG width fixes the actor's and critic's shapes: a clear message, not a state_dict error
    with pytest.raises(ValueError, match="policy_hidden is 0 there, 16 in the config"):
        load_checkpoint(tmp_path / "run", {"policy_hidden": 16})


def test_a_checkpoint_of_another_format_is_refused_with_what_to_do(tmp_path):
    """A model file written before the settings were cut (format 1: no format, 76 settings) or by
    a later version is refused, naming the file, its format and what to do."""
    save_checkpoint(tmp_path / "run", VGSDAgent(small_cfg(), 2, 2), {})
    payload = torch.load(tmp_path / "run" / "model.pt", weights_only=False)
    assert payload["format"] == CHECKPOINT_FORMAT
    del payload["format"]
    payload["config"] |= {"skill_heads": False, "value_adaptation": False}
    torch.save(payload, tmp_path / "old.pt")
    with pytest.raises(ValueError, match=r"old.pt: written in checkpoint format 1, .* reads format 2 only.*retrain it"):
        load_checkpoint(tmp_path / "old.pt")
    payload["format"] = CHECKPOINT_FORMAT + 1
    torch.save(payload, tmp_path / "newer.pt")
    with pytest.raises(ValueError, match=f"format {CHECKPOINT_FORMAT + 1}"):
        load_learner(tmp_path / "newer.pt")


def test_a_run_of_an_earlier_version_loads_without_its_retired_settings(tmp_path):
    """A setting that no longer exists (RETIRED_SETTINGS), in a saved model and in its run's
    config.yaml, is dropped on load; an unknown one is still refused."""
    from vgsd_ros.learning.checkpoint import CONFIG_FILE, run_settings

    save_checkpoint(tmp_path / "run", VGSDAgent(small_cfg(), 2, 2), {})
    payload = torch.load(tmp_path / "run" / "model.pt", weights_only=False)
    payload["config"]["joint_reader_every"] = 2000
    torch.save(payload, tmp_path / "run" / "model.pt")
    config = tmp_path / "run" / CONFIG_FILE
    config.write_text(config.read_text().replace("    seed:", "    joint_reader_every: 2000\n    seed:", 1))
    assert "joint_reader_every: 2000" in config.read_text()
    assert "joint_reader_every" not in run_settings(tmp_path / "run")
    loaded, _ = load_checkpoint(tmp_path / "run", run_settings(tmp_path / "run"))
    assert loaded.cfg == small_cfg()
    payload["config"]["no_such_setting"] = 1
    torch.save(payload, tmp_path / "run" / "model.pt")
    with pytest.raises(ValueError, match="unknown parameter 'no_such_setting'"):
        load_checkpoint(tmp_path / "run")


@pytest.mark.parametrize("learner", [AdaptingVGSD, VGSDWithoutFill])
def test_an_ablation_is_saved_and_loaded_as_its_own_learner(tmp_path, learner):
    torch.manual_seed(0)
    agent = learner(small_cfg(reward_horizon=3), 2, 2)
    save_checkpoint(tmp_path, agent, {})
    loaded, _ = load_checkpoint(tmp_path)
    assert type(loaded) is learner
    obs = np.zeros((3, 2))
    np.testing.assert_array_equal(loaded.act(obs, 1), agent.act(obs, 1))


def test_a_save_removes_the_temp_files_of_killed_saves(tmp_path):
    agent, _ = agent_on_a_line_prior(small_cfg())
    for name in ("model.pt", "run.json", "config.yaml"):
        (tmp_path / f".{name}abc123.tmp").write_bytes(b"half a file")
    (tmp_path / "notes.tmp").write_text("the user's")
    save_checkpoint(tmp_path, agent, {"env_steps": 7})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["config.yaml", "model.pt", "notes.tmp", "run.json"]
    assert load_checkpoint(tmp_path)[1]["env_steps"] == 7
