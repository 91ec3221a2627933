# dm_control cheetah-run: 17-d state, 6 actuators
suite: dmc
domain: cheetah
task: run
bins: 3
action_repeat: 1
