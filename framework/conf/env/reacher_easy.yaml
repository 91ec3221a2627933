# dm_control reacher-easy: 6-d state, 2 actuators
suite: dmc
domain: reacher
task: easy
bins: 3
action_repeat: 1
