"""The PointMass graph: sim_node, policy_node and skill_reward_node, acting on the skill published
on ``skill``.

    ros2 launch vgsd_ros pointmass.launch.py [namespace:=robot_1] [checkpoint:=RUN] [params_file:=FILE]
        [use_sim_time:=true] [env:=pointmass]
    ros2 topic pub --once /skill std_msgs/msg/Int32 "{data: 3}"
"""

from launch import LaunchDescription

from vgsd_ros.launch_graph import skill_graph


def generate_launch_description() -> LaunchDescription:
    return skill_graph("checkpoints/pointmass_cardinal", "config/pointmass.yaml", env="pointmass")
