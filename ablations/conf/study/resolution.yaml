# Growing action resolution (framework/resolution.py, after Seyde et al. 2024's Growing Q-Networks):
# DecQN_N and DAC-AC (torso_heads critic) at a fixed 3-bin grid, a fixed 9-bin grid, and grown
# 2 -> 3 -> 5 -> 9 bins (linear schedule: levels evenly over the run), grown 3 -> 5 -> 9 (linear: the
# 3-bin start keeps the zero action, which 2 bins lack) and grown 3 -> 5 -> 9 when returns plateau
# (resolution.schedule=adaptive), on a task where actions cost
# something (env.action_cost=0.1: reward minus 0.1 * mean squared action per step), so resolution
# matters. Every evaluation logs bins_active and the greedy episodes' mean |a| and mean
# |a_t - a_(t-1)|; paper_figures/fig_resolution.py draws returns and smoothness against steps, with the
# level changes marked. `env=walker_walk` runs the second task (the figure runs both). The study's own
# plots take two axes and so put fixed 9 and grown (both env.bins=9) in one group; the trials table and
# the figure keep the five arms apart.
description: decqn and dac_ac x fixed 3 bins, fixed 9 bins, grown 2->9 and 3->9 (linear), 3->9 (adaptive), action cost 0.1
env: cheetah_run
base: [env.action_cost=0.1]
sampler: grid
space:
  - {algo: [decqn], env.bins: [3, 9]}
  - {algo: [decqn], env.bins: [9], resolution.levels: ["[2,3,5,9]", "[3,5,9]"]}
  - {algo: [decqn], env.bins: [9], resolution.levels: ["[3,5,9]"], resolution.schedule: [adaptive]}
  - {algo: [dac_ac], critic.backbone: [torso_heads], env.bins: [3, 9]}
  - {algo: [dac_ac], critic.backbone: [torso_heads], env.bins: [9], resolution.levels: ["[2,3,5,9]", "[3,5,9]"]}
  - {algo: [dac_ac], critic.backbone: [torso_heads], env.bins: [9], resolution.levels: ["[3,5,9]"],
     resolution.schedule: [adaptive]}
seeds: 3
objective: final
plot: {x: env.bins, hue: algo}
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
  # half of it, both tasks in an afternoon on 2 CPU cores
  100k:
    seeds: 3
    overrides: [critic.ensemble=4, total_steps=100000, updates_per_step=0.125, warmup_steps=5000,
                eval_every=10000, eval_episodes=3]
  paper:
    overrides: [total_steps=1000000]
