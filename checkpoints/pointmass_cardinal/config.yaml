trainer_node:
  ros__parameters:
    env: pointmass
    observation_topic: joint_states
    joint_names:
    - root_x
    - root_y
    seed: 0
    num_skills: 8
    hidden: 256
    repr_dim: 64
    horizon: 20
    pretrain_steps: 3000
    pretrain_batch: 256
    skill_lr: 0.0003
    value_lr: 0.0003
    value_temperature: 0.1
    train_steps: 30000
    actor_lr: 0.0003
    critic_lr: 0.0003
    batch_size: 256
    gamma: 0.98
    nstep: 3
    critic_tau: 0.01
    update_every: 2
    stddev: 0.2
    stddev_clip: 0.3
    seed_frames: 4000
    replay_size: 1000000
    value_weight: 1.0
    match_weight: 1.0
    match_sign: -1.0
    reward_horizon: 10
    value_adaptation: true
    adaptation_weight: 0.1
    adapt_every: 10
    eval_episodes_per_skill: 3
