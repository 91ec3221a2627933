# dm_control pendulum-swingup: 3-d state, 1 actuator
suite: dmc
domain: pendulum
task: swingup
bins: 3
action_repeat: 1
