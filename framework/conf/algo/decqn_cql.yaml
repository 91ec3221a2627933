# @package _global_
# DecQN-CQL (Beeson et al. 2024): DecQN with the per-dimension CQL penalty (cql.alpha 0.25 on DMC),
# in Beeson's offline setup: 2 critics of 2x512 without LayerNorm, Adam 3e-4, Polyak 0.005,
# 1-step TD, no gradient clip.
defaults:
  - decqn
  - _self_

algo: decqn_cql
n_step: 1
critic:
  ensemble: 2
  hidden: 512
  layers: 2
  layer_norm: false
  lr: 3.0e-4
  tau: 5.0e-3
  grad_clip: null
extra_losses: [cql]
