# @package _global_
# DAC-AC (MAAC-like): each dimension's critic conditions on all the other dimensions' actions;
# the factorised actor imitates each dimension's greedy best response.
defaults:
  - override /strategy: others

algo: dac_ac
actor:
  rule: imitation
critic:
  loss_mode: per_dimension
  ensemble: 10
extra_losses: []
