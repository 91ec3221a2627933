# dm_control quadruped-run: 78-d state, 12 actuators
suite: dmc
domain: quadruped
task: run
bins: 3
action_repeat: 1
