"""``vgsd demo`` as a user runs it: the shipped checkpoint in the real-time graph, while an
unrelated CPU-bound process keeps one of the machine's cores busy."""

import os
import re
import subprocess
import sys

import pytest


@pytest.mark.slow
def test_demo_reproduces_every_mode_in_real_time_beside_a_busy_core(tmp_path):
    # the user's environment: no OMP_NUM_THREADS (the nodes pin torch to one thread themselves)
    env = {k: v for k, v in os.environ.items() if k != "OMP_NUM_THREADS"}
    hog = subprocess.Popen(
        [sys.executable, "-c", "import time\nend = time.time() + 240\nwhile time.time() < end: pass"]
    )
    try:
        done = subprocess.run(
            [sys.executable, "-m", "vgsd_ros.cli", "demo", "--out", str(tmp_path / "demo")],
            capture_output=True,
            text=True,
            timeout=200,
            env=env,
        )
    finally:
        hog.kill()
        hog.wait()
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    modes = re.search(r"prior modes reproduced: (\d+)/(\d+)", done.stdout)
    assert modes and modes[1] == modes[2], done.stdout[-2000:]
    answered = re.search(r"commands answered per state: (\d+)/(\d+)", done.stdout)
    assert answered and int(answered[1]) >= 0.95 * int(answered[2]), done.stdout[-2000:]
    assert (tmp_path / "demo" / "demo_bag" / "metadata.yaml").is_file() and (
        tmp_path / "demo" / "trajectories.png"
    ).is_file()


@pytest.mark.slow
@pytest.mark.xdist_group("video_run")
def test_kitchen_demo_runs_the_graph_to_the_end(tmp_path, video_run):
    """A run pretrained on video: sim_node env:=kitchen in real time with the camera at the
    prior's size, policy and reward nodes reading it; the demo records the bag, the contact
    sheet and the tasks each skill achieved, and exits 0."""
    import json

    from vgsd_ros.data.bag_reader import read_prior

    run = video_run
    done = subprocess.run(
        [sys.executable, "-m", "vgsd_ros.cli", "demo", "--checkpoint", str(run), "--out", str(tmp_path / "demo")],
        capture_output=True,
        text=True,
        timeout=200,
    )
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert "| tasks achieved |" in done.stdout
    # the policy acts on camera features and joints of one stamp, nearly every state answered
    answered = re.search(r"commands answered per state: (\d+)/(\d+)", done.stdout)
    assert answered and int(answered[1]) >= 0.9 * int(answered[2]), done.stdout[-2000:]
    metrics = json.loads((tmp_path / "demo" / "demo_metrics.json").read_text())
    assert [s["steps"] for s in metrics["skills"]] == [60] * len(metrics["skills"])  # the kitchen's episode length
    assert (tmp_path / "demo" / "contact_sheet.png").stat().st_size > 1000
    bag = tmp_path / "demo" / "demo_bag"
    assert len(read_prior(bag, topic="camera/image_raw").episodes) >= 1
    assert read_prior(bag, topic="object_states").num_frames >= 60 * len(metrics["skills"])
