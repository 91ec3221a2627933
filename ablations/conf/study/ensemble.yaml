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
  # minutes per run on one core: narrow networks, 10k steps, 3 seeds
  smoke:
    seeds: 3
    overrides: [critic.hidden=64, actor.hidden=64, batch_size=64, total_steps=10000, warmup_steps=1000,
                updates_per_step=0.5, eval_every=2000, eval_episodes=2]
  # coord_pairs (or another suite task) at the coordination study's smoke keys, K from the space
  suite:
    env: coord_pairs
    seeds: 3
    overrides: [critic.hidden=64, actor.hidden=64, critic.lr=1.0e-3, actor.lr=1.0e-3, batch_size=128,
                total_steps=10000, warmup_steps=1000, eval_every=1000, eval_episodes=5]
  # both tasks in an afternoon on 2 CPU cores: 50k steps at one update per eight (6250 updates a
  # run); at the 200k table's 10-17 min per 25k updates with K=4 (RESULTS.md), about 3-4 min a run
  # at K=4 and twice that at K=10: some 3.5 hours for the 48 runs at one lane. The dry run's
  # estimate (python -m ablations study=ensemble scale=50k dry_run=true bench=...) counts updates only.
  50k:
    seeds: 3
    overrides: [total_steps=50000, updates_per_step=0.125, warmup_steps=5000, eval_every=5000, eval_episodes=3]
  paper:
    overrides: [total_steps=1000000]
