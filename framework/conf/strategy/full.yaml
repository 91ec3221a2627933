# C_i = all dimensions, i included: every critic sees the whole joint action (DAC-DDPG).
name: full
