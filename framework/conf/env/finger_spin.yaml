# dm_control finger-spin: 9-d state, 2 actuators
suite: dmc
domain: finger
task: spin
bins: 3
action_repeat: 1
