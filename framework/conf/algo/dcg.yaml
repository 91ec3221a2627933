# @package _global_
# DCG-style coordination graph (after Boehmer, Kurin & Whiteson 2020): DecQN_N's joint loss over critics that
# condition on their neighbours in the graph the strategy draws (C_i: default knn with k=1; any strategy,
# e.g. `strategy=kinematic`, `coupling`, `full`), acting epsilon-greedily on the joint greedy action
# a* = argmax_a mean_i Q_i(s, a_{C_i})[a_i] (framework/rules/joint_greedy.py). Its targets take a* from the
# target critic, as DecQN_N's max does, so that with `strategy=empty` it is algo=decqn, number for number;
# DCG's double-Q target (a* from the online critic) is actor.target_greedy=online.
# critic.backbone=torso_heads is the cheap exact critic for such masks.
defaults:
  - override /strategy: knn

algo: dcg
k: 1
actor:
  rule: none
  greedy: auto
critic:
  loss_mode: joint
  ensemble: 10
extra_losses: []
