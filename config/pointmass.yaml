# ROS 2 parameter file for the PointMass graph. `vgsd pretrain --config` reads trainer_node's
# section too; every value not set here takes its default from vgsd_ros/learning/config.py.
/**/sim_node:
  ros__parameters:
    env: pointmass
    lockstep: false
    rate_hz: 10.0
    image_width: 64
    image_height: 64
    publish_images: true

/**/policy_node:
  ros__parameters:
    checkpoint: checkpoints/pointmass_cardinal
    default_skill: 0

/**/skill_reward_node:
  ros__parameters:
    checkpoint: checkpoints/pointmass_cardinal

/**/trainer_node:
  ros__parameters:
    # what the prior is; every hyperparameter (num_skills, horizon, train_steps, ...) can be set
    # here too, and is otherwise the default in vgsd_ros/learning/config.py
    env: pointmass
    observation_topic: joint_states
    joint_names: [root_x, root_y]
    # the DDPG actor's and critic's width, every method's (the skill and value models keep
    # hidden, 256): a 2-D state needs no more, and it halves a DDPG update (docs/results.md, time)
    policy_hidden: 128
    # TD3+BC's alpha beside the prior's episodes as demonstrations, rehearsed by the robot first
    # (demo_actions: rehearsal): the critic's term weighs as much as the imitation's. The
    # default's 0.02 (the kitchen's) makes the actor follow the demonstrations' commands, and
    # on a prior whose moves PointMass's snapped commands cannot give (a reach along 210°) the
    # skill then runs along the nearest diagonal; with 1.0 its critic corrects it (docs/results.md)
    demo_bc: 1.0
