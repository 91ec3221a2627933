# @package _global_
# SAC (Haarnoja et al. 2018): continuous actions, twin critics (an ensemble of 2 on [s, a]), a
# tanh-squashed Gaussian actor, the entropy temperature tuned towards -|A| (sac.*), actor and
# critic lr 7e-5 (lowered for high-dimensional tasks), actor and soft target update every critic
# update, tau 0.005, no gradient clip, one-step returns. The critics keep the framework's LayerNorm
# default (critic.layer_norm=false is the original network).
defaults:
  - override /strategy: empty

algo: sac
agent: sac
action_space: continuous
n_step: 1
actor_freq: 1
actor:
  rule: none
  lr: 7.0e-5
critic:
  ensemble: 2
  lr: 7.0e-5
  tau: 5.0e-3
  grad_clip: null
extra_losses: []
