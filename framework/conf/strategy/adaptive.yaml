# C_i chosen from data: start from `start`'s sets, then keep the k dimensions of highest measured
# influence on dimension i's critic (root key k; strategies/adaptive.py).
name: adaptive
measure: sensitivity   # sensitivity (Q_i's largest change as a_j varies, on a replay batch) | interaction (the same,
                       # level shifts removed: how a_j changes which a_i is best) | weights (input weight norms)
start: others          # the wide sets training starts from and selection picks among: others | full
select_when: fixed     # fixed: at select_at | settled: once the top-k sets stop changing (checks below)
select_at: null        # fixed: the step of the selection; null: max(warmup_steps, total_steps / 10)
check_every: null      # settled: steps between checks of the ranking (from warm-up); null: total_steps / 50
settle_checks: 3       # settled: select at this many checks in a row with the same top-k sets
settle_margin: 0.05    # settled: each of those checks decided by this relative gap between the k-th and (k+1)-th
                       # influence, (I_k - I_k+1) / I_k, smallest over dimensions; 0: the same sets suffice
                       # (0.05 measured on the coordination suite: paper_figures/RESULTS.md)
select_by: null        # settled: the latest step of the selection; null: total_steps / 2
reselect_every: null   # select again every this many steps after the selection; null: once
