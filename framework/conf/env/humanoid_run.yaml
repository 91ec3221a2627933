# dm_control humanoid-run: 67-d state, 21 actuators
suite: dmc
domain: humanoid
task: run
bins: 3
action_repeat: 1
