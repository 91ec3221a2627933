# dm_control quadruped-walk: 78-d state, 12 actuators
suite: dmc
domain: quadruped
task: walk
bins: 3
action_repeat: 1
