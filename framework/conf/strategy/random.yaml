# C_i = k dimensions other than i drawn uniformly per row, fixed by seed (root key k; a control for knn).
name: random
