# C_i = the k dimensions nearest to i in the MuJoCo kinematic tree (root key k; clamped to N-1; MuJoCo envs only).
name: kinematic
