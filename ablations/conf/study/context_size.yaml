# The paper's Figure 4: DAC-AC with |C_i| = k, the k dimensions nearest to i by index (knn), with
# the kinematic-tree and random controls at the same k. k is clipped to N-1 and duplicates dropped,
# so this one file serves every task. The controls start at k=1: at k=0 every strategy is C_i = {}.
# Critic values (q_mean) are in every run's metrics.csv: q_values.png is the figure's bottom row.
description: DAC-AC return and critic values vs |C_i| (knn, with kinematic and random controls)
env: quadruped_walk
base: [algo=dac_ac]
sampler: grid
space:
  - {strategy: [knn], k: [0, 1, 2, 4, 8, 15, 30]}
  - {strategy: [kinematic, random], k: [1, 2, 4, 8, 15, 30]}
clip_k: true
seeds: 3
objective: final
plot: {x: k, hue: strategy}
scales:
  # cheetah-run (N=6: k in 0, 1, 2, 4, 5; 13 points), 10k steps with the cheap torso_heads critic
  smoke:
    env: cheetah_run
    seeds: 2
    overrides: [critic.backbone=torso_heads, critic.ensemble=2, critic.hidden=64, actor.hidden=64, batch_size=64,
                total_steps=10000, warmup_steps=1000, updates_per_step=0.5, eval_every=2000, eval_episodes=2]
  paper:
    overrides: [total_steps=1000000]
