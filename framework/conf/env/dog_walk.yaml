# dm_control dog-walk: 223-d state, 38 actuators
suite: dmc
domain: dog
task: walk
bins: 3
action_repeat: 1
