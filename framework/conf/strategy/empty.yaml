# C_i = {}: no dimension conditions on any other's action (value decomposition).
name: empty
