# @package _global_
# DAC-DDPG-BC (the paper's section 4.4): DAC-DDPG with lambda * CE(pi(.|s), a_D) added to the actor
# loss; lambda 0.07 (the paper's Table 5, bc.weight=null). DAC-DDPG's own settings (Table 4), with
# the critics' term normalised by its batch magnitude (actor.gumbel_q_scale=mean_abs, TD3+BC's rule:
# the paper does not say how its lambda meets the critics' scale; raw, lambda 0.07 is nothing beside
# a sum of N critics' values and the actor collapses onto unsupported actions: framework/datasets/README.md).
defaults:
  - dac_ddpg
  - _self_

algo: dac_ddpg_bc
extra_losses: [bc]
actor:
  gumbel_q_scale: mean_abs
