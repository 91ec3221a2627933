# Coordination graphs on a task where the right C_i is known (framework/envs/COORDINATION.md): algo=dcg
# (DecQN_N's joint loss over critics conditioned on their graph neighbours, acting on the joint greedy
# action) with the true sets (coupling), index neighbours at the task's degree (knn; pairs 1, give
# `env=coord_chain k=2` or `env=coord_blocks k=3` for the others) and every dimension (full), beside
# DecQN_N (no graph: the joint loss alone) and DAC-AC with the true sets (coordination, per-dimension loss).
description: dcg (coupling, knn, full) vs decqn and dac_ac (coupling) on a coordination task
env: coord_pairs
sampler: grid
space:
  - {algo: [dcg], strategy: [coupling, knn, full], critic.backbone: [torso_heads]}
  - {algo: [decqn]}
  - {algo: [dac_ac], strategy: [coupling], critic.backbone: [torso_heads]}
clip_k: true
seeds: 3
objective: final
plot: {x: strategy, hue: algo}
scales:
  # minutes per run on one core: the coordination study's smoke scale
  smoke:
    seeds: 3
    overrides: [critic.ensemble=2, critic.hidden=64, actor.hidden=64, critic.lr=1.0e-3, actor.lr=1.0e-3,
                batch_size=128, total_steps=10000, warmup_steps=1000, eval_every=1000, eval_episodes=5]
  paper:
    overrides: [total_steps=100000, eval_every=5000]
