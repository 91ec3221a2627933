# dm_control acrobot-swingup: 6-d state, 1 actuator
suite: dmc
domain: acrobot
task: swingup
bins: 3
action_repeat: 1
