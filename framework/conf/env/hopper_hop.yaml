# dm_control hopper-hop: 15-d state, 4 actuators
suite: dmc
domain: hopper
task: hop
bins: 3
action_repeat: 1
