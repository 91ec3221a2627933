# dm_control ball-in-cup-catch: 8-d state, 2 actuators
suite: dmc
domain: ball_in_cup
task: catch
bins: 3
action_repeat: 1
