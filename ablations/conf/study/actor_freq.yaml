# The paper's Figure 6: DAC-AC with the actor updated once every 1, 2, 4 or 8 critic updates.
description: DAC-AC with actor_freq in 1, 2, 4, 8 (critic updates per actor update)
env: quadruped_walk
base: [algo=dac_ac]
sampler: grid
space:
  actor_freq: [1, 2, 4, 8]
seeds: 5
objective: final
scales:
  smoke:
    env: cheetah_run
    seeds: 2
    overrides: [critic.backbone=torso_heads, critic.ensemble=2, critic.hidden=64, actor.hidden=64, batch_size=64,
                total_steps=10000, warmup_steps=1000, updates_per_step=0.5, eval_every=2000, eval_episodes=2]
  paper:
    overrides: [total_steps=1000000]
