"""What the launch files under launch/ share: their arguments, and a node of this package with
them. Imported by those files only (it needs ``launch`` and ``launch_ros``, which a ROS 2
installation has and this package's own install does not ask for)."""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

PACKAGE = "vgsd_ros"


def shared(*parts: str) -> PathJoinSubstitution:
    """A file of the installed package (share/vgsd_ros/...)."""
    return PathJoinSubstitution([FindPackageShare(PACKAGE), *parts])


def arguments(checkpoint: str, params_file: str, env: str | None = None) -> list[DeclareLaunchArgument]:
    """namespace, checkpoint, params_file, use_sim_time (and env where the graph has a simulator)."""
    args = [
        DeclareLaunchArgument("namespace", default_value="", description="the robot's namespace, e.g. robot_1"),
        DeclareLaunchArgument(
            "checkpoint", default_value=shared(*checkpoint.split("/")), description="a run directory or its model.pt"
        ),
        DeclareLaunchArgument(
            "params_file", default_value=shared(*params_file.split("/")), description="a ROS 2 parameter file"
        ),
        DeclareLaunchArgument(
            "use_sim_time", default_value="false", description="read time from /clock (sim_node publishes it)"
        ),
    ]
    if env is not None:
        args.append(
            DeclareLaunchArgument("env", default_value=env, description="the simulated robot: pointmass | kitchen")
        )
    return args


def node(executable: str, namespace=None, **parameters) -> Node:
    """``executable`` of this package in ``namespace`` (default: the launch's), with the
    parameter file, then use_sim_time and ``parameters`` (values or launch substitutions)."""
    return Node(
        package=PACKAGE,
        executable=executable,
        namespace=LaunchConfiguration("namespace") if namespace is None else namespace,
        parameters=[
            LaunchConfiguration("params_file"),
            {"use_sim_time": ParameterValue(LaunchConfiguration("use_sim_time"), value_type=bool), **parameters},
        ],
        output="screen",
    )


def skill_graph(checkpoint: str, params_file: str, env: str) -> LaunchDescription:
    """sim_node, policy_node and skill_reward_node on ``checkpoint`` (a shipped run by default),
    acting on the skill published on ``skill``."""
    run = LaunchConfiguration("checkpoint")
    return LaunchDescription(
        [
            *arguments(checkpoint, params_file, env=env),
            node("sim_node", env=LaunchConfiguration("env")),
            node("policy_node", checkpoint=run),
            node("skill_reward_node", checkpoint=run),
        ]
    )
