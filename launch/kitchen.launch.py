"""The Franka Kitchen graph: sim_node (camera and joints), policy_node and skill_reward_node on the
shipped kitchen skills, which read the camera through the run's frame encoder.

    ros2 launch vgsd_ros kitchen.launch.py [namespace:=robot_1] [checkpoint:=RUN] [params_file:=FILE]
        [use_sim_time:=true] [env:=kitchen]
"""

from launch import LaunchDescription
from launch.substitutions import LaunchConfiguration

from vgsd_ros.launch_graph import arguments, node


def generate_launch_description() -> LaunchDescription:
    checkpoint = LaunchConfiguration("checkpoint")
    return LaunchDescription(
        [
            *arguments("checkpoints/kitchen", "config/kitchen.yaml", env="kitchen"),
            node("sim_node", env=LaunchConfiguration("env")),
            node("policy_node", checkpoint=checkpoint),
            node("skill_reward_node", checkpoint=checkpoint),
        ]
    )
