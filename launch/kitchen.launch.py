"""The Franka Kitchen graph: sim_node (camera and joints), policy_node and skill_reward_node on the
shipped kitchen skills, which read the camera through the run's frame encoder.

    ros2 launch vgsd_ros kitchen.launch.py [namespace:=robot_1] [checkpoint:=RUN] [params_file:=FILE]
        [use_sim_time:=true] [env:=kitchen]
"""

from launch import LaunchDescription

from vgsd_ros.launch_graph import skill_graph


def generate_launch_description() -> LaunchDescription:
    return skill_graph("checkpoints/kitchen", "config/kitchen.yaml", env="kitchen")
