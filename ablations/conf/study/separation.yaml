# Critic or algorithm? The 2x2 that separates them: {value-based, actor-critic} x {decoupled critic
# (C_i empty), centralised critic (C_i = every other dimension)}, each method with its own loss:
#   value-based, decoupled    algo=decqn                       (DecQN_N: joint loss, greedy per dimension)
#   value-based, centralised  algo=dcg strategy=others actor.greedy=ascent
#                                                              (the joint loss, acting on the joint greedy a*
#                                                               by coordinate ascent: enumerating 729 joint actions
#                                                               at N=6 runs at 0.03x DecQN_N, framework/bench/README.md)
#   actor-critic, decoupled   algo=dac_ac strategy=empty       (DAC-AC's per-dimension loss and actor, no context)
#   actor-critic, centralised algo=dac_ac strategy=others      (DAC-AC)
# On the coordination suite give `strategy=coupling` to the centralised cells through the study
# (`space` below has `others`; paper_figures/RESULTS.md's 2x2 reads the coupling cells from the
# coordination and coordination_graph studies).
description: value-based vs actor-critic x decoupled vs centralised critic (decqn, dcg others, dac_ac empty, dac_ac others)
env: cheetah_run
sampler: grid
space:
  - {algo: [decqn]}
  - {algo: [dcg], strategy: [others], critic.backbone: [torso_heads], actor.greedy: [ascent]}
  - {algo: [dac_ac], strategy: [empty]}
  - {algo: [dac_ac], strategy: [others], critic.backbone: [torso_heads]}
seeds: 3
objective: final
plot: {x: strategy, hue: algo}
scales:
  # minutes per run on one core: the coordination study's smoke scale (give env=coord_pairs and so on)
  smoke:
    seeds: 3
    overrides: [critic.ensemble=2, critic.hidden=64, actor.hidden=64, critic.lr=1.0e-3, actor.lr=1.0e-3,
                batch_size=128, total_steps=10000, warmup_steps=1000, eval_every=1000, eval_episodes=5]
  # paper_figures/RESULTS.md's 200k table (one update per 8 env steps, 25k updates, K=4)
  200k:
    seeds: 3
    overrides: [critic.ensemble=4, total_steps=200000, updates_per_step=0.125, warmup_steps=5000, eval_every=20000,
                eval_episodes=5]
  # "At one update per env step" (100k updates, K=4)
  ratio1:
    seeds: 3
    overrides: [critic.ensemble=4, total_steps=100000, updates_per_step=1, warmup_steps=5000, eval_every=10000,
                eval_episodes=5]
  paper:
    overrides: [total_steps=1000000]
