# strategy=adaptive with the free influence measure: the norms of the critic's input weights that
# read a_j (strategies/adaptive.py). Its own name so studies and figures tell the two measures apart.
name: adaptive
measure: weights
start: others
select_at: null
reselect_every: null
