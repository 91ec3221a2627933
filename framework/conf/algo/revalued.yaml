# @package _global_
# REValueD (Ireland & Montana 2024): DecQN_N plus the regulariser on utility drift.
defaults:
  - override /strategy: empty

algo: revalued
actor:
  rule: none
critic:
  loss_mode: joint
  ensemble: 10
extra_losses: [revalued]
