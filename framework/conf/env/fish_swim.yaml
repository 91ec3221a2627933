# dm_control fish-swim: 24-d state, 5 actuators
suite: dmc
domain: fish
task: swim
bins: 3
action_repeat: 1
