# TPE over DAC-AC's conditioning and training keys, with median pruning on the area under the
# learning curve (a trial that learns slowly stops early; its partial runs are kept).
description: TPE over strategy, k, actor_freq, learning rates, ensemble size and bins (median pruning)
env: cheetah_run
base: [algo=dac_ac]
sampler: tpe
space:
  strategy: [knn, kinematic, random, others, attention]
  k: {low: 1, high: 30}
  actor_freq: [1, 2, 4, 8]
  critic.lr: {low: 3.0e-5, high: 1.0e-3, log: true}
  actor.lr: {low: 3.0e-5, high: 1.0e-3, log: true}
  critic.ensemble: {low: 2, high: 10}
  env.bins: [3, 5, 7]
clip_k: true
seeds: 2
trials: 64
objective: auc
pruner: median
pruner_startup: 4
plot: {x: strategy, hue: env.bins}
scales:
  smoke:
    seeds: 1
    trials: 8
    overrides: [critic.backbone=torso_heads, critic.hidden=64, actor.hidden=64, batch_size=64, total_steps=6000,
                warmup_steps=1000, updates_per_step=0.5, eval_every=1000, eval_episodes=1]
  paper:
    overrides: [total_steps=500000]
