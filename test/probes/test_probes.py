"""Every probe, run as a user runs it (a subprocess from the repository root) on a tiny budget: a
probe that no longer runs against today's code fails here, not in the next experiment."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
CHECKPOINT = REPO / "checkpoints" / "pointmass_cardinal"
KITCHEN = REPO / "checkpoints" / "kitchen"


def probe(*args: str, timeout: float = 300, env: dict[str, str] | None = None) -> str:
    """Run ``probes/<args[0]>`` with the rest as its arguments (``env``: variables beside this
    process's); its stdout (a failure shows its stderr)."""
    script = REPO / "probes" / args[0]
    cmd = ["bash", str(script)] if script.suffix == ".sh" else [sys.executable, str(script)]
    env = os.environ | {"OMP_NUM_THREADS": "1", "MUJOCO_GL": "egl"} | (env or {})
    done = subprocess.run([*cmd, *args[1:]], cwd=REPO, env=env, capture_output=True, text=True, timeout=timeout)
    assert done.returncode == 0, f"{args[0]} failed:\n{done.stdout[-2000:]}\n{done.stderr[-4000:]}"
    return done.stdout


@pytest.fixture(scope="module")
def kitchen_prior(tmp_path_factory) -> Path:
    """Two kitchen tasks, two 20-step episodes each (JPEG, with joint readings)."""
    out = tmp_path_factory.mktemp("probe_kitchen") / "prior"
    cmd = ["prior", "kitchen", "--tasks", "light_on,sdoor_open", "--episodes", "2", "--steps", "20"]
    from vgsd_ros.cli import main

    assert main([*cmd, "--compressed", "jpeg", "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def bench_cache(tmp_path_factory) -> Path:
    """Where the finetuning probes keep the skills they train (the bench's --quick budget)."""
    return tmp_path_factory.mktemp("probe_bench")


def test_critic_accuracy():
    out = probe(
        "critic_accuracy.py", str(CHECKPOINT), "--every", "25", "--commands-at-step", "40", "--actions-at", "0.3"
    )
    assert "Q − return over all steps" in out and "best by return" in out and "full out Q" in out


def test_pointmass_returns():
    out = probe("pointmass_returns.py", str(CHECKPOINT), str(REPO / "bags/pointmass_cardinal"))
    assert out.count("mode path") == 4  # one line per mode of the cardinal prior


def test_skill_codes():
    out = probe("skill_codes.py", str(REPO / "bags/pointmass_cardinal"), "--seeds", "0", "--pretrain-steps", "60")
    assert "cardinal_0" in out and "live skills" in out


def test_unseen_priors(tmp_path):
    out = probe("unseen_priors.py", str(tmp_path), "--episodes", "6")
    assert {p.name for p in tmp_path.iterdir()} == {"three_stops", "out_and_stay", "corners", "rays_120", "loops"}
    assert "6 episodes" in out


def test_behaviour_tests(tmp_path):
    from vgsd_ros.data.prior import write_pointmass_prior

    bag = write_pointmass_prior("rays", 6, tmp_path / "rays", seed=1, mover="free")
    settings = "pretrain_steps=20 train_steps=100 seed_frames=50"
    env = {"OUT": str(tmp_path / "out"), "RUNS": str(tmp_path / "runs"), "SETTINGS": settings, "EPISODES": "1"}
    probe("behaviour_tests.sh", f"{bag}:0", env=env)
    summary = (tmp_path / "out" / "summary.md").read_text()
    assert "| rays_s0 |" in summary and (tmp_path / "out" / "rays_s0" / "metrics.json").exists()


def test_kitchen_experts(tmp_path):
    out = probe("kitchen_experts.py", "--seeds", "1", "--tasks", "light_on", "--out", str(tmp_path / "e.json"))
    assert "light_on" in out and json.loads((tmp_path / "e.json").read_text())


def test_kitchen_returns(tmp_path):
    out = probe(
        "kitchen_returns.py", str(KITCHEN), "--seeds", "1", "--tasks", "light_on", "--out", str(tmp_path / "r.json")
    )
    assert "light_on" in out and "expert" in json.loads((tmp_path / "r.json").read_text())["tasks"]["light_on"]


@pytest.mark.slow
def test_kitchen_imitation(tmp_path):
    args = ["--labels", "controller", "--camera", "prior", "--steps", "10", "--episodes", "1"]
    noise = ["--actor-inputs", "joints", "--joint-noise", "0.02", "--noise-correction", "0.5"]  # all: the default
    noise += ["--moved-share", "0.5", "--hold-grip"]
    trace = ["--trace", "sdoor_open"]
    out = probe("kitchen_imitation.py", str(KITCHEN), *args, *noise, *trace, "--out", str(tmp_path / "i.json"))
    assert "controller, camera prior, actor inputs joints" in out
    assert "trace: sdoor_open, skill" in out and " 49 command [" in out  # every step of a 50-step task


def test_kitchen_demo_replay(tmp_path, kitchen_prior):
    out = probe("kitchen_demo_replay.py", str(kitchen_prior), "--episodes", "1", "--out", str(tmp_path / "r.json"))
    assert "light_on     " in out and "sdoor_open   " in out and "all: " in out
    assert json.loads((tmp_path / "r.json").read_text())["tasks"]["light_on"]["episodes"] == 1


@pytest.mark.slow
def test_kitchen_seeds(tmp_path, kitchen_prior):
    tiny = ["--pretrain-set", "pretrain_steps=20", "--pretrain-set", "feature_dim=8"]
    tiny += ["--set", "train_steps=120", "--set", "seed_frames=60", "--actor", "inline"]
    out = probe(
        "kitchen_seeds.py",
        "--work",
        str(tmp_path),
        "--seeds",
        "0",
        "--prior",
        str(kitchen_prior),
        *tiny,
        "--episodes-per-skill",
        "1",
    )
    assert "seed 0:" in out and json.loads((tmp_path / "seeds.json").read_text())["seeds"][0]["env_steps"] == 120


def test_kitchen_pose(tmp_path, kitchen_prior):
    out = probe(
        "kitchen_pose.py",
        "--frames",
        "40",
        "--epochs",
        "1",
        "--prior",
        str(kitchen_prior),
        "--out",
        str(tmp_path / "p.json"),
    )
    report = json.loads((tmp_path / "p.json").read_text())
    assert "MAE held-out play" in out and len(report["epochs"][0]["prior"]) == 9


def test_kitchen_skills(tmp_path, kitchen_prior):
    args = ["--work", str(tmp_path), "--prior", str(kitchen_prior), "--tasks", "light_on,sdoor_open"]
    args += ["--unseen-episodes", "1", "--variants", "default", "--set", "pretrain_steps=20", "--set", "feature_dim=8"]
    out = probe("kitchen_skills.py", *args, "--out", str(tmp_path / "s.json"))
    assert "JPEG moves features" in out and "default" in json.loads((tmp_path / "s.json").read_text())["variants"]


def test_finetune_variants(bench_cache):
    out = probe("finetune_variants.py", str(bench_cache), "--quick", "--tasks", "between")
    assert json.loads(out.splitlines()[-1])["task"] == "between"


def test_finetune_exploration(bench_cache):
    out = probe("finetune_exploration.py", str(bench_cache), "--quick", "--episodes", "2", "--schemes", "random,skills")
    assert all("random" in json.loads(line) for line in out.splitlines())


def test_code_searches(bench_cache):
    for design in ("model",):  # the grid is finetuning's own search, tested with it
        out = probe(
            "code_searches.py",
            str(bench_cache),
            "--quick",
            "--episodes",
            "3",
            "--methods",
            "vgsd",
            "--seeds",
            "0",
            "--design",
            design,
        )
        assert {json.loads(line)["design"] for line in out.splitlines()} == {design}


def test_kitchen_camera(tmp_path):
    work = tmp_path / "camera"
    args = ["--work", str(work), "--looks", "same,shift_warm_dark", "--tasks", "light_on,sdoor_open"]
    out = probe("kitchen_camera.py", *args, "--episodes", "1", "--steps", "6", "--run", str(KITCHEN))
    assert "shift_warm_dark" in out and "per-video centred" in out
    results = json.loads((work / "camera.json").read_text())
    assert set(results[str(KITCHEN)]) == {"same", "shift_warm_dark"}
    table = probe("kitchen_camera.py", "--work", str(work), "--table", f"shipped={KITCHEN}")
    assert "| shift_warm_dark | " in table and "shipped, centred" in table


def test_kitchen_joint_reading(tmp_path, kitchen_prior):
    """The reader is scored on the prior after play, each round and render and compare; a video-only bag is
    re-enacted from and written again with a joint reading beside each of its frames."""
    from vgsd_ros.cli import main
    from vgsd_ros.data.bag_reader import has_topic, read_prior
    from vgsd_ros.learning.joint_reading import saved_readings

    video = tmp_path / "video"
    cmd = ["prior", "kitchen", "--tasks", "light_on", "--episodes", "1", "--steps", "10", "--video-only"]
    assert main([*cmd, "--compressed", "jpeg", "--out", str(video)]) == 0
    args = ["--prior", str(kitchen_prior), "--play", "20", "--rounds", "0.1", "--per-round", "10"]
    args += ["--fit-steps", "5", "--refine-steps", "5", "--compare-every", "8"]
    args += ["--label", str(video), "--labelled", str(tmp_path / "labelled")]
    out = probe("kitchen_joint_reading.py", *args, "--out", str(tmp_path / "r.json"))
    report = json.loads((tmp_path / "r.json").read_text())
    assert "synthesis 1" in out and set(report["readers"]) == {"play", "synthesis 1", "render and compare"}
    assert len(report["readers"]["play"]["mae_per_joint"]) == 9
    assert report["readers"]["synthesis 1"]["trained_on_frames"] == 20 + 10
    assert len(report["explained_on_fresh_postures"]) == 9
    assert not has_topic(video, "joint_states")
    joints = read_prior(tmp_path / "labelled", topic="joint_states")
    frames = read_prior(tmp_path / "labelled", topic="camera/image_raw")
    assert [len(e) for e in joints.episodes] == [len(e) for e in frames.episodes] == [11]
    assert joints.labels == ["light_on"] and np.isfinite(joints.episodes[0]).all()
    # a phase-2 reading (demo_joints: read) of the prior's episodes, scored against the joints it recorded
    frames = read_prior(kitchen_prior, topic="camera/image_raw")
    joints = read_prior(kitchen_prior, topic="joint_states")
    lengths = [len(e) for e in frames.episodes]
    # the recorded joints at each frame's stamp, the arm's big joints 0.1 rad off
    at = [np.clip(np.searchsorted(j, f), 0, len(j) - 1) for f, j in zip(frames.stamps_ns, joints.stamps_ns)]
    reading = np.concatenate([q[i] for q, i in zip(joints.episodes, at)]) + np.r_[[0.1] * 4, [0.0] * 5]
    np.savez(tmp_path / "reading.npz", readings=reading, lengths=lengths)
    args = [
        "--prior",
        str(kitchen_prior),
        "--reading",
        str(tmp_path / "reading.npz"),
        "--out",
        str(tmp_path / "p.json"),
    ]
    args += ["--compare-every", "30", "--compared-out", str(tmp_path / "compared.npz")]
    assert "phase 2 " in probe("kitchen_joint_reading.py", *args)
    readers = json.loads((tmp_path / "p.json").read_text())["readers"]
    scored = readers["phase 2"]["mae_per_joint"]
    assert len(scored) == 9 and 0.09 < np.mean(scored[:4]) < 0.11
    # render and compare brings the big joints closer to the recorded (the wrist, a few pixels of this
    # small frame, it may turn to a posture that looks alike)
    assert np.mean(readers["render and compare"]["mae_per_joint"][:4]) < 0.7 * np.mean(scored[:4])
    assert saved_readings(tmp_path / "compared.npz")[0].shape == (lengths[0], 9)
    # what the frames show: the fingers' whole range moves the robot's rendering less than 0.02 rad of its base
    args = ["--prior", str(kitchen_prior), "--visibility", "4", "--out", str(tmp_path / "v.json")]
    out = probe("kitchen_joint_reading.py", *args)
    seen = json.loads((tmp_path / "v.json").read_text())["visibility"]
    assert "fingers shut to open" in out and seen["frames"] == 4
    assert 0.0 < seen["fingers_shut_to_open"] < seen["joint1_by_0.02_rad"]
