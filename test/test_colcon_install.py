"""The package as ROS users install it: built by colcon into a workspace, its executables found
through the ament index (as `ros2 run` finds them), run away from the source checkout."""

import os
import subprocess
import sys
from pathlib import Path

import pytest
from graph_utils import GraphHarness, NodeProcess
from std_msgs.msg import Float64MultiArray, Int32

COLCON = Path(sys.executable).parent / "colcon"


@pytest.fixture(scope="module")
def workspace(tmp_path_factory, repo) -> dict[str, str]:
    """A colcon build of the checkout and the environment `source install/setup.bash` gives."""
    if not COLCON.exists():
        pytest.fail(f"{COLCON} is missing: scripts/setup.sh installs colcon with the test tools")
    ws = tmp_path_factory.mktemp("ws")
    subprocess.run(
        [
            str(COLCON),
            "--log-base",
            str(ws / "log"),
            "build",
            "--paths",
            str(repo),
            "--build-base",
            str(ws / "build"),
            "--install-base",
            str(ws / "install"),
            "--event-handlers",
            "console_direct-",
        ],
        check=True,
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ws,
    )
    prefix = ws / "install" / "vgsd_ros"
    site = next(prefix.glob("lib/python3*/site-packages"))
    env = dict(os.environ, AMENT_PREFIX_PATH=str(prefix), PYTHONPATH=str(site))
    return {"prefix": str(prefix), "env": env, "cwd": str(ws)}


def ros2_run_path(workspace, executable: str) -> str:
    """Where `ros2 run vgsd_ros EXECUTABLE` looks: the package's prefix from the ament index, lib/vgsd_ros."""
    out = subprocess.run(
        [sys.executable, "-c", "from ament_index_python.packages import get_package_prefix as p; print(p('vgsd_ros'))"],
        env=workspace["env"],
        capture_output=True,
        text=True,
        check=True,
        cwd=workspace["cwd"],
    )
    path = Path(out.stdout.strip()) / "lib" / "vgsd_ros" / executable
    assert path.is_file() and os.access(path, os.X_OK), f"{path}: no executable there"
    return str(path)


def test_the_installed_package_runs_from_its_share_directory(workspace):
    share = Path(workspace["prefix"]) / "share" / "vgsd_ros"
    probe = (
        "import vgsd_ros; from vgsd_ros.paths import default_config_path, resolve_shipped; "
        "print(vgsd_ros.__file__); print(default_config_path()); "
        "print(resolve_shipped('checkpoints/pointmass_cardinal'))"
    )
    out = subprocess.run(
        [sys.executable, "-c", probe],
        env=workspace["env"],
        cwd=workspace["cwd"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    assert out[0].startswith(workspace["prefix"])  # the installed code, not the checkout's
    assert out[1:] == [str(share / "config" / "pointmass.yaml"), str(share / "checkpoints" / "pointmass_cardinal")]
    # ros2 launch vgsd_ros <file> finds the launch files here, and they the files they default to
    launch_files = sorted(p.name for p in (share / "launch").glob("*.launch.py"))
    assert launch_files == ["fleet.launch.py", "kitchen.launch.py", "online_training.launch.py", "pointmass.launch.py"]
    for shipped in ("config/finetune_bench.yaml", "config/kitchen.yaml", "checkpoints/kitchen/model.pt"):
        assert (share / shipped).is_file(), shipped
    vgsd = subprocess.run(
        [ros2_run_path(workspace, "vgsd"), "--help"],
        env=workspace["env"],
        cwd=workspace["cwd"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert vgsd.returncode == 0 and "demo" in vgsd.stdout


def test_installed_nodes_find_the_shipped_files_and_talk(workspace, tmp_path):
    """sim_node with the installed parameter file and policy_node with the shipped checkpoint named
    as in the README, both started through the ament index from outside the checkout."""
    share = Path(workspace["prefix"]) / "share" / "vgsd_ros"
    run = dict(env=workspace["env"], cwd=tmp_path)
    sim = NodeProcess(
        "sim_node",
        {"rate_hz": 10.0},
        tmp_path,
        ["--params-file", str(share / "config" / "pointmass.yaml")],
        executable=ros2_run_path(workspace, "sim_node"),
        **run,
    )
    policy = NodeProcess(
        "policy_node",
        {"checkpoint": "checkpoints/pointmass_cardinal"},
        tmp_path,
        executable=ros2_run_path(workspace, "policy_node"),
        **run,
    )
    harness = GraphHarness("colcon_install_test")
    commands = []
    try:
        harness.node.create_subscription(Float64MultiArray, "commands", commands.append, 10)
        skill = harness.node.create_publisher(Int32, "skill", 10)
        harness.wait_for(lambda: harness.node.count_subscribers("skill") > 0, 60, "the installed policy_node on skill")
        skill.publish(Int32(data=0))
        harness.wait_for(lambda: len(commands) >= 5, 60, "commands from the installed policy_node")
        assert sim.alive() and policy.alive()
        assert f"from {share}/checkpoints/pointmass_cardinal/model.pt" in policy.log()
    finally:
        harness.close()
        logs = {n.log_path.stem: n for n in (sim, policy)}
        codes = {name: n.stop() for name, n in logs.items()}
    assert codes == {"sim_node": 0, "policy_node": 0}, {k: logs[k].log() for k in logs}
