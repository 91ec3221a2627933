# C_i = the k dimensions nearest to i by index |i - j| (root key k, e.g. `strategy=knn k=15`; clamped to N-1).
name: knn
