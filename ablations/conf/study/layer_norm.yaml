# The paper's Figure 3: the four algorithms with and without LayerNorm in the critic; returns and
# (q_values.png, symlog axis) the critics' values. DecQN_N and REValueD need LN, DAC-AC/DAC-DDPG do not.
description: decqn, revalued, dac_ac, dac_ddpg x critic.layer_norm on/off (returns and critic values)
env: dog_walk
base: []
sampler: grid
space:
  algo: [decqn, revalued, dac_ac, dac_ddpg]
  critic.layer_norm: [true, false]
seeds: 5
objective: final
plot: {x: critic.layer_norm, hue: algo}
scales:
  smoke:
    env: cheetah_run
    seeds: 2
    overrides: [critic.ensemble=2, critic.hidden=64, actor.hidden=64, batch_size=64, total_steps=10000,
                warmup_steps=1000, updates_per_step=0.5, eval_every=2000, eval_episodes=2]
  paper:
    overrides: [total_steps=1000000]
