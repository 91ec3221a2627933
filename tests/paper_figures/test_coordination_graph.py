"""The coordination-graph figure's table, from hand-made final returns."""
import pandas as pd

from paper_figures import coordination_graph as cg


def test_arms_are_named_by_algorithm_and_graph():
    rows = pd.DataFrame({"algorithm": ["DCG", "DecQN_N", "DAC-AC"], "strategy.name": ["knn", "empty", "coupling"]})
    assert rows.apply(cg.arm, axis=1).tolist() == ["DCG knn", "DecQN_N", "DAC-AC coupling"]


def test_the_table_gives_each_arms_return_and_share_of_the_optimums_advantage():
    runs = pd.DataFrame({"task": ["pairs"] * 5, "seed": [0, 1, 0, 1, 2],
                         "arm": ["DecQN_N", "DecQN_N", "DCG coupling", "DCG coupling", "DCG coupling"],
                         "final_return": [2.0, 4.0, 8.0, 10.0, 12.0], "run": list("abcde")})
    table = cg.summary_table(runs, ["pairs"], {"pairs": {"optimum": 12.0, "random": 0.0}})
    assert table["arm"].tolist() == ["DCG coupling", "DecQN_N", "optimum; uniform random"]
    # DCG: mean 10, sample std 2, so the 95% t-interval's half-width 4.303 * 2 / sqrt(3) = 5.0, share
    # 10 / 12 = 83%; DecQN_N: mean 3 over two seeds, half-width 12.706 * 1.414 / sqrt(2) = 12.7, share 25%
    assert table["pairs"].tolist()[0] == "10.0 +- 5.0 (95% t, n=3: 8.0, 10.0, 12.0); 83%"
    assert table["pairs"].tolist()[1] == "3.0 +- 12.7 (95% t, n=2, under 3 seeds: 2.0, 4.0); 25%"
    assert table["pairs"].tolist()[2] == "12.0; 0.0"
