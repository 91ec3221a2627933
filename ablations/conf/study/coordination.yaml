# Conditioning on a task where the right C_i is known (framework/envs/COORDINATION.md): adaptive
# selection by each influence measure (the interaction measure also once its ranking settles), the
# true sets (coupling), every other dimension (others), the index and random controls and no context
# (empty), at k = the task's degree (pairs 1; give `env=coord_chain k=2` or `env=coord_blocks k=3`
# for the others). Every adaptive run logs its selection with the sets' precision and recall
# against G (conditioning.jsonl); paper_figures/coordination.py draws the returns beside the
# influence matrix and G.
description: adaptive C_i (sensitivity, interaction, weights) vs coupling (C_i = G_i), others, knn, random and empty on a coordination task
env: coord_pairs
base: [algo=dac_ac, critic.backbone=torso_heads]
sampler: grid
space:
  - {strategy: [adaptive], strategy.measure: [sensitivity, interaction, weights], k: [1]}
  - {strategy: [adaptive], strategy.measure: [interaction], strategy.select_when: [settled], k: [1]}
  - {strategy: [knn, random], k: [1]}
  - {strategy: [coupling, others, empty]}
clip_k: true
seeds: 3
objective: final
plot: {x: strategy.measure, hue: strategy}
scales:
  # minutes per run on one core
  smoke:
    seeds: 3
    overrides: [critic.ensemble=2, critic.hidden=64, actor.hidden=64, critic.lr=1.0e-3, actor.lr=1.0e-3,
                batch_size=128, total_steps=10000, warmup_steps=1000, eval_every=1000, eval_episodes=5]
  paper:
    overrides: [total_steps=100000, eval_every=5000]
