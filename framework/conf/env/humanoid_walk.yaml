# dm_control humanoid-walk: 67-d state, 21 actuators
suite: dmc
domain: humanoid
task: walk
bins: 3
action_repeat: 1
