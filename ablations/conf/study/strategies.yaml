# Every registered conditioning strategy head to head in DAC-AC, the k-sized ones at one k
# (k=4 of humanoid's N-1=20 other dimensions; tests check this list against framework/conf/strategy).
description: DAC-AC with every registered strategy (empty, others, full, knn, kinematic, random, attention, adaptive by both measures) at k=4
env: humanoid_stand
base: [algo=dac_ac, k=4]
sampler: grid
space:
  strategy: [empty, others, full, knn, kinematic, random, attention, adaptive, adaptive_weights]
seeds: 3
objective: final
scales:
  smoke:
    env: cheetah_run
    seeds: 2
    overrides: [k=2, critic.backbone=torso_heads, critic.ensemble=2, critic.hidden=64, actor.hidden=64,
                batch_size=64, total_steps=10000, warmup_steps=1000, updates_per_step=0.5, eval_every=2000,
                eval_episodes=2]
  paper:
    overrides: [total_steps=1000000]
