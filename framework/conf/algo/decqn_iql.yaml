# @package _global_
# DecQN-IQL (Beeson et al. 2024): an expectile V(s) on the target critics' decomposed Q (iql.*),
# the critic target r + gamma (1 - d) V(s'), the BC policy (bc.weight 1, updated every step) and
# per-dimension extraction argmax_b [U_i(s, b) / lambda + log pi_BC,i(b|s)]. Beeson's offline setup
# as in decqn_cql, the policy 2x512 with Adam 3e-4.
defaults:
  - decqn
  - _self_

algo: decqn_iql
n_step: 1
actor_freq: 1
actor:
  rule: iql
  hidden: 512
  layers: 2
  lr: 3.0e-4
critic:
  ensemble: 2
  hidden: 512
  layers: 2
  layer_norm: false
  lr: 3.0e-4
  tau: 5.0e-3
  grad_clip: null
extra_losses: [iql, bc]
bc:
  weight: 1.0
