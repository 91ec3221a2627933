# @package _global_
# DAC-DDPG (MADDPG-like): each dimension's critic conditions on every action, its own included;
# the actor maximises the critics through a Gumbel-softmax sample.
defaults:
  - override /strategy: full

algo: dac_ddpg
actor:
  rule: gumbel
critic:
  loss_mode: per_dimension
  ensemble: 10
extra_losses: []
