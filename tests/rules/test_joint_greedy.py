"""The joint greedy action (framework/rules/joint_greedy.py) against brute-force enumeration, on
hand-made critics whose factors are known tables, and on the dcg preset's own critic."""
import itertools
from types import SimpleNamespace

import numpy as np
import pytest
import torch
from torch import nn

from framework.agents.template import Agent
from framework.errors import ConfigError
from framework.resolution import mask_inactive
from framework.rules import joint_greedy as jg
from framework.rules.greedy import best_responses, critic_greedy
from tests.helpers import learning_columns, make_cfg
from tests.helpers import TINY_RUN as TINY

CLIMBING = torch.tensor([[11.0, -30, 0], [-30, 7, 6], [0, 0, 5]])  # Claus & Boutilier's climbing game


class TableCritic(nn.Module):
    """Q_i(s, a_{C_i})[x] = tables[i][configuration of a_{C_i}, x] for every state; two members that
    differ by +-noise, so that only their mean is the table. Actions arrive as values in [-1, 1]."""

    def __init__(self, mask: torch.Tensor, tables: list[torch.Tensor], bins: int):
        super().__init__()
        self.register_buffer("mask", mask.bool())
        self.tables, self.bins, self.ensemble = tables, bins, 2
        self.needs_actions = bool(self.mask.any())

    def forward(self, obs, action_values=None):
        B, N = obs.shape[0], self.mask.shape[0]
        index = torch.zeros(B, N, dtype=torch.long) if action_values is None else \
            ((action_values + 1) / 2 * (self.bins - 1)).round().long()
        q = []
        for i in range(N):
            context = self.mask[i].nonzero().flatten().tolist()
            config = torch.zeros(B, dtype=torch.long)
            for j in context:  # lexicographic over C_i in index order
                config = config * self.bins + index[:, j]
            q.append(self.tables[i][config])  # [B, bins]
        mean = torch.stack(q, 1)
        noise = torch.linspace(-1, 1, B * N * self.bins).view(B, N, self.bins)
        return torch.stack([mean + noise, mean - noise])

    def at_actions(self, obs, action_values):  # Critic.at_actions' contract
        B, J, N = action_values.shape
        return self(obs.repeat_interleave(J, 0), action_values.reshape(B * J, N)).view(2, B, J, N, self.bins)


def fake_agent(n_dims: int, bins: int):
    values = torch.linspace(-1, 1, bins)
    return SimpleNamespace(n_dims=n_dims, bins=bins, action_values=lambda a: values[a])


def random_critic(mask: torch.Tensor, bins: int, seed: int) -> TableCritic:
    g = torch.Generator().manual_seed(seed)
    tables = [torch.randn(bins ** int(mask[i].sum()), bins, generator=g) for i in range(mask.shape[0])]
    return TableCritic(mask, tables, bins)


def brute_force(agent, critic, obs):
    joint = torch.tensor(list(itertools.product(range(agent.bins), repeat=agent.n_dims)))
    values = jg.joint_values(agent, critic, obs, joint.expand(obs.shape[0], -1, -1))
    return joint[values.argmax(-1)], values.max(-1).values


def value_of(agent, critic, obs, action):
    return jg.joint_values(agent, critic, obs, action.unsqueeze(1)).squeeze(1)


def chain(n):  # C_i = {i - 1}: a path
    mask = torch.zeros(n, n, dtype=torch.bool)
    mask[torch.arange(1, n), torch.arange(n - 1)] = True
    return mask


def tree():  # C_i = {parent(i)} of the tree 0 - (1, 2), 1 - (3, 4), 2 - 5, and the mutual pair 0 <-> 1
    mask = torch.zeros(6, 6, dtype=torch.bool)
    for child, parent in [(1, 0), (2, 0), (3, 1), (4, 1), (5, 2), (0, 1)]:
        mask[child, parent] = True
    return mask


def cycle(n):  # C_i = {i + 1 mod n}: a loop
    mask = torch.zeros(n, n, dtype=torch.bool)
    mask[torch.arange(n), (torch.arange(n) + 1) % n] = True
    return mask


OBS = torch.zeros(12, 1)


@pytest.mark.parametrize("seed", range(4))
def test_enumeration_is_the_brute_force_argmax(seed):
    agent, mask = fake_agent(4, 3), torch.rand(4, 4, generator=torch.Generator().manual_seed(seed)) < 0.5
    critic = random_critic(mask, 3, seed)
    expected, _ = brute_force(agent, critic, OBS)
    assert torch.equal(jg.enumerate_greedy(agent, critic, OBS), expected)


@pytest.mark.parametrize("mask", [chain(5), tree()], ids=["chain", "tree"])
@pytest.mark.parametrize("seed", range(5))
def test_max_sum_is_exact_on_a_chain_and_a_tree(mask, seed):
    agent, critic = fake_agent(mask.shape[0], 3), random_critic(mask, 3, seed)
    graph = jg.factor_graph(mask, 3)
    assert graph.forest and graph.rows.shape[0] == 3  # |C_i| = 1: one colour, one row a bin
    expected, _ = brute_force(agent, critic, OBS)
    assert torch.equal(jg.max_sum_greedy(agent, critic, OBS, graph, iterations=8), expected)
    # the default iterations, the forest's depth: from dimension 4 of the chain, {3,4}, {2,3}, {1,2}, {0,1}
    # and dimension 0's own {0} (C_0 is empty); the tree's merged factors {0,1}, {0,2}, {1,3}, {1,4}, {2,5}
    # put 4 factors between dimensions 5 and 3
    assert graph.depth == (5 if mask.shape[0] == 5 else 4)
    limits = jg.JointGreedyLimits(10 ** 6, 10 ** 6, None, 3)
    assert torch.equal(jg.joint_greedy(agent, critic, OBS, "max_sum", graph, limits), expected)


def test_the_tables_read_the_critic_at_every_configuration_of_a_larger_context():
    mask = torch.tensor([[0, 1, 1, 0], [0, 0, 1, 1], [1, 0, 0, 0], [0, 0, 0, 0]], dtype=torch.bool)
    agent, critic = fake_agent(4, 3), random_critic(mask, 3, 0)
    graph = jg.factor_graph(mask, 3)
    tables = jg.factor_tables(agent, critic, OBS[:2], graph)
    joint = torch.tensor(list(itertools.product(range(3), repeat=4)))
    for action in joint:
        a = action.expand(2, -1)
        assert torch.allclose(jg.table_value(graph, tables, a, 3), value_of(agent, critic, OBS[:2], a), atol=1e-6)


@pytest.mark.parametrize("seed", range(6))
def test_max_sum_and_ascent_on_a_loop_never_end_below_their_start(seed):
    mask = cycle(5)
    agent, critic = fake_agent(5, 3), random_critic(mask, 3, seed)
    graph = jg.factor_graph(mask, 3)
    assert not graph.forest
    start = value_of(agent, critic, OBS, jg.independent_argmax(agent, critic, OBS))
    _, optimum = brute_force(agent, critic, OBS)
    for found in (jg.max_sum_greedy(agent, critic, OBS, graph, 8), jg.ascent_greedy(agent, critic, OBS, 6)):
        value = value_of(agent, critic, OBS, found)
        assert (value >= start - 1e-6).all() and (value <= optimum + 1e-6).all()


@pytest.mark.parametrize("seed", range(4))
def test_ascent_ends_where_no_single_change_improves(seed):
    mask = cycle(5)
    agent, critic = fake_agent(5, 3), random_critic(mask, 3, seed)
    found = jg.ascent_greedy(agent, critic, OBS, rounds=20)
    value = value_of(agent, critic, OBS, found)
    for v, x in itertools.product(range(5), range(3)):
        changed = found.clone()
        changed[:, v] = x
        assert (value_of(agent, critic, OBS, changed) <= value + 1e-6).all()


@pytest.mark.parametrize("mask", [cycle(5), ~torch.eye(4, dtype=torch.bool)], ids=["cycle", "others"])
@pytest.mark.parametrize("seed", range(3))
def test_no_round_of_ascent_lowers_the_joint_value(mask, seed):
    agent, critic = fake_agent(mask.shape[0], 3), random_critic(mask, 3, seed)
    values = [value_of(agent, critic, OBS, jg.ascent_greedy(agent, critic, OBS, rounds)) for rounds in range(6)]
    for before, after in zip(values, values[1:]):
        assert (after >= before - 1e-6).all()
    assert (values[-1] > values[0] + 1e-6).any()  # and it moves somewhere: the check is not vacuous


def test_max_sum_is_exact_on_a_forest_with_a_three_dimension_factor():
    # C_0 = {1, 2} (the factor {0, 1, 2}), C_3 = {0}, C_4 = {3}, and C_1, C_2 empty: a tree of factors
    mask = torch.zeros(5, 5, dtype=torch.bool)
    for i, j in [(0, 1), (0, 2), (3, 0), (4, 3)]:
        mask[i, j] = True
    graph = jg.factor_graph(mask, 3)
    assert graph.forest and [tuple(g.scope.shape) for g in graph.groups] == [(2, 1), (2, 2), (1, 3)]
    for seed in range(4):
        agent, critic = fake_agent(5, 3), random_critic(mask, 3, seed)
        expected, _ = brute_force(agent, critic, OBS)
        assert torch.equal(jg.max_sum_greedy(agent, critic, OBS, graph, graph.depth), expected)


def test_no_method_picks_an_inactive_bin_of_a_growing_grid():
    """Five bins, three active (a 3-bin level of a 5-bin grid); the tables are +50 wherever a dimension's
    own bin or a bin of its context is inactive, so that only the critic's mask keeps them from winning."""
    bins, active = 5, torch.tensor([True, False, True, False, True])
    for mask in (chain(4), cycle(4)):
        critic = random_critic(mask, bins, 0)
        for i, table in enumerate(critic.tables):
            context = mask[i].nonzero().flatten().tolist()
            for config, row in enumerate(table):
                digits = [(config // bins ** p) % bins for p in range(len(context))]
                row[~active] += 50.0
                if not all(active[d] for d in digits):
                    row += 50.0
        forward = critic.forward
        critic.forward = lambda obs, action_values=None: mask_inactive(forward(obs, action_values), active)
        agent = fake_agent(4, bins)
        joint = torch.tensor(list(itertools.product(active.nonzero().flatten().tolist(), repeat=4)))
        best = joint[jg.joint_values(agent, critic, OBS, joint.expand(OBS.shape[0], -1, -1)).argmax(-1)]
        graph = jg.factor_graph(mask, bins)
        found = {"enumerate": jg.enumerate_greedy(agent, critic, OBS),
                 "max_sum": jg.max_sum_greedy(agent, critic, OBS, graph, 8),
                 "ascent": jg.ascent_greedy(agent, critic, OBS, 3)}
        for method, action in found.items():
            assert active[action].all(), method
        assert torch.equal(found["enumerate"], best)
        if graph.forest:
            assert torch.equal(found["max_sum"], best)


def climbing_agent(*overrides):
    """The dcg preset on 2 dimensions whose online and target critics are the climbing game:
    Q_0(a_1)[a_0] = Q_1(a_0)[a_1] = payoff[a_0, a_1]."""
    cfg = make_cfg("algo=dcg", "critic.ensemble=2", "critic.hidden=8", *overrides)
    mask = ~torch.eye(2, dtype=torch.bool)
    agent = Agent(cfg, obs_dim=1, bin_values=np.tile(np.array([-1.0, 0.0, 1.0], np.float32), (2, 1)),
                  conditioning=mask, device=torch.device("cpu"))
    # Q_0 reads a_1: rows of its table are a_1, columns a_0: payoff.T; Q_1 reads a_0: payoff.
    agent.critic = TableCritic(mask, [CLIMBING.T, CLIMBING], 3)
    agent.critic_target = TableCritic(mask, [CLIMBING.T, CLIMBING], 3)
    return agent


@pytest.mark.parametrize("method", ["auto", "enumerate", "max_sum"])
def test_the_joint_greedy_finds_the_climbing_optimum_where_best_responses_stop_at_an_equilibrium(method):
    agent = climbing_agent(f"actor.greedy={method}")
    obs = torch.zeros(3, 1)
    # Best responses from the zero context (the middle bins) settle at (1, 1) = 7, a Nash equilibrium.
    assert best_responses(agent, agent.critic, obs, rounds=4).tolist() == [[1, 1]] * 3
    assert critic_greedy(agent, obs).tolist() == [[0, 0]] * 3  # the optimum, 11
    assert agent.act(np.zeros(1, np.float32), evaluate=True).tolist() == [0, 0]


def test_coordinate_ascent_is_local_it_stays_at_the_climbing_equilibrium():
    agent = climbing_agent("actor.greedy=ascent")
    assert critic_greedy(agent, torch.zeros(2, 1)).tolist() == [[1, 1]] * 2  # no single change beats 7


def test_the_joint_target_bootstraps_from_the_target_critics_joint_greedy_value():
    agent = climbing_agent()
    next_obs = torch.zeros(4, 1)
    # a* = (0, 0): Qbar'_0(a*_1)[a*_0] = Qbar'_1(a*_0)[a*_1] = 11, so Q'(s', a*) = (11 + 11) / 2 = 11;
    # the template's joint target is r + gamma^n * 11 (best responses would have given 7).
    assert agent.rule.next_values(next_obs).tolist() == [[11.0, 11.0]] * 4
    per_dimension = climbing_agent("actor.greedy=best_responses")
    assert per_dimension.rule.next_values(next_obs).mean(-1).tolist() == [7.0] * 4


def test_double_q_takes_a_star_from_the_online_critic_and_its_value_from_the_target():
    agent = climbing_agent("actor.target_greedy=online")
    swapped = CLIMBING.flip(0).flip(1)  # the target critic's optimum is at (2, 2)
    agent.critic_target = TableCritic(~torch.eye(2, dtype=torch.bool), [swapped.T, swapped], 3)
    # a* = (0, 0) from the online critic; the target values it at swapped[0, 0] = payoff[2, 2] = 5.
    assert agent.rule.next_values(torch.zeros(2, 1)).tolist() == [[5.0, 5.0]] * 2


def test_imitation_labels_from_the_joint_greedy():
    cfg = make_cfg("algo=dac_ac", "critic.loss_mode=joint", "actor.labels=joint_greedy", "critic.ensemble=2",
                   "critic.hidden=8", "actor.hidden=8")
    mask = ~torch.eye(2, dtype=torch.bool)
    agent = Agent(cfg, obs_dim=1, bin_values=np.tile(np.array([-1.0, 0.0, 1.0], np.float32), (2, 1)),
                  conditioning=mask, device=torch.device("cpu"))
    agent.critic = TableCritic(mask, [CLIMBING.T, CLIMBING], 3)
    obs = torch.zeros(5, 1)
    assert agent.rule.logits_and_labels(obs)[1].tolist() == [[0, 0]] * 5
    best_response = Agent(make_cfg("algo=dac_ac", "critic.loss_mode=joint", "critic.ensemble=2", "critic.hidden=8",
                                   "actor.hidden=8", "actor.label_others=greedy"),
                          obs_dim=1, bin_values=np.tile(np.array([-1.0, 0.0, 1.0], np.float32), (2, 1)),
                          conditioning=mask, device=torch.device("cpu"))
    best_response.critic = agent.critic
    with torch.no_grad():  # the actor's argmax at (1, 1): each label best-responds to it, (1, 1) again
        last = best_response.actor.net[-1]
        last.weight.zero_()
        last.bias.copy_(torch.tensor([0.0, 9.0, 0.0, 0.0, 9.0, 0.0]))
    assert best_response.rule.logits_and_labels(obs)[1].tolist() == [[1, 1]] * 5


def test_joint_labels_refuse_soft_labels():
    from framework.keys import check_declared
    with pytest.raises(ConfigError, match="actor.labels=joint_greedy"):
        check_declared(make_cfg("algo=dac_ac", "actor.labels=joint_greedy", "actor.imitation_tau=1.0"))


def test_a_method_the_shapes_cannot_afford_is_a_config_error_naming_the_size():
    with pytest.raises(ConfigError, match=r"3\^8 = 6561 joint actions"):
        jg.plan(chain(8), 3, "enumerate", jg.JointGreedyLimits(729, 27, 8, 3))
    with pytest.raises(ConfigError, match="81 critic rows"):
        jg.plan(~torch.eye(4, dtype=torch.bool), 3, "max_sum", jg.JointGreedyLimits(729, 27, 8, 3))
    assert jg.plan(chain(8), 3, "auto", jg.JointGreedyLimits(729, 27, 8, 3))[0] == "max_sum"  # a forest
    assert jg.plan(cycle(5), 3, "auto", jg.JointGreedyLimits(729, 27, 8, 3))[0] == "enumerate"  # 243 fit
    assert jg.plan(~torch.eye(8, dtype=torch.bool), 3, "auto", jg.JointGreedyLimits(729, 27, 8, 3))[0] == "ascent"


def test_the_dcg_preset_on_cheetah_tabulates_its_own_critic_faithfully():
    """The tables max-sum maximises are the critic's joint Q at every joint action tried: Q_i reads a_j only
    through the factors the mask allows (knn k=1, torso_heads and per_dimension)."""
    from framework import build
    for backbone in ("torso_heads", "per_dimension"):
        cfg = make_cfg("algo=dcg", "env=cheetah_run", f"critic.backbone={backbone}", "critic.ensemble=2",
                       "critic.hidden=16")
        env = build.built_env(cfg)
        agent = build.build_agent(cfg, env, torch.device("cpu"))
        method, graph = agent.greedy.plan(agent.critic)
        assert method == "max_sum" and graph.forest
        obs = torch.randn(3, env.obs_dim)
        tables = jg.factor_tables(agent, agent.critic, obs, graph)
        actions = torch.randint(0, 3, (20, 3, agent.n_dims))
        for a in actions:
            assert torch.allclose(jg.table_value(graph, tables, a, 3), value_of(agent, agent.critic, obs, a),
                                  atol=1e-5)
        found = critic_greedy(agent, obs)
        assert torch.equal(found, jg.enumerate_greedy(agent, agent.critic, obs))  # exact on the forest


def test_dcg_with_an_empty_graph_is_decqn_number_for_number(tmp_path):
    from framework.train import Trainer
    runs = {}
    for algo in ("decqn", "dcg"):
        cfg = make_cfg(*TINY, "total_steps=250", f"algo={algo}", "strategy=empty")
        Trainer(cfg, tmp_path / algo).train()
        runs[algo] = learning_columns(tmp_path / algo)
    assert runs["decqn"].equals(runs["dcg"])


def test_a_dcg_run_resumed_equals_the_uninterrupted_run(tmp_path):
    from framework.train import Trainer
    args = (*TINY, "algo=dcg", "env=cheetah_run", "critic.backbone=torso_heads", "critic.hidden=16",
            "env.action_repeat=8")
    Trainer(make_cfg(*args, "total_steps=250"), tmp_path / "part").train()
    Trainer(make_cfg(*args, "total_steps=375"), tmp_path / "part").train(resume=True)
    Trainer(make_cfg(*args, "total_steps=375"), tmp_path / "full").train()
    assert learning_columns(tmp_path / "part").equals(learning_columns(tmp_path / "full"))
