# dm_control dog-trot: 223-d state, 38 actuators
suite: dmc
domain: dog
task: trot
bins: 3
action_repeat: 1
