"""Phase 2 over the live graph: sim_node in lockstep, policy_node exploring, skill_reward_node and
trainer_node in online mode, which picks each episode's skill, learns from what the robot did and
sends the policy the actor's weights over DDS (``actor_weights``). Several robots: fleet.launch.py.

    ros2 launch vgsd_ros online_training.launch.py checkpoint:=RUN [namespace:=robot_1]
        [params_file:=FILE] [use_sim_time:=true] [env:=pointmass]

The run is trained in place (its model.pt is replaced as training goes on): copy a shipped one first.
"""

from launch import LaunchDescription
from launch.substitutions import LaunchConfiguration

from vgsd_ros.launch_graph import arguments, node


def generate_launch_description() -> LaunchDescription:
    checkpoint = LaunchConfiguration("checkpoint")
    return LaunchDescription(
        [
            *arguments("checkpoints/pointmass_cardinal", "config/pointmass.yaml", env="pointmass"),
            # lockstep: each state waits for its command, so no step is lost to a slow update
            node("sim_node", env=LaunchConfiguration("env"), lockstep=True, auto_reset=False),
            node("policy_node", checkpoint=checkpoint, explore=True),
            node("skill_reward_node", checkpoint=checkpoint),
            node("trainer_node", mode="online", checkpoint=checkpoint),
        ]
    )
