# `vgsd finetune-bench`: phase 3 on PointMass tasks that no prior mode solves
# (vgsd_ros/evaluation/finetune_bench.py; docs/results.md, "Finetuning"). Every field of
# finetune_bench.BenchBudget may be set here, and each one again with `--set KEY=VALUE`.
finetune_bench:
  steps: 15000          # finetuning env steps per task
  eval_every: 500
  eval_episodes: 10
  # Phase 3's settings for every method with skills (VGSDConfig's phase-3 group):
  # exploration from learned skills: PointMass snaps commands to levels 0.5 apart, and phase 2's
  # final 0.1 almost never changes one, so a target off the skill's path is never found
  finetune_stddev: 0.3
  # keep the learned actor only (a fresh critic, scratch's schedule): with the phase-2 critic
  # VGSD solved none of the tasks
  finetune_keep: actor
  # its seed phase: every other episode first tries one code mixing the two best-ranked skills
  # (finetune.CodeSearch: the finetuned skill acts as the best so far), then, every code tried,
  # is carried along the best one's path for a while and goes on by held random commands (the
  # rest all held random commands, as scratch's). The cardinal skills hold to their paths through
  # the noise, so episodes by skills alone find none of these tasks; their mixes go between and
  # past them, and from along the chosen path the random commands find `around`
  # (probes/finetune_exploration.py)
  finetune_seed: search
  # the actor's learning rate, a third of phase 2's: with a fresh critic the actor followed its
  # early errors and lost skills that solved a task (GCRL's goal on most tasks)
  finetune_actor_lr: 1.0e-4
  # steps after the seed phase in which the fresh critic learns alone: an actor that already
  # solves the task (a code the search found) followed the untrained critic to 0.0 at once
  finetune_critic_warmup: 1000

# `vgsd finetune-bench --env kitchen`: phase 3 on each kitchen task from the shipped kitchen skills
# against scratch (vgsd_ros/evaluation/kitchen_finetune.py; docs/kitchen.md). A kitchen env step
# renders and encodes a frame: the budget is what three seeds of six tasks cost in about an hour
# on a 2-core machine.
kitchen_finetune_bench:
  steps: 5000           # finetuning env steps per task (83 episodes of 60 steps)
  eval_every: 1000
  eval_episodes: 5      # R3M's 5 rollouts; 0.8 success is 4 of 5
  # scratch's held random commands before its first update: of 5000 steps, 3000 are then learnt
  # from (the default 4000 would leave it 1000)
  seed_frames: 2000
  # the skills keep their actor and critic (the default), the critic learning the task reward
  # alone for this many steps first: an actor ascending a critic that has not learnt it yet
  # loses a skill that does the task
  finetune_critic_warmup: 1000
