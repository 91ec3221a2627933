# dm_control cartpole-swingup: 5-d state, 1 actuator
suite: dmc
domain: cartpole
task: swingup
bins: 3
action_repeat: 1
