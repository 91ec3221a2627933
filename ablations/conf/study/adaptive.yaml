# C_i chosen from data (strategy=adaptive, by each influence measure) against the fixed rules at the
# same k (knn by index, kinematic tree, random) and the wide set adaptive starts from (others), in
# DAC-AC with the torso_heads critic. k is clipped to N-1 and duplicates dropped, so one file serves
# every task (cheetah-run N=6: k in 1, 2, 4, 5; quadruped-walk N=12: 1, 2, 4, 8); `k=2,4,8` on the
# command line gives another grid. The selection happens at the strategy's default step (a tenth of
# the run, after warm-up); every adaptive run logs it in conditioning.jsonl, which
# paper_figures/adaptive_sets.py draws beside the kinematic tree.
description: adaptive C_i (sensitivity, interaction, weights) vs knn, kinematic and random at the same k, and others
env: cheetah_run
base: [algo=dac_ac, critic.backbone=torso_heads]
sampler: grid
space:
  - {strategy: [adaptive, adaptive_weights, knn, kinematic, random], k: [1, 2, 4, 8]}
  - {strategy: [adaptive], strategy.measure: [interaction], k: [1, 2, 4, 8]}
  - {strategy: [others]}
clip_k: true
seeds: 3
objective: final
plot: {x: k, hue: strategy}
scales:
  # minutes per run on 2 CPU cores: a narrow critic, 10k steps
  smoke:
    env: cheetah_run
    seeds: 2
    overrides: [critic.ensemble=2, critic.hidden=64, actor.hidden=64, batch_size=64, total_steps=10000,
                warmup_steps=1000, updates_per_step=0.5, eval_every=2000, eval_episodes=2]
  # the learning table's 200k-step setting (paper_figures/RESULTS.md)
  200k:
    seeds: 3
    overrides: [critic.ensemble=4, total_steps=200000, updates_per_step=0.125, warmup_steps=5000,
                eval_every=20000, eval_episodes=5]
  paper:
    overrides: [total_steps=1000000]
