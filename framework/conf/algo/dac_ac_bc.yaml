# @package _global_
# DAC-AC-BC (the paper's section 4.4): DAC-AC with lambda * CE(pi(.|s), a_D) added to the actor
# loss; lambda from the paper's Table 5 (bc.weight=null). DAC-AC's own settings (the paper's Table 4).
defaults:
  - dac_ac
  - _self_

algo: dac_ac_bc
extra_losses: [bc]
