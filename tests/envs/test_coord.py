"""The coordination tasks (framework/envs/coord.py): the payoff, the graphs, the reward, the exact
summary against brute-force enumeration, seeding, and bad input."""
import itertools
import re
from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf

import framework.envs as envs
import framework.envs.coord as coord
from framework.envs import make_env
from framework.envs.coord import PAYOFF, CoordTask, payoff
from framework.errors import ConfigError

CONF_DIR = Path(envs.__file__).resolve().parent.parent / "conf" / "env"
STRUCTURES = ("pairs", "chain", "hub", "blocks")


def task_cfg(structure, **kw):
    cfg = OmegaConf.load(CONF_DIR / f"coord_{structure}.yaml")
    return OmegaConf.merge(cfg, kw)


def test_payoff_is_the_table_on_the_grid_and_bilinear_between():
    grid = np.array([-1.0, 0.0, 1.0])
    assert np.array_equal(payoff(grid[:, None], grid[None, :], 1.0), PAYOFF)
    # halfway between (0, 0) = 0 and (1, 0) = 0.1 on the x axis; the centre of the top-right cell
    assert payoff(0.5, 0.0, 1.0) == pytest.approx(0.05)
    assert payoff(0.5, 0.5, 1.0) == pytest.approx((0.0 + 0.1 + 0.1 + 1.0) / 4)
    assert payoff(1.0, -1.0, 0.0) == 0.0 and payoff(1.0, 1.0, 0.25) == pytest.approx(1.0)


def test_the_table_traps_a_marginalising_learner_and_its_best_responses_lead_to_plus_one():
    uniform_partner = PAYOFF.mean(1)  # E_y T(x, y) for x = -1, 0, +1
    assert uniform_partner.argmax() == 1  # 0 beats +1 against a uniformly random partner
    best_response = PAYOFF.argmax(0) - 1  # to y = -1, 0, +1
    assert best_response.tolist() == [0, 1, 1]  # so (+1, +1) is the only equilibrium


@pytest.mark.parametrize("structure", STRUCTURES)
def test_graph_is_symmetric_not_index_order_and_has_the_structure_degree(structure):
    task = CoordTask(task_cfg(structure, dims=12, distractors=0), bins=3)
    g = task.graph
    assert g.shape == (12, 12) and np.array_equal(g, g.T) and not g.diagonal().any()
    index_neighbours = np.abs(np.subtract.outer(np.arange(12), np.arange(12))) == 1
    assert (g & ~index_neighbours).any()  # laid over a permutation, not the index order
    degree = sorted(g.sum(1).tolist())
    expected = {"pairs": [1] * 12, "chain": [1, 1] + [2] * 10, "hub": [1] * 11 + [11], "blocks": [3] * 12}
    assert degree == expected[structure]


def test_distractors_have_no_edges_and_the_layout_follows_graph_seed_not_the_run_seed():
    cfg = task_cfg("pairs", dims=10, distractors=4)
    a, b = make_env(cfg, seed=0), make_env(cfg, seed=5)
    assert np.array_equal(a.structure.coupling_graph(), b.structure.coupling_graph())
    g = a.structure.coupling_graph()
    assert not g[a.task.distractor].any() and not g[:, a.task.distractor].any()
    other = make_env(OmegaConf.merge(cfg, {"graph_seed": 1}), seed=0).structure.coupling_graph()
    assert not np.array_equal(g, other)


def test_reward_by_hand_on_a_pair_and_a_distractor():
    task = CoordTask(task_cfg("pairs", dims=3, distractors=1, strength=0.5), bins=3)
    (u,), (v,) = task.edges
    (d,) = task.distractor
    sign, target = np.ones(3), np.zeros(3)
    sign[u], target[d] = -1.0, 1.0
    action = np.zeros(3)
    action[u], action[v], action[d] = -1.0, 1.0, 0.0  # x_u = +1, x_v = +1: the best pair; d misses by 1
    # pair: each end's mean over its one neighbour, g(1, 1) = 0.5 * 1 + 0.5 * 1 = 1; distractor 1 - 1/2
    assert task.reward(action, sign, target) == pytest.approx((1.0 + 1.0 + 0.5) / 3)


def test_reward_by_hand_on_a_chain():
    task = CoordTask(task_cfg("chain", dims=3, strength=1.0), bins=3)
    degree = task.graph.sum(1)
    (middle,), (end, other) = np.flatnonzero(degree == 2), np.flatnonzero(degree == 1)
    sign = np.ones(3)
    sign[middle] = -1.0
    action = np.zeros(3)
    action[end], action[middle], action[other] = 1.0, -1.0, -1.0  # x = +1, +1 (through its sign), -1
    # end: T(1, 1) = 1; middle: mean of T(1, 1) and T(1, -1) = (1 - 2) / 2; other end: T(-1, 1) = -2
    assert task.reward(action, sign, np.zeros(3)) == pytest.approx((1.0 - 0.5 - 2.0) / 3)


def test_reward_by_hand_on_a_hub():
    task = CoordTask(task_cfg("hub", dims=4, strength=1.0), bins=3)
    degree = task.graph.sum(1)
    (hub,), leaves = np.flatnonzero(degree == 3), np.flatnonzero(degree == 1)
    action = np.zeros(4)
    action[leaves] = [1.0, -1.0, 0.0]  # the hub at 0
    # hub: mean of T(0, 1), T(0, -1), T(0, 0) = (0.1 - 0.5 + 0) / 3; leaves: T(1, 0), T(-1, 0), T(0, 0)
    expected = ((0.1 - 0.5 + 0.0) / 3 + 0.1 - 0.5 + 0.0) / 4
    assert task.reward(action, np.ones(4), np.zeros(4)) == pytest.approx(expected)


def test_reward_and_summary_refuse_an_asymmetric_payoff(monkeypatch):
    task = CoordTask(task_cfg("pairs", dims=2), bins=3)
    asymmetric = PAYOFF.copy()
    asymmetric[0, 2] = 0.0  # T(-1, +1) != T(+1, -1)
    monkeypatch.setattr(coord, "PAYOFF", asymmetric)
    with pytest.raises(AssertionError, match="PAYOFF must be symmetric"):
        task.reward(np.array([-1.0, 1.0]), np.ones(2), np.zeros(2))
    with pytest.raises(AssertionError, match="PAYOFF must be symmetric"):
        task.summary()


def test_the_documented_key_defaults_are_the_code_s():
    """COORDINATION.md's key table against what CoordTask takes when a key is left out."""
    page = (Path(coord.__file__).parent / "COORDINATION.md").read_text()
    documented = dict(re.findall(r"^\| `env\.(\w+)` \| ([0-9.]+)", page, re.M))
    task = CoordTask({"structure": "blocks"}, bins=3)
    code = {"dims": task.n_dims, "distractors": task.distractors, "block": task.block, "strength": task.strength,
            "horizon": task.horizon, "noise": task.noise}
    assert set(code) <= set(documented)
    assert {key: float(documented[key]) for key in code} == {key: float(value) for key, value in code.items()}
    assert OmegaConf.load(CONF_DIR / "coord_blocks.yaml").block == task.block


def brute_force_summary(task: CoordTask) -> dict:
    """Enumerate every joint bin choice (and every distractor target) and decompose the variance."""
    b, n = task.bin_values, task.n_dims
    sign = np.ones(n)
    means, additive, total = [], [], []
    targets = itertools.product(b, repeat=len(task.distractor))
    for t in targets:
        target = np.zeros(n)
        target[task.distractor] = t
        r = np.array([task.reward(np.array(a), sign, target) for a in itertools.product(b, repeat=n)])
        r = r.reshape((len(b),) * n)
        main = sum(r.mean(axis=tuple(k for k in range(n) if k != i)).var() for i in range(n))
        means.append(r.mean()), additive.append(main), total.append(r.var())
    return {"random": task.horizon * np.mean(means), "additive_share": np.mean(additive) / np.mean(total)}


@pytest.mark.parametrize("structure,dims,distractors,strength,bins", [
    ("pairs", 4, 0, 1.0, 3), ("chain", 4, 1, 0.8, 3), ("hub", 5, 0, 1.0, 3), ("blocks", 5, 1, 0.6, 3),
    ("pairs", 4, 0, 1.0, 4), ("pairs", 2, 0, 0.0, 3)])
def test_summary_is_exact(structure, dims, distractors, strength, bins):
    cfg = task_cfg(structure, dims=dims, distractors=distractors, strength=strength, block=2)
    task = CoordTask(cfg, bins=bins)
    summary, brute = task.summary(), brute_force_summary(task)
    assert summary["random"] == pytest.approx(brute["random"])
    assert summary["additive_share"] == pytest.approx(brute["additive_share"])
    assert summary["optimum"] == task.horizon


def test_strength_zero_is_purely_additive():
    assert CoordTask(task_cfg("chain", strength=0.0), bins=3).summary()["additive_share"] == pytest.approx(1.0)


@pytest.mark.parametrize("structure", STRUCTURES)
def test_playing_the_signs_scores_the_optimum_and_episodes_truncate_at_the_horizon(structure):
    env = make_env(task_cfg(structure, distractors=0, horizon=7), seed=3)
    obs, _ = env.reset()
    total, steps, truncated = 0.0, 0, False
    while not truncated:
        action = (obs > 0).astype(np.int64) * 2  # sign -1 -> bin 0 (-1), +1 -> bin 2 (+1)
        obs, reward, terminated, truncated, _ = env.step(action)
        total, steps = total + reward, steps + 1
        assert not terminated
    assert steps == 7 and total == pytest.approx(7.0)


def test_same_seed_same_episode_and_noise_on_the_observation():
    cfg = task_cfg("blocks", noise=0.5)
    runs = []
    for _ in range(2):
        env = make_env(cfg, seed=11)
        obs, _ = env.reset()
        runs.append([obs] + [env.step(np.ones(8, dtype=np.int64))[0] for _ in range(3)])
    assert all(np.array_equal(x, y) for x, y in zip(*runs))
    assert not np.isin(runs[0][0], [-1.0, 1.0]).all()  # noisy: not the bare signs


@pytest.mark.parametrize("keys,message", [
    ({"structure": "ring"}, "env.structure must be one of pairs, chain, hub, blocks"),
    ({"structure": "pairs", "dims": 7}, "even number of coupled dimensions"),
    ({"structure": "pairs", "dims": 4, "distractors": 3}, "structure=pairs needs at least 2"),
    ({"structure": "chain", "dims": 2}, "structure=chain needs at least 3"),
    ({"structure": "blocks", "dims": 10}, "multiple of env.block=4; no remainder block is made"),
    ({"structure": "hub", "strength": 1.5}, "env.strength must be a number in [0, 1]"),
    ({"structure": "hub", "noise": -0.1}, "env.noise must be a number in [0, 2]"),
    ({"structure": "hub", "dims": 1}, "env.dims must be an integer >= 2"),
    ({"structure": "hub", "horizon": 0}, "env.horizon must be an integer >= 1"),
    ({"structure": "hub", "action_repeat": 2}, "env.action_repeat must be 1"),
])
def test_bad_input_is_one_config_error_line(keys, message):
    base = "blocks" if keys.get("structure") == "blocks" else "hub"
    with pytest.raises(ConfigError) as e:
        make_env(OmegaConf.merge(task_cfg(base), keys), seed=0)
    assert message in str(e.value) and "\n" not in str(e.value)
