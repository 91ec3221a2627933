# @package _global_
# TD3 (Fujimoto et al. 2018): continuous actions, twin critics (an ensemble of 2 on [s, a]),
# target policy smoothing (td3.policy_noise, td3.noise_clip), the actor and the targets updated
# every actor_freq critic updates, Gaussian exploration (td3.explore_noise), lr 3e-4 for both.
# tau is TD3's 0.005 (the framework default 1e-3 is the discrete algorithms'); no gradient clip,
# one-step returns. The critics keep the framework's LayerNorm default (critic.layer_norm=false
# is the original network).
defaults:
  - override /strategy: empty

algo: td3
agent: td3
action_space: continuous
n_step: 1
actor_freq: 2
actor:
  rule: none
  lr: 3.0e-4
critic:
  ensemble: 2
  lr: 3.0e-4
  tau: 5.0e-3
  grad_clip: null
extra_losses: []
