# C_i chosen from data: start from `start`'s sets, then keep the k dimensions of highest measured
# influence on dimension i's critic (root key k; strategies/adaptive.py).
name: adaptive
measure: sensitivity   # sensitivity (Q_i's largest change as a_j varies, on a replay batch) | weights (input weight norms)
start: others          # the wide sets training starts from and selection picks among: others | full
select_at: null        # the step of the selection; null: max(warmup_steps, total_steps / 10)
reselect_every: null   # select again every this many steps after select_at; null: once
