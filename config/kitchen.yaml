# ROS 2 parameter file for the Franka Kitchen simulator:
#   sim_node --ros-args --params-file config/kitchen.yaml
/**/sim_node:
  ros__parameters:
    env: kitchen
    lockstep: false
    rate_hz: 12.5        # the kitchen's control rate (40 × 2 ms physics steps)
    image_width: 84
    image_height: 84
    publish_images: true
    camera: default      # a free view of the whole workspace; or left_cap / right_cap
    fast_render: true    # shadows, reflections and multisampling off
    lean_geometry: true  # the arm's visual meshes decimated, coarser cylinders: a 4x cheaper frame, same physics

# `vgsd pretrain --config config/kitchen.yaml --prior bags/kitchen_prior --out RUN`: skills and
# the value model from the prior video, on the frozen encoder's features (docs/kitchen.md)
/**/trainer_node:
  ros__parameters:
    env: kitchen
    observation_topic: camera/image_raw
    encoder: efficientnet-lite0
    # frames at 42 x 42: compression artefacts of an 84 x 84 JPEG moved the features further
    # than the spread of the whole prior; at 42 a third of it (docs/kitchen.md)
    encoder_size: 42
    feature_dim: 64      # the prior's top principal components of the encoder's 1280 features
    obs_scaling: shared  # one scale for all components: standardising each one weighs the small ones as much as the big
    num_skills: 8
    # skill merges, re-derived on these features: halves of one task 0.6-1.0 neighbour
    # spacings apart, two tasks at least 3.75 (docs/kitchen.md)
    skill_gap: 2.0
    # the skill model also sees the prior through 8 random other cameras (shifts up to 4 px, colour
    # gains within 10 %, exposure within 20 %; the value model the recording alone): with `vgsd
    # skills --centre-video`, unseen video through 11 other cameras kept 6 of 6 tasks on their own
    # skills on 3 seeds (1-2 of 6 without, for a camera moved by one pixel); phase 2 then achieved
    # 5, 3, 3 tasks on 3 seeds against 5, 3, 4 without (docs/kitchen_camera.md)
    augment_views: 8
    # phase 2 (`vgsd train --run RUN`): the arm acquires the skills from its own camera (through
    # the same encoder) and its 9 joint positions, on the intrinsic reward of the rendered frames;
    # the DDPG actor learns by its own critic and the prior's episodes as demonstrations
    # A Markov critic and actor on the current observation, the reward read forward
    # (phi(x_t)·psi(x_t+k)): with the causal reward and 10 states of history (730 inputs) the
    # actor's commands sat at the bound (39-80 %); with these, 10-40 %, trained 30 % faster (docs/kitchen.md)
    history: false
    reward_timing: forward
    # the prior's episodes as demonstrations: their frames beside the joint readings the bag
    # recorded, their commands from the arm's controller (joint speeds; the fingers' last move);
    # half of each DDPG batch, and TD3+BC's imitation term in the actor's step (demo_bc below)
    # The actor reads the joints alone (the critic the camera too), and imitates the demonstrations
    # with DART's corrective labels: their arm joints moved by 0.08 rad of noise, each command
    # corrected back by half. Tasks by their own skill on 3 seeds: 2, 2, 2 without; 5, 3, 4
    # with them (docs/kitchen.md)
    actor_inputs: joints
    # a bag that is only video: the demonstrations' joints read off its frames by a reader (a CNN) the
    # robot trains on its own camera and joints before phase 2, then corrects by render and compare;
    # the fingers, which it reads no better than their mean, are left to the critic
    # (joint_reader_min_explained): 1, 3, 1 tasks on 3 seeds (the CNN alone 1, 1, 0; docs/kitchen_video_only.md)
    demo_joints: auto
    demo_joint_noise: 0.08
    # TD3+BC's alpha: the critic's term at a quarter of the default's 0.02 beside the imitation;
    # tasks by their own skill on seeds 0, 1, 2: 4, 5, 4 against 5, 4, 3 at 0.02 (docs/kitchen.md)
    demo_bc: 0.005
    train_steps: 20000   # `vgsd train --run RUN` (twice and more to continue; the noise stays at stddev_final)
