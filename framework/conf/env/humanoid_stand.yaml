# dm_control humanoid-stand: 67-d state, 21 actuators
suite: dmc
domain: humanoid
task: stand
bins: 3
action_repeat: 1
