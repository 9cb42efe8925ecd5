"""A fleet feeding one learner: N robots, each in its namespace /robot_1 … /robot_N running
sim_node (in lockstep), policy_node (exploring) and skill_reward_node, and one trainer_node in
online mode that picks a skill per episode per robot, learns from all of them and sends the
actor's weights to every robot's policy over DDS (``actor_weights``; no file is shared).

    ros2 launch vgsd_ros fleet.launch.py robots:=2 checkpoint:=RUN [params_file:=FILE] [env:=pointmass]

On one machine, ``vgsd fleet --robots N`` starts the same graph without ``ros2 launch``. Across
machines (one robot each, the trainer on another), see docs/cluster.md: discovery range SUBNET,
one domain id for the fleet. The run is trained in place: copy a shipped one first.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration

from vgsd_ros.launch_graph import arguments, node


def fleet(context) -> list:
    count = int(LaunchConfiguration("robots").perform(context))
    if count < 1:
        raise ValueError(f"robots: expected at least 1 robot, got {count}")
    names = [f"/robot_{i}" for i in range(1, count + 1)]  # as vgsd fleet names them
    checkpoint = LaunchConfiguration("checkpoint")
    nodes = []
    for name in names:
        nodes += [
            # lockstep: each state waits for its command, so no step is lost to a slow robot or learner
            node("sim_node", env=LaunchConfiguration("env"), namespace=name, lockstep=True, auto_reset=False),
            node("policy_node", namespace=name, checkpoint=checkpoint, explore=True),
            node("skill_reward_node", namespace=name, checkpoint=checkpoint),
        ]
    nodes.append(node("trainer_node", namespace="", mode="online", checkpoint=checkpoint, robots=names))
    return nodes


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription(
        [
            *arguments("checkpoints/pointmass_cardinal", "config/pointmass.yaml", env="pointmass"),
            DeclareLaunchArgument("robots", default_value="2", description="how many robots: /robot_1 … /robot_N"),
            OpaqueFunction(function=fleet),
        ]
    )
