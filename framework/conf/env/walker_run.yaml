# dm_control walker-run: 24-d state, 6 actuators
suite: dmc
domain: walker
task: run
bins: 3
action_repeat: 1
