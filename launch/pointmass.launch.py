"""The PointMass graph: sim_node, policy_node and skill_reward_node, acting on the skill published
on ``skill``.

    ros2 launch vgsd_ros pointmass.launch.py [namespace:=robot_1] [checkpoint:=RUN] [params_file:=FILE]
        [use_sim_time:=true] [env:=pointmass]
    ros2 topic pub --once /skill std_msgs/msg/Int32 "{data: 3}"
"""

from launch import LaunchDescription
from launch.substitutions import LaunchConfiguration

from vgsd_ros.launch_graph import arguments, node


def generate_launch_description() -> LaunchDescription:
    checkpoint = LaunchConfiguration("checkpoint")
    return LaunchDescription(
        [
            *arguments("checkpoints/pointmass_cardinal", "config/pointmass.yaml", env="pointmass"),
            node("sim_node", env=LaunchConfiguration("env")),
            node("policy_node", checkpoint=checkpoint),
            node("skill_reward_node", checkpoint=checkpoint),
        ]
    )
