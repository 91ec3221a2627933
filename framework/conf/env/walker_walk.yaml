# dm_control walker-walk: 24-d state, 6 actuators
suite: dmc
domain: walker
task: walk
bins: 3
action_repeat: 1
