"""A long phase 2 stops and continues: the model, the replay and the step count are saved at each checkpoint."""

import json

import numpy as np
import pytest

from vgsd_ros.cli import main
from vgsd_ros.data.replay import EpisodeReplay
from vgsd_ros.learning.agent import VGSDAgent
from vgsd_ros.pipeline import REPLAY_FILE, train_run

TINY = [
    "--set",
    "pretrain_steps=20",
    "--set",
    "num_skills=2",
    "--set",
    "seed_frames=100",
]


@pytest.fixture
def pretrained(tmp_path):
    bag = tmp_path / "prior"
    assert main(["prior", "pointmass", "--dist", "cardinal", "--episodes", "4", "--out", str(bag)]) == 0
    run = tmp_path / "run"
    assert main(["pretrain", "--prior", str(bag), "--out", str(run), "--quiet", *TINY]) == 0
    return run


def test_train_continues_with_its_replay(pretrained):
    run = pretrained
    assert main(["train", "--run", str(run), "--steps", "200", "--checkpoint-every", "100", "--quiet"]) == 0
    saved = EpisodeReplay.load(run / REPLAY_FILE, room_steps=0, max_steps=10_000)
    assert saved.size == 4 and json.loads((run / "run.json").read_text())["env_steps"] == 200
    first = saved.obs[:4].copy()
    assert main(["train", "--run", str(run), "--steps", "100", "--quiet"]) == 0
    again = EpisodeReplay.load(run / REPLAY_FILE, room_steps=0, max_steps=10_000)
    assert again.size == 6 and again.added == 6
    np.testing.assert_array_equal(again.obs[:4], first)  # the earlier episodes kept, oldest first
    assert json.loads((run / "run.json").read_text())["env_steps"] == 300


def test_a_stopped_run_keeps_its_last_checkpoint(pretrained, monkeypatch):
    run = pretrained
    calls = {"n": 0}
    learn = VGSDAgent.learn

    def learn_then_stop(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 4:  # after the seed phase's 2 episodes: the 6th episode, step 300
            raise KeyboardInterrupt
        return learn(self, *args, **kwargs)

    monkeypatch.setattr(VGSDAgent, "learn", learn_then_stop)
    with pytest.raises(KeyboardInterrupt):
        train_run(run, steps=500, quiet=True, checkpoint_every=100)
    assert json.loads((run / "run.json").read_text())["env_steps"] == 200  # the checkpoint at 200 steps
    assert EpisodeReplay.load(run / REPLAY_FILE, room_steps=0, max_steps=10_000).size == 4


def test_a_replay_file_that_is_not_one_is_named(tmp_path):
    (tmp_path / "replay.npz").write_bytes(b"junk")
    with pytest.raises(ValueError, match="not a saved replay"):
        EpisodeReplay.load(tmp_path / "replay.npz", room_steps=0, max_steps=100)


def test_a_run_killed_while_saving_is_set_right_when_it_goes_on(pretrained, capsys):
    from vgsd_ros.pipeline import phase2_of

    run = pretrained
    (run / ".model.pt8k2j.tmp").write_bytes(b"")  # a write killed before its rename
    (run / "run.json").write_text(json.dumps({"env_steps": 999}))  # older than its model
    phase2_of(run, steps=50)
    said = capsys.readouterr().out
    assert "removed .model.pt8k2j.tmp" in said and "rewrote run.json from model.pt" in said
    assert not list(run.glob(".*.tmp")) and json.loads((run / "run.json").read_text())["env_steps"] == 0


def test_a_whole_run_is_left_as_it_is(pretrained, capsys):
    from vgsd_ros.pipeline import phase2_of

    before = (pretrained / "run.json").read_text()
    phase2_of(pretrained, steps=50)
    assert "rewrote" not in capsys.readouterr().out and (pretrained / "run.json").read_text() == before
