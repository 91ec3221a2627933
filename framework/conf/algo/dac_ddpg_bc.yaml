# @package _global_
# DAC-DDPG-BC (the paper's section 4.4): DAC-DDPG with lambda * CE(pi(.|s), a_D) added to the actor
# loss; lambda 0.07 (the paper's Table 5, bc.weight=null). DAC-DDPG's own settings (Table 4).
defaults:
  - dac_ddpg
  - _self_

algo: dac_ddpg_bc
extra_losses: [bc]
