# @package _global_
# DecQN_N (Seyde et al. 2023, with a K-member ensemble): value decomposition, no coordination.
defaults:
  - override /strategy: empty

algo: decqn
actor:
  rule: none
critic:
  loss_mode: joint
  ensemble: 10
extra_losses: []
