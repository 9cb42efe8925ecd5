"""The nodes' control surface, over DDS: a latched skill, `ros2 param set` of the skill and of
exploration, /diagnostics, and the managed nodes' lifecycle through the standard services."""

import json
import time
from pathlib import Path

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from graph_utils import GraphHarness, NodeProcess
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Int32
from std_srvs.srv import Trigger

from msg_adapters import stamp_to_ns
from vgsd_ros.envs import make_env
from vgsd_ros.evaluation.rollouts import rollout_skills
from vgsd_ros.learning.checkpoint import load_checkpoint
from vgsd_ros.nodes.common import latched_qos, reliable_qos

T = 50


def skill_ends(checkpoint) -> dict[int, np.ndarray]:
    agent, _ = load_checkpoint(checkpoint)
    paths, _ = rollout_skills(agent, make_env("pointmass"), 1)
    return {z: p[0][-1] for z, p in paths.items()}


def episode(graph: GraphHarness, reset) -> np.ndarray:
    states: list[tuple[int, np.ndarray]] = []
    sub = graph.node.create_subscription(
        JointState, "joint_states", lambda m: states.append((stamp_to_ns(m.header.stamp), np.array(m.position))), 100
    )
    start = json.loads(graph.call(reset, Trigger.Request(), timeout=30, resend_every=5).message)["stamp_ns"]
    graph.wait_for(lambda: sum(t >= start for t, _ in states) >= T + 1, 30, "an episode")
    graph.node.destroy_subscription(sub)
    return np.stack([x for t, x in states if t >= start][: T + 1])


def set_parameter(graph: GraphHarness, client, name: str, value: ParameterValue):
    request = SetParameters.Request(parameters=[Parameter(name=name, value=value)])
    result = graph.call(client, request, timeout=30, resend_every=5)  # setting a value twice is harmless
    return result.results[0]


def test_a_late_policy_acts_on_the_latched_skill_and_param_set_switches_it(graph, tmp_path, shipped_checkpoint):
    ends = skill_ends(shipped_checkpoint)
    first, other = sorted(ends)[-1], sorted(ends)[0]  # not the policy's default, and another
    skill_pub = graph.node.create_publisher(Int32, "skill", latched_qos())
    skill_pub.publish(Int32(data=first))  # once, before any policy exists
    sim = NodeProcess("sim_node", {"lockstep": "true", "auto_reset": "false", "publish_images": "false"}, tmp_path)
    policy = NodeProcess("policy_node", {"checkpoint": shipped_checkpoint}, tmp_path)
    try:
        reset = graph.node.create_client(Trigger, "reset")
        params = graph.node.create_client(SetParameters, "policy_node/set_parameters")
        graph.wait_for(lambda: params.service_is_ready() and reset.service_is_ready(), 30, "the nodes' services")
        # the latched skill arrives once its topic's endpoints match, which on a busy machine can be
        # after the services are up: until then the policy acts on its default, as it says
        reports = policy_reports(graph)
        on_first = lambda: reports and _values(reports[-1])["skill"] == str(first)  # noqa: E731
        graph.wait_for(on_first, 30, f"the policy on skill {first}")
        assert np.linalg.norm(episode(graph, reset)[-1] - ends[first]) < 0.15
        # ros2 param set policy_node default_skill: refused with the skills it offers, or acted on at once
        refused = set_parameter(
            graph, params, "default_skill", ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=99)
        )
        assert not refused.successful and "expected an integer in [0, 7], got 99" in refused.reason
        switched = set_parameter(
            graph, params, "default_skill", ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=other)
        )
        assert switched.successful
        assert np.linalg.norm(episode(graph, reset)[-1] - ends[other]) < 0.15
        explore = set_parameter(
            graph, params, "explore", ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=True)
        )
        assert explore.successful and "exploration noise on" in policy.log()
        threads = set_parameter(
            graph, params, "torch_threads", ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=2)
        )
        assert not threads.successful and "restart the node" in threads.reason
    finally:
        assert sim.stop() == 0
        assert policy.stop() == 0


def test_sim_policy_and_trainer_report_on_diagnostics(graph, tmp_path, shipped_checkpoint):
    reports: dict[str, DiagnosticStatus] = {}
    graph.node.create_subscription(
        DiagnosticArray, "/diagnostics", lambda m: reports.update({s.name: s for s in m.status}), reliable_qos()
    )
    sim = NodeProcess("sim_node", {"rate_hz": 10.0, "publish_images": "false"}, tmp_path)
    policy = NodeProcess("policy_node", {"checkpoint": shipped_checkpoint}, tmp_path)
    trainer = NodeProcess("trainer_node", {"mode": "live", "out": tmp_path / "run", "idle_timeout_s": 60.0}, tmp_path)
    try:
        wanted = {"/sim_node", "/policy_node", "/trainer_node"}
        graph.wait_for(
            lambda: wanted <= set(reports) and int(_values(reports["/policy_node"])["answered"]) > 20, 40, "reports"
        )
        time.sleep(2.5)  # the rate over a full window
        sim_report, policy_report = reports["/sim_node"], reports["/policy_node"]
        assert sim_report.level == DiagnosticStatus.OK, sim_report.message
        assert 8.5 <= float(_values(sim_report)["steps_per_s"]) <= 11.5 and "of 10 steps/s" in sim_report.message
        values = _values(policy_report)
        assert values["checkpoint"] == str(shipped_checkpoint) and int(values["skill"]) >= 0
        assert int(values["late"]) <= int(values["answered"])
        assert _values(reports["/trainer_node"])["phase"] == "ingesting"
    finally:
        for node in (sim, policy, trainer):
            node.stop()


def policy_reports(graph: GraphHarness) -> list[DiagnosticStatus]:
    """policy_node's /diagnostics reports, as they come."""
    reports: list[DiagnosticStatus] = []

    def on_array(msg: DiagnosticArray) -> None:
        reports.extend(s for s in msg.status if s.name == "/policy_node")

    graph.node.create_subscription(DiagnosticArray, "/diagnostics", on_array, reliable_qos())
    return reports


def _values(status: DiagnosticStatus) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


# Where each transition lands when it succeeds.
GOAL_STATE = {
    Transition.TRANSITION_CONFIGURE: "inactive",
    Transition.TRANSITION_ACTIVATE: "active",
    Transition.TRANSITION_DEACTIVATE: "inactive",
    Transition.TRANSITION_CLEANUP: "unconfigured",
}


def change_state(graph: GraphHarness, node: str, transition: int, timeout: float = 30.0) -> bool:
    """The transition's success. A reply the server dropped (see ``GraphHarness.call``) is recovered
    from the state: the goal state means it succeeded; an unchanged state means it failed or never
    arrived, and sending it again is safe either way (a failed transition leaves the state as it was)."""
    client = graph.node.create_client(ChangeState, f"{node}/change_state")
    request = ChangeState.Request(transition=Transition(id=transition))
    before = lifecycle_state(graph, node)
    deadline = time.monotonic() + timeout
    while True:
        try:
            return graph.call(client, request, timeout=min(5.0, max(deadline - time.monotonic(), 0.1))).success
        except AssertionError:
            now = lifecycle_state(graph, node)
            if now == GOAL_STATE[transition]:
                return True
            if now != before or time.monotonic() >= deadline:
                raise


def lifecycle_state(graph: GraphHarness, node: str) -> str:
    client = graph.node.create_client(GetState, f"{node}/get_state")
    return graph.call(client, GetState.Request(), timeout=30, resend_every=5).current_state.label


def test_a_managed_policy_acts_only_once_configured_and_activated(graph, tmp_path, shipped_checkpoint):
    ends = skill_ends(shipped_checkpoint)
    skill = sorted(ends)[-1]
    commands: list[list[float]] = []
    graph.node.create_subscription(Float64MultiArray, "commands", lambda m: commands.append(list(m.data)), 100)
    sim = NodeProcess("sim_node", {"lockstep": "true", "auto_reset": "false", "publish_images": "false"}, tmp_path)
    policy = NodeProcess(
        "policy_node", {"checkpoint": shipped_checkpoint, "autostart": "false", "default_skill": skill}, tmp_path
    )
    try:
        reset = graph.node.create_client(Trigger, "reset")
        assert lifecycle_state(graph, "policy_node") == "unconfigured"
        graph.call(reset, Trigger.Request(), timeout=30, resend_every=5)
        time.sleep(1.5)  # the sim's heartbeat re-publishes its state: an unconfigured policy answers none
        assert commands == []
        assert change_state(graph, "policy_node", Transition.TRANSITION_CONFIGURE)
        assert lifecycle_state(graph, "policy_node") == "inactive" and "loaded" in policy.log()
        time.sleep(1.5)
        assert commands == []  # configured, not active: still no answer
        assert change_state(graph, "policy_node", Transition.TRANSITION_ACTIVATE)
        assert np.linalg.norm(episode(graph, reset)[-1] - ends[skill]) < 0.15  # every step answered, the mode reached
        params = graph.node.create_client(SetParameters, "policy_node/set_parameters")
        for other in sorted(ends):  # and every other skill's mode
            value = ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=other)
            assert set_parameter(graph, params, "default_skill", value).successful
            assert np.linalg.norm(episode(graph, reset)[-1] - ends[other]) < 0.15, other
        assert change_state(graph, "policy_node", Transition.TRANSITION_DEACTIVATE)
        graph.wait_for(lambda: commands and commands[-1] == [0.0, 0.0], 10, "the command to hold still")
        assert "holding the robot still" in policy.log()
        answered = len(commands)
        graph.call(reset, Trigger.Request(), timeout=30, resend_every=5)
        time.sleep(1.5)
        assert len(commands) == answered  # inactive: no answers
        assert change_state(graph, "policy_node", Transition.TRANSITION_CLEANUP)
        assert lifecycle_state(graph, "policy_node") == "unconfigured"
    finally:
        assert sim.stop() == 0
        assert policy.stop() == 0


def test_configure_fails_on_a_missing_checkpoint_or_joints_it_cannot_command_and_says_why(
    graph, tmp_path, shipped_checkpoint
):
    policy = NodeProcess("policy_node", {"checkpoint": tmp_path / "none", "autostart": "false"}, tmp_path)
    try:
        assert not change_state(graph, "policy_node", Transition.TRANSITION_CONFIGURE)
        assert lifecycle_state(graph, "policy_node") == "unconfigured"
        assert "no model.pt there" in policy.log()
        value = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=str(shipped_checkpoint))
        params = graph.node.create_client(SetParameters, "policy_node/set_parameters")
        assert set_parameter(graph, params, "checkpoint", value).successful  # the next configure loads it
        assert change_state(graph, "policy_node", Transition.TRANSITION_CONFIGURE)
    finally:
        assert policy.stop() == 0
    (tmp_path / "second").mkdir()
    elbow = {"checkpoint": shipped_checkpoint, "autostart": "false", "command_joints": "[elbow, root_x]"}
    policy = NodeProcess("policy_node", elbow, tmp_path / "second")
    try:
        assert not change_state(graph, "policy_node", Transition.TRANSITION_CONFIGURE)
        assert "command_joints: expected the policy's 2 commanded joints ['root_x', 'root_y']" in policy.log()
    finally:
        assert policy.stop() == 0


def test_policy_drives_a_ros2_control_arm_at_its_control_rate(graph, tmp_path, shipped_checkpoint):
    """A joint state broadcaster at 200 Hz, a forward velocity controller whose joints come in the
    other order: the policy commands at control_rate_hz (10, the skills' own), mapped by joint name
    and scaled to m/s, and every skill ends where it ends in the sim."""
    import subprocess
    import sys

    ends = skill_ends(shipped_checkpoint)
    arm_log = open(tmp_path / "standin_arm.log", "w")
    arm = subprocess.Popen(
        [
            sys.executable,
            str(Path(__file__).with_name("standin_arm.py")),
            "--ros-args",
            "-p",
            "joints:=[root_y, root_x]",
        ],
        stdout=arm_log,
        stderr=subprocess.STDOUT,
    )
    policy = NodeProcess(
        "policy_node",
        {
            "checkpoint": shipped_checkpoint,
            "control_rate_hz": 10.0,
            "command_joints": "[root_y, root_x]",
            "command_scale": 0.25,  # PointMass's speed at command 1, m/s
        },
        tmp_path,
        ros_args=["-r", "commands:=velocity_controller/commands"],
    )
    states, commands = [], []
    graph.node.create_subscription(
        JointState, "joint_states", lambda m: states.append(dict(zip(m.name, m.position))), 1000
    )
    graph.node.create_subscription(
        Float64MultiArray,
        "velocity_controller/commands",
        lambda m: commands.append((time.monotonic(), list(m.data))),
        100,
    )
    try:
        reset = graph.node.create_client(Trigger, "standin_arm/reset")
        params = graph.node.create_client(SetParameters, "policy_node/set_parameters")
        graph.wait_for(
            lambda: params.service_is_ready() and reset.service_is_ready() and states, 60, "the arm and the policy"
        )
        for skill, end in ends.items():
            value = ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=skill)
            assert set_parameter(graph, params, "default_skill", value).successful
            graph.call(reset, Trigger.Request(), timeout=30, resend_every=5)
            start, states_at = time.monotonic(), len(states)
            time.sleep(T * 0.1 + 0.3)  # an episode of the skill's 50 steps at 10 Hz
            reached = np.array([states[-1]["root_x"], states[-1]["root_y"]])
            assert np.linalg.norm(reached - end) < 0.15, (skill, reached.tolist(), end.tolist())
            sent = [t for t, _ in commands if t >= start + 1.0]
            rate = (len(sent) - 1) / (sent[-1] - sent[0])
            assert 9.0 <= rate <= 11.0, rate  # commands at control_rate_hz, not at the broadcaster's 200 Hz
            assert (len(states) - states_at) / (T * 0.1) > 150  # the broadcaster did publish at ~200 Hz
        assert all(max(abs(v) for v in c) <= 0.25 + 1e-9 for _, c in commands)  # within the bound, in m/s
    finally:
        assert policy.stop() == 0
        arm.terminate()
        arm.wait(timeout=10)
        arm_log.close()
