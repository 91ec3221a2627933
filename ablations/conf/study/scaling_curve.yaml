# The |C_i| curve over its whole range (Figure 4 samples k at 0, 1, 2, 4, 8, 15, 30): DAC-AC with
# |C_i| = k from 0 (C_i empty, a decoupled critic) to N-1 (every other dimension), the k nearest by
# index (knn) and k drawn at random at every k, and on the coordination suite the adaptive strategy
# (interaction measure, selected once its ranking settles with a margin, at the latest at half the
# run). Return and critic values (q_mean, and eval_q_bias against the discounted return) in every
# run's metrics.csv, against k. k is clipped to N-1 and duplicates dropped: on the suite (N=8) every
# k from 0 to 7.
description: DAC-AC return and critic values against |C_i| = k from 0 to N-1 (knn, random; adaptive on the coordination suite)
env: coord_pairs
base: [algo=dac_ac, critic.backbone=torso_heads]
sampler: grid
space:
  - {strategy: [knn], k: [0, 1, 2, 3, 4, 5, 6, 7]}
  - {strategy: [random], k: [1, 2, 3, 4, 5, 6, 7]}
  - {strategy: [adaptive], strategy.measure: [interaction], strategy.select_when: [settled], strategy.settle_margin: [0.05],
     k: [1, 2, 3, 4, 5, 6, 7]}
clip_k: true
seeds: 3
objective: final
plot: {x: k, hue: strategy}
scales:
  # minutes per run on one core: the coordination study's smoke scale (pairs and blocks: 22 points, 66 runs)
  smoke:
    seeds: 3
    overrides: [critic.ensemble=2, critic.hidden=64, actor.hidden=64, critic.lr=1.0e-3, actor.lr=1.0e-3,
                batch_size=128, total_steps=10000, warmup_steps=1000, eval_every=1000, eval_episodes=5]
  # quadruped_walk (N=12) at k in 0, 1, 2, 4, 8, 11, knn and random: 50k steps at one update per 8
  # (6250 updates a run, K=4), 33 runs; a few minutes a run on one core here
  quadruped:
    env: quadruped_walk
    seeds: 3
    space:
      - {strategy: [knn], k: [0, 1, 2, 4, 8, 11]}
      - {strategy: [random], k: [1, 2, 4, 8, 11]}
    overrides: [critic.ensemble=4, total_steps=50000, updates_per_step=0.125, warmup_steps=5000, eval_every=5000,
                eval_episodes=3]
  paper:
    overrides: [total_steps=100000, eval_every=5000]
