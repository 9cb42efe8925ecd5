"""The launch files under launch/: each names only executables, parameters and files the package
has. ``launch`` and ``launch_ros`` are not on this machine's registries, so the files are read as
code here (every ``node(...)`` and ``arguments(...)`` they call) and checked against the real
nodes' declared parameters; where those packages import, each file is also loaded as ros2
launch loads it."""

import ast
import importlib.util
from pathlib import Path

import pytest
from graph_utils import NodeProcess
from rcl_interfaces.srv import ListParameters

REPO = Path(__file__).resolve().parents[2]
LAUNCH_FILES = sorted((REPO / "launch").glob("*.launch.py"))
ARGUMENTS = {"namespace", "checkpoint", "params_file", "use_sim_time"}


def calls(path: Path, name: str) -> list[ast.Call]:
    return [
        c
        for c in ast.walk(ast.parse(path.read_text()))
        if isinstance(c, ast.Call) and isinstance(c.func, ast.Name) and c.func.id == name
    ]


GRAPH = REPO / "vgsd_ros" / "launch_graph.py"  # what the launch files build their graphs with


def launched(path: Path) -> dict[str, set[str]]:
    """Executable → the parameters the file gives it (beside its params_file and use_sim_time);
    a file that calls ``skill_graph`` starts the nodes that function starts."""
    nodes = calls(path, "node") + (calls(GRAPH, "node") if calls(path, "skill_graph") else [])
    return {c.args[0].value: {k.arg for k in c.keywords} - {"namespace"} for c in nodes}


def defaults_call(path: Path) -> ast.Call:
    """The file's ``arguments(...)`` or ``skill_graph(...)`` call: its shipped defaults and env."""
    (call,) = calls(path, "arguments") + calls(path, "skill_graph")
    return call


def console_scripts() -> set[str]:
    """The executables setup.py installs (its console_scripts: "name = module:function")."""
    setup = ast.parse((REPO / "setup.py").read_text())
    return {
        n.value.split("=")[0].strip()
        for n in ast.walk(setup)
        if isinstance(n, ast.Constant) and isinstance(n.value, str) and " = vgsd_ros." in n.value
    }


def test_there_are_the_three_graphs():
    assert [p.name for p in LAUNCH_FILES] == [
        "fleet.launch.py",
        "kitchen.launch.py",
        "online_training.launch.py",
        "pointmass.launch.py",
    ]


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_each_file_names_executables_and_files_the_package_has(path):
    assert set(launched(path)) <= console_scripts()
    args = defaults_call(path)
    for shipped in (a.value for a in args.args):  # the default checkpoint and parameter file
        assert (REPO / shipped).exists(), shipped
    env = {k.arg: k.value.value for k in args.keywords}.get("env")
    assert env in ("pointmass", "kitchen")
    source = path.read_text() + (GRAPH.read_text() if calls(path, "skill_graph") else "")
    assert 'node("sim_node", env=LaunchConfiguration("env")' in source  # the env argument reaches sim_node


def test_every_parameter_a_launch_file_gives_is_one_its_node_declares(graph, tmp_path, shipped_checkpoint):
    given: dict[str, set[str]] = {}
    for path in LAUNCH_FILES:
        for executable, params in launched(path).items():
            given.setdefault(executable, set()).update(params)
    started = {
        "sim_node": NodeProcess("sim_node", {"publish_images": "false"}, tmp_path),
        "policy_node": NodeProcess("policy_node", {"checkpoint": shipped_checkpoint}, tmp_path),
        "skill_reward_node": NodeProcess("skill_reward_node", {"checkpoint": shipped_checkpoint}, tmp_path),
        "trainer_node": NodeProcess("trainer_node", {"mode": "live", "out": tmp_path / "run"}, tmp_path),
    }
    try:
        assert set(given) <= set(started)
        for executable, params in given.items():
            client = graph.node.create_client(ListParameters, f"{executable}/list_parameters")
            declared = set(graph.call(client, ListParameters.Request(), timeout=30, resend_every=5).result.names)
            assert "use_sim_time" in declared
            assert params <= declared, (executable, params - declared)
    finally:
        for node in started.values():
            node.stop()


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_each_file_loads_as_ros2_launch_loads_it(path):
    pytest.importorskip("launch_ros", reason="launch_ros is not installed here (not on this machine's registries)")
    from launch import LaunchContext
    from launch.actions import DeclareLaunchArgument, OpaqueFunction
    from launch_ros.actions import Node

    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    entities = module.generate_launch_description().entities
    assert {e.name for e in entities if isinstance(e, DeclareLaunchArgument)} >= ARGUMENTS
    opaque = [e for e in entities if isinstance(e, OpaqueFunction)]
    if opaque:  # the fleet: its nodes come when the robots argument is known
        context = LaunchContext()
        context.launch_configurations.update({"robots": "3", "env": "pointmass", "checkpoint": "run"})
        (fleet,) = opaque
        nodes = [e for e in fleet.execute(context) if isinstance(e, Node)]
        assert len(nodes) == 3 * 3 + 1
    else:
        assert len([e for e in entities if isinstance(e, Node)]) == len(launched(path))
