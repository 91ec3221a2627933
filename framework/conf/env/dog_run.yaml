# dm_control dog-run: 223-d state, 38 actuators
suite: dmc
domain: dog
task: run
bins: 3
action_repeat: 1
