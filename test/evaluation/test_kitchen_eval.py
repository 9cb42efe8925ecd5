"""Kitchen skills from pixels: the task rule on hand-made object paths, and train → eval end to end."""

import json

import numpy as np
import pytest

from vgsd_ros.data.bag_reader import read_prior
from vgsd_ros.envs.kitchen import OBJECT_JOINTS, TASKS, task_progress, tasks_achieved
from vgsd_ros.evaluation.kitchen_eval import Rollout, kitchen_metrics


def objects_path(task: str | None, solved_steps: int, T: int = 20) -> np.ndarray:
    """Object joints at rest, with ``task``'s joint at its goal on the last ``solved_steps`` steps."""
    path = np.zeros((T, len(OBJECT_JOINTS)))
    if task:
        path[T - solved_steps :, OBJECT_JOINTS.index(TASKS[task].joint)] = TASKS[task].goal
    return path


def test_a_task_is_achieved_when_solved_on_more_than_five_steps():
    assert tasks_achieved(objects_path("light_on", 6)) == ["light_on"]
    assert tasks_achieved(objects_path("light_on", 5)) == []  # R3M: more than five
    near = objects_path("micro_open", 8)
    near[:, OBJECT_JOINTS.index("microwave")] *= 0.8  # -1.0: within 0.314 of -1.25
    assert tasks_achieved(near) == ["micro_open"]
    assert tasks_achieved(objects_path(None, 0)) == []


def test_each_task_is_scored_within_its_own_episode():
    """A 60-step rollout: the left door's episode is all of it, the other tasks' their first 50."""
    late = objects_path("sdoor_open", 8, T=61)  # solved on steps 53-60 only
    assert tasks_achieved(late) == [] and tasks_achieved(late[:51]) == []
    assert tasks_achieved(objects_path("sdoor_open", 16, T=61)) == ["sdoor_open"]  # from step 45: 6 steps in its 50
    assert tasks_achieved(objects_path("ldoor_open", 8, T=61)) == ["ldoor_open"]


def test_progress_is_how_far_each_object_went_towards_its_goal():
    path = np.zeros((4, len(OBJECT_JOINTS)))
    door = OBJECT_JOINTS.index("slide_cabinet")
    path[:, door] = [0.0, 0.11, 0.22, 0.11]  # half way to 0.44 at best, then back
    path[:, OBJECT_JOINTS.index("light_switch")] = [0.0, 0.1, 0.0, 0.0]  # the wrong way: none
    progress = task_progress(path)
    assert progress["sdoor_open"] == 0.5 and progress["light_on"] == 0.0 and progress["knob1_on"] == 0.0


def rollout(skill, task):
    r = Rollout(skill)
    r.objects = list(objects_path(task, 10))
    return r


def test_metrics_give_each_task_its_own_skill_only_when_one_to_one():
    rollouts = [
        rollout(0, "light_on"),
        rollout(0, "light_on"),
        rollout(1, "sdoor_open"),
        rollout(1, None),
        rollout(2, "knob1_on"),
        rollout(2, None),
        rollout(2, None),
    ]
    m = kitchen_metrics(rollouts)
    rates = {s["skill"]: s["success_rate"] for s in m["skills"]}
    assert rates[0]["light_on"] == 1.0 and rates[1]["sdoor_open"] == 0.5 and rates[2]["knob1_on"] == 1 / 3
    assert m["task_skill"] == {"light_on": 0, "sdoor_open": 1}  # knob1_on: under half of its skill's rollouts
    assert m["tasks_with_own_skill"] == 2
    # one skill that does two tasks equally is no task's own
    both = [rollout(0, "light_on"), rollout(0, "sdoor_open")]
    assert kitchen_metrics(both)["task_skill"] == {}


@pytest.mark.slow
@pytest.mark.xdist_group("video_run")
def test_train_and_eval_a_video_run_in_the_kitchen(tmp_path, video_run, capsys):
    import shutil

    from vgsd_ros.cli import main

    run = tmp_path / "run"
    shutil.copytree(video_run, run)
    # a video alone has no joint readings for the demonstrations: they are read off its frames, by a
    # reader of the robot's own frames (play, then a round of re-enactment, then render and compare)
    reader = ["joint_reader_play=24", "joint_reader_rounds=1", "joint_reader_fit_steps=20"]
    reader += ["joint_reader_refine_steps=10", "joint_reader_compare_every=10", "seed_frames=50"]
    args = ["--steps", "150", *(a for setting in reader for a in ("--set", setting)), "--quiet"]
    assert main(["train", "--run", str(run), *args]) == 0
    said = capsys.readouterr().out
    assert "the demonstrations' joints read off its frames" in said and "synthesis round 1 of 1" in said
    assert "render and compare at every 10th frame" in said
    meta = json.loads((run / "run.json").read_text())
    assert meta["env_steps"] == 150 and meta["phase"] == "train"
    # continued, phase 2 goes on from the saved reading instead of playing again
    assert (run / "joint_reading.npz").is_file()
    assert main(["train", "--run", str(run), "--steps", "50", "--quiet"]) == 0
    assert "joint_reading.npz read them" in capsys.readouterr().out
    out = tmp_path / "eval"
    assert main(["eval", "--run", str(run), "--out", str(out), "--episodes-per-skill", "1"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert [set(s["success_rate"]) for s in metrics["skills"]] == [set(TASKS)] * len(metrics["skills"])
    assert (out / "contact_sheet.png").stat().st_size > 1000
    for s in metrics["skills"]:  # how near each skill came, in metres and in object progress
        assert set(s["closest_m"]) == set(TASKS) and all(0.0 < d < 3.0 for d in s["closest_m"].values())
        assert all(s["closest_m"][t] <= s["start_m"][t] for t in TASKS)
        assert set(s["progress"]) == set(TASKS)
    video = read_prior(out / "rollouts", topic="camera/image_raw")
    skills = [s["skill"] for s in metrics["skills"]]
    assert video.labels == [f"skill:{z}" for z in skills] and all(e.shape == (61, 48, 48, 3) for e in video.episodes)
    objects = read_prior(out / "rollouts", topic="object_states")
    assert objects.joint_names == OBJECT_JOINTS and all(len(e) == 61 for e in objects.episodes)
    assert read_prior(out / "rollouts").joint_names[0] == "robot:panda0_joint1"
