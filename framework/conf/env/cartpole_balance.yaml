# dm_control cartpole-balance: 5-d state, 1 actuator
suite: dmc
domain: cartpole
task: balance
bins: 3
action_repeat: 1
