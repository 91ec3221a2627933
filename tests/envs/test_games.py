"""The matrix games (framework/envs/games.py): each game's optimum, pure Nash equilibria and what a
value decomposition fits under uniform play, by enumeration against COORDINATION.md's table; the
env's reward for every joint action; the declared G; the summary; bad input."""
import itertools
import re
from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf
from scipy.optimize import minimize

import framework.envs as envs
from framework.envs import env_label, make_env
from framework.errors import ConfigError

CONF_DIR = Path(envs.__file__).resolve().parent.parent / "conf" / "env"
DOC = Path(envs.__file__).resolve().parent / "COORDINATION.md"
GAMES = ("game_climbing", "game_penalty", "game_xor")
CELLS = list(itertools.product(range(3), repeat=2))


def game_cfg(name, **kw):
    return OmegaConf.merge(OmegaConf.load(CONF_DIR / f"{name}.yaml"), kw)


def payoff_table(name) -> np.ndarray:
    """T[row, column] read off the env: the reward of each joint action at N = 2."""
    env = make_env(game_cfg(name), seed=0)
    table = np.zeros((3, 3))
    for r, c in CELLS:
        env.reset()
        table[r, c] = env.step(np.array([r, c]))[1]
    return table


def documented(name) -> dict:
    """COORDINATION.md's row for the game: optimum, pure Nash, uniform means, the decomposition's greedy, uniform play."""
    row = next(line for line in DOC.read_text().splitlines() if line.startswith(f"| {name} | ("))
    optimum, nash, means, greedy, huber, uniform = [cell.strip() for cell in row.strip("|").split("|")[1:]]

    def cells(text):
        return {(int(r), int(c)): float(v) for r, c, v in re.findall(r"\((\d), (\d)\): (-?[\d.]+)", text)}

    row_means, col_means = ([float(v) for v in part.split(",")] for part in means.split(";"))
    return {"optimum": cells(optimum), "nash": cells(nash), "row_means": row_means, "col_means": col_means,
            "greedy": cells(greedy), "huber": cells(huber), "uniform": float(uniform)}


def test_the_tables_are_the_published_ones():
    assert payoff_table("game_climbing").tolist() == [[11, -30, 0], [-30, 7, 6], [0, 0, 5]]
    assert payoff_table("game_penalty").tolist() == [[10, 0, -100], [0, 2, 0], [-100, 0, 10]]
    xor = payoff_table("game_xor")
    assert xor[0, 1] == xor[1, 0] == xor.max() and all(xor[i, i] < xor.max() for i in range(3))


@pytest.mark.parametrize("name", GAMES)
def test_optimum_nash_and_the_decomposition_are_as_documented(name):
    t, doc = payoff_table(name), documented(name)
    assert doc["optimum"] == {(r, c): t[r, c] for r, c in CELLS if t[r, c] == t.max()}
    # pure Nash: neither player gains by changing its own bin alone
    assert doc["nash"] == {(r, c): t[r, c] for r, c in CELLS if t[r, c] == t[:, c].max() and t[r, c] == t[r, :].max()}
    assert doc["row_means"] == pytest.approx(t.mean(1), abs=0.005)
    assert doc["col_means"] == pytest.approx(t.mean(0), abs=0.005)
    # the argmax of each dimension's mean is unique, so the decomposition's greedy joint action is one cell
    assert sorted(t.mean(1))[-1] > sorted(t.mean(1))[-2] and sorted(t.mean(0))[-1] > sorted(t.mean(0))[-2]
    r, c = t.mean(1).argmax(), t.mean(0).argmax()
    assert doc["greedy"] == {(r, c): t[r, c]}
    assert doc["uniform"] == pytest.approx(t.mean(), abs=0.005)


def huber(residual: np.ndarray) -> np.ndarray:
    """torch's huber_loss at delta 1, elementwise."""
    a = np.abs(residual)
    return np.where(a < 1, 0.5 * residual ** 2, a - 0.5)


@pytest.mark.parametrize("name", GAMES)
def test_the_huber_fit_of_a_decomposition_is_as_documented(name):
    """DecQN's joint loss on uniform data: Huber (delta 1) of (U_0(a_0) + U_1(a_1)) / 2 against T, minimised."""
    t = payoff_table(name)

    def loss(u):
        return huber((u[:3, None] + u[None, 3:]) / 2 - t).mean()

    fit = minimize(loss, np.zeros(6), method="Powell", options={"xtol": 1e-8, "ftol": 1e-12, "maxiter": 100000}).x
    r, c = fit[:3].argmax(), fit[3:].argmax()
    assert documented(name)["huber"] == {(r, c): t[r, c]}


@pytest.mark.parametrize("name,greedy", [("game_climbing", (2, 2)), ("game_penalty", (1, 1)), ("game_xor", (0, 0))])
def test_at_two_pairs_the_huber_fit_is_as_documented(name, greedy):
    """N = 4 (COORDINATION.md): each pair's payoff enters the reward at 1/2, and the climbing game's fit
    moves from (1, 2) to the least-squares (2, 2) in both pairs; dimensions (0, 2) and (1, 3) pair here."""
    t = payoff_table(name)
    joint = np.array(list(itertools.product(range(3), repeat=4)))
    reward = (t[joint[:, 0], joint[:, 2]] + t[joint[:, 1], joint[:, 3]]) / 2

    def loss(u):
        return huber(u.reshape(4, 3)[np.arange(4), joint].mean(1) - reward).mean()

    fit = minimize(loss, np.zeros(12), method="Powell", options={"xtol": 1e-8, "ftol": 1e-12, "maxiter": 100000}).x
    bins = fit.reshape(4, 3).argmax(1)
    assert (bins[0], bins[2]) == (bins[1], bins[3]) == greedy


def test_the_anti_coordination_games_best_responses_flip_together_from_the_diagonal():
    t = payoff_table("game_xor")
    best_response = t.argmax(0)  # the row's best bin against each column bin (the table is symmetric)
    assert np.array_equal(t, t.T) and best_response.tolist() == [1, 0, 0]
    assert [(t[:, c] == t[:, c].max()).sum() for c in range(3)] == [1, 1, 1]  # no tie: every label is one bin
    a = (0, 0)
    visited = [a]
    for _ in range(4):  # both best-respond to the other's last move
        a = (best_response[a[1]], best_response[a[0]])
        visited.append(a)
    assert visited == [(0, 0), (1, 1), (0, 0), (1, 1), (0, 0)]


@pytest.mark.parametrize("name", GAMES)
def test_one_step_episodes_in_a_constant_state(name):
    env = make_env(game_cfg(name), seed=4)
    obs, _ = env.reset()
    obs2, _, terminated, truncated, _ = env.step(np.array([1, 2]))
    assert obs.tolist() == obs2.tolist() == [1.0] and terminated and not truncated
    with pytest.raises(RuntimeError):
        env.step(np.array([1, 2]))  # the game is over after one step


@pytest.mark.parametrize("name", GAMES)
def test_pairs_play_independently_the_lower_index_picks_the_row_and_the_return_is_their_mean(name):
    env = make_env(game_cfg(name, pairs=2, graph_seed=3), seed=0)
    graph = env.structure.coupling_graph()
    pairs = sorted({tuple(sorted((i, int(np.flatnonzero(row)[0])))) for i, row in enumerate(graph)})
    assert len(pairs) == 2 and sorted(sum(pairs, ())) == [0, 1, 2, 3]
    t = payoff_table(name)
    rewards = []
    for action in itertools.product(range(3), repeat=4):
        env.reset()
        rewards.append(env.step(np.array(action))[1])
        assert rewards[-1] == pytest.approx(np.mean([t[action[u], action[v]] for u, v in pairs]))
    # what COORDINATION.md says holds for every N: the optimum and uniform play's return are the table's
    assert max(rewards) == t.max() and np.mean(rewards) == pytest.approx(t.mean())


@pytest.mark.parametrize("pairs,graph_seed", [(1, 0), (3, 0), (4, 2)])
def test_the_graph_is_declared_as_coord_pairs_declares_it(pairs, graph_seed):
    graph = make_env(game_cfg("game_xor", pairs=pairs, graph_seed=graph_seed), seed=0).structure.coupling_graph()
    suite = OmegaConf.merge(OmegaConf.load(CONF_DIR / "coord_pairs.yaml"), {"dims": 2 * pairs, "graph_seed": graph_seed})
    assert np.array_equal(graph, make_env(suite, seed=0).structure.coupling_graph())
    assert np.array_equal(graph, graph.T) and (graph.sum(1) == 1).all() and not graph.diagonal().any()
    if pairs == 1:
        assert graph.tolist() == [[False, True], [True, False]]


@pytest.mark.parametrize("name", GAMES)
def test_summary_is_the_enumeration(name):
    env = make_env(game_cfg(name, pairs=2), seed=0)
    t = payoff_table(name)
    summary = env.task.summary()
    assert summary["optimum"] == t.max() and summary["random"] == pytest.approx(t.mean())
    assert summary["table"] == t.tolist()
    main = t.mean(1) - t.mean(), t.mean(0) - t.mean()
    additive = np.add.outer(*main) + t.mean()  # the least-squares sum of per-dimension terms
    assert summary["additive_share"] == pytest.approx(((additive - t.mean()) ** 2).mean() / t.var())
    assert env_label(game_cfg(name)) == name


@pytest.mark.parametrize("keys,message", [
    ({"game": "chicken"}, "env.game must be one of climbing, penalty, xor"),
    ({"bins": 5}, "env.bins must be 3 for the matrix games"),
    ({"pairs": 0}, "env.pairs must be an integer >= 1"),
    ({"action_repeat": 2}, "env.action_repeat must be 1 for the matrix games"),
])
def test_bad_input_is_one_config_error_line(keys, message):
    with pytest.raises(ConfigError) as e:
        make_env(game_cfg("game_penalty", **keys), seed=0)
    assert message in str(e.value) and "\n" not in str(e.value)
