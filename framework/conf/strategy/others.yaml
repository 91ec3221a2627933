# C_i = all dimensions but i: every critic sees the other dimensions' actions (DAC-AC).
name: others
