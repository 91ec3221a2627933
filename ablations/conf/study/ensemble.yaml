# The ensemble size K (the paper's Table 4 uses K = 10 without discussing it): DecQN_N and DAC-AC
# (torso_heads critic) with K = 1, 2, 4 and 10 critic members, on a DMC task (cheetah-run) and, with
# `env=coord_pairs`, on a coordination task whose coupling graph is known. Every evaluation logs the
# return and the critic's bias against the discounted return that followed (eval_q_bias,
# eval_q_abs_error: framework/value_accuracy.py), so the study reads what K buys in return and in
# value accuracy, and for which method.
description: decqn and dac_ac (torso_heads) x critic.ensemble 1, 2, 4, 10 (returns and the critic's bias)
env: cheetah_run
base: []
sampler: grid
space:
  - {algo: [decqn], critic.ensemble: [1, 2, 4, 10]}
  - {algo: [dac_ac], critic.backbone: [torso_heads], critic.ensemble: [1, 2, 4, 10]}
seeds: 3
objective: final
plot: {x: critic.ensemble, hue: algo}
scales:
  # minutes per run on one core: narrow networks, 10k steps
  smoke:
    seeds: 3
    overrides: [critic.hidden=64, actor.hidden=64, batch_size=64, total_steps=10000, warmup_steps=1000,
                updates_per_step=0.5, eval_every=2000, eval_episodes=2]
  # what 2 CPU cores run in about a day for both tasks: 50k steps at one update per eight steps
  50k:
    seeds: 3
    overrides: [total_steps=50000, updates_per_step=0.125, warmup_steps=5000, eval_every=5000, eval_episodes=3]
  paper:
    overrides: [total_steps=1000000]
