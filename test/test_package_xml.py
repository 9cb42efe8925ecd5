"""package.xml names only dependencies rosdep resolves: ROS packages, and the python3-* keys of
rosdistro's rosdep/python.yaml; what has no key is a pip requirement of setup.py."""

import ast
import xml.etree.ElementTree as ET
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
#: the python3-* keys of rosdistro's rosdep/python.yaml this package uses (read there: each maps to
#: a Debian/Ubuntu package). torch, mujoco, rosbags, tensorboard, zstandard and the kitchen's
#: packages have no live key (python3-pytorch-pip is end-of-life), so they are pip requirements.
PYTHON_KEYS = {
    "python3-numpy",
    "python3-yaml",
    "python3-opencv",
    "python3-matplotlib",
    "python3-tqdm",
    "python3-pytest",
}
ROS_PACKAGES = {
    "rclpy",
    "ament_index_python",
    "std_msgs",
    "std_srvs",
    "sensor_msgs",
    "diagnostic_msgs",
    "lifecycle_msgs",
    "rosgraph_msgs",
    "builtin_interfaces",
    "rcl_interfaces",
    "launch",
    "launch_ros",
}


def dependencies() -> set[str]:
    root = ET.parse(REPO / "package.xml").getroot()
    return {e.text for e in root if e.tag.endswith("depend")}


def test_every_key_resolves_and_no_pip_key_is_left():
    deps = dependencies()
    assert not any(d.endswith("-pip") for d in deps)
    assert deps <= PYTHON_KEYS | ROS_PACKAGES, deps - PYTHON_KEYS - ROS_PACKAGES


def test_the_message_packages_the_code_imports_are_declared():
    imported = set()
    for path in (REPO / "vgsd_ros").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module:
                imported.add(node.module.split(".")[0])
            elif isinstance(node, ast.Import):
                imported.update(a.name.split(".")[0] for a in node.names)
    ros = {m for m in imported if m.endswith(("_msgs", "_srvs", "_interfaces")) or m in ROS_PACKAGES}
    assert ros <= dependencies(), ros - dependencies()


def test_what_has_no_key_is_a_pip_requirement():
    setup = ast.parse((REPO / "setup.py").read_text())
    requirements = {
        n.value.split(">")[0].split("=")[0]
        for n in ast.walk(setup)
        if isinstance(n, ast.Constant) and isinstance(n.value, str) and (">=" in n.value or "==" in n.value)
    }
    assert {"torch", "mujoco", "rosbags", "zstandard", "tensorboard", "gymnasium-robotics"} <= requirements
