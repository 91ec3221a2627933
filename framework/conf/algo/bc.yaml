# @package _global_
# BC (Beeson et al. 2024): the factorised actor trained by cross-entropy to the dataset's actions,
# nothing else (agent=actor_only: no critic). Beeson's policy: 2x512 ReLU, Adam 3e-4. Offline only.
defaults:
  - override /strategy: empty

algo: bc
agent: actor_only
actor:
  rule: none
  hidden: 512
  layers: 2
  lr: 3.0e-4
extra_losses: [bc]
bc:
  weight: 1.0
