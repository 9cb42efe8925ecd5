"""Phase 3 in the kitchen: a task's reward and success from the object joints, the replay keeping
them beside the observations, and ``vgsd finetune-bench --env kitchen`` end to end."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from vgsd_ros.data.replay import EpisodeReplay
from vgsd_ros.envs.kitchen import OBJECT_JOINTS, TASKS
from vgsd_ros.learning.finetune import ObjectTask, ReachTask, parse_task

ROOT = Path(__file__).resolve().parents[2]


def test_a_kitchen_task_is_rewarded_and_scored_from_its_object_joint():
    """Reward 1 for each step that ends with the task's joint at its goal, read from the object
    joints after the observation's own values; success by vgsd eval's rule (more than 5 steps)."""
    task = parse_task("micro_open")
    assert isinstance(task, ObjectTask) and task.state_dim == len(OBJECT_JOINTS)
    obs = np.zeros((11, 3))
    objects = np.zeros((11, len(OBJECT_JOINTS)))
    objects[4:, OBJECT_JOINTS.index(TASKS["micro_open"].joint)] = TASKS["micro_open"].goal
    path = np.concatenate([obs, objects], 1)
    rewards = task.reward(torch.as_tensor(path[1:])[None])
    assert rewards.tolist() == [[0.0] * 3 + [1.0] * 7]
    assert task.success(path) and not task.success(path[:9])  # 7 solved steps, then 5
    assert not parse_task("light_on").success(path)
    assert task.nearness(torch.as_tensor(path)) == 1.0
    assert isinstance(parse_task("reach:0.5,0"), ReachTask)
    with pytest.raises(ValueError, match="or a kitchen task, bottom_burner|or a kitchen task"):
        parse_task("microwave_open")


def test_the_replay_keeps_extra_values_beside_each_episode():
    replay = EpisodeReplay(200, 10, 2, 1, extra_dim=3)
    obs = np.arange(22, dtype=np.float32).reshape(11, 2)
    extra = np.arange(33, dtype=np.float32).reshape(11, 3) + 100
    replay.add_episode(obs, np.zeros((10, 1)), 0, extra)
    b = replay.sample(8, 2, 3, np.random.default_rng(0))
    np.testing.assert_array_equal(b["extra_seq"][:, 0], extra[b["t"]])
    np.testing.assert_array_equal(b["extra_seq"][:, 2], extra[b["t"] + 2])
    with pytest.raises(ValueError, match="expected 11 × 3 extra values, got none"):
        replay.add_episode(obs, np.zeros((10, 1)), 0)
    with pytest.raises(ValueError, match="expected none extra values"):
        EpisodeReplay(200, 10, 2, 1).add_episode(obs, np.zeros((10, 1)), 0, extra)


@pytest.mark.slow
def test_the_kitchen_finetune_bench_runs_every_cell(tmp_path, monkeypatch):
    """``vgsd finetune-bench --env kitchen --quick`` on the shipped kitchen skills (one seed, one
    task): both cells finetune and the summary has the layout of the PointMass bench's."""
    from vgsd_ros.cli import main
    from vgsd_ros.learning import finetune

    monkeypatch.setattr(finetune, "SELECTION_TRIALS", 1)  # a trial of each skill is enough to run the path
    skills = tmp_path / "skills"
    shutil.copytree(ROOT / "checkpoints/kitchen", skills / "seed_0", ignore=shutil.ignore_patterns("replay.npz"))
    out = tmp_path / "out"
    argv = ["finetune-bench", "--env", "kitchen", "--quick", "--tasks", "light_on", "--jobs", "1", "--quiet"]
    assert main([*argv, "--skills", str(skills), "--out", str(out)]) == 0
    bench = json.loads((out / "kitchen_finetune.json").read_text())
    assert bench["env"] == "kitchen" and list(bench["tasks"]) == ["light_on"]
    for method in ("vgsd", "scratch"):
        r = bench["tasks"]["light_on"][method]
        assert len(r["steps_to_success"]) == len(r["final_success"]) == 1
        assert [s for s, _ in r["curves"][0]][-1] >= 120
    assert bench["tasks"]["light_on"]["scratch"]["selection_steps"] == [0]
    assert (out / "kitchen_finetune.png").stat().st_size > 0
    assert "each kitchen task" in (out / "kitchen_finetune.md").read_text()
