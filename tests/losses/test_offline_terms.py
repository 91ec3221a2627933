"""BC, CQL and IQL on a 2-dimension, 3-bin problem worked by hand (K = 2 members, B = 1).

Dataset action a_D = [2, 1]. The actor is pinned (zero last-layer weights, biases = log pi) so that
pi_0 = [0.1, 0.6, 0.3], pi_1 = [0.7, 0.2, 0.1].
"""
import math

import numpy as np
import pytest
import torch
from torch import nn

from framework.agents.actor_only import ActorOnlyAgent
from framework.losses.bc import bc_weight, cross_entropy_to_actions
from framework.losses.cql import cql_penalty
from framework.losses.iql import expectile_loss
from framework.rules.iql import extract_actions
from framework.agents.template import Agent
from tests.helpers import make_cfg

BIN_VALUES = np.tile(np.array([-1.0, 0.0, 1.0], np.float32), (2, 1))
A_D = torch.tensor([[2, 1]])
PI = torch.tensor([[0.1, 0.6, 0.3], [0.7, 0.2, 0.1]])
# Online critics at s, [K, B, N, bins]: member means Ubar_0 = [0, 0, 0], Ubar_1 = [0, log 2, log 5].
Q = torch.stack([torch.tensor([[1.0, -1.0, 0.0], [0.0, 2 * math.log(2), 2 * math.log(5)]]),
                 torch.tensor([[-1.0, 1.0, 0.0], [0.0, 0.0, 0.0]])]).unsqueeze(1)
# Target critics at s: taken bins [2, 1] give member 0 -> [1, 3], member 1 -> [2, 0]: Qhat = 1.5.
Q_TARGET = torch.tensor([[[0.0, 0, 1], [0, 3, 0]], [[0.0, 0, 2], [0, 0, 0]]]).unsqueeze(1)


class FixedCritic(nn.Module):
    """Returns the same Q[K, B, N, bins] for every state (one parameter tensor, so it has gradients)."""

    def __init__(self, q):
        super().__init__()
        self.q = nn.Parameter(q.clone())
        self.ensemble, self.needs_actions = q.shape[0], False

    def forward(self, obs, action_values=None):
        return self.q.expand(-1, obs.shape[0], -1, -1)


def pin_actor(actor, probs):
    last = actor.net[-1]
    with torch.no_grad():
        last.weight.zero_()
        last.bias.copy_(probs.log().flatten())


def pin_value(value_net, v):
    last = value_net.net[-1]
    with torch.no_grad():
        last.weight.zero_()
        last.bias.fill_(v)


def batch(reward=1.0, discount=0.5):
    return {"obs": torch.zeros(1, 1), "action": A_D.clone(), "reward": torch.tensor([reward]),
            "discount": torch.tensor([discount]), "next_obs": torch.ones(1, 1)}


def template_agent(*overrides, device=torch.device("cpu")):
    cfg = make_cfg("critic.ensemble=2", "critic.hidden=8", "actor.hidden=8", "iql.hidden=8", "dataset=x", *overrides)
    agent = Agent(cfg, obs_dim=1, bin_values=BIN_VALUES, conditioning=torch.zeros(2, 2, dtype=torch.bool),
                  device=device)
    agent.critic = FixedCritic(Q).to(device)
    agent.critic_target = FixedCritic(Q_TARGET).to(device).requires_grad_(False)
    agent.critic_opt = torch.optim.SGD(agent.critic.parameters(), lr=0.0)
    return agent


def huber(x):
    return 0.5 * x * x if abs(x) <= 1 else abs(x) - 0.5


# -- CQL ---------------------------------------------------------------------------------------------
def test_cql_penalty_is_logsumexp_minus_taken_of_the_member_mean_averaged_over_dimensions(device):
    # dim 0: log(3) - 0; dim 1: log(1 + 2 + 5) - log 2 = log 4
    assert cql_penalty(Q.to(device), A_D.to(device)).item() == pytest.approx((math.log(3) + math.log(4)) / 2)


def test_decqn_cql_adds_alpha_times_the_penalty_to_the_critic_loss_and_its_gradient(device):
    agent = template_agent("algo=decqn_cql", "cql.alpha=0.25", device=device)
    d = agent.update(batch())
    penalty = 0.25 * (math.log(3) + math.log(4)) / 2
    # target: member means of Q_TARGET are [0, 0, 1.5] and [0, 1.5, 0], so y = 1 + 0.5 * 1.5 = 1.75;
    # joint online Q at a_D: member 0 (0 + 2 log 2) / 2 = log 2, member 1 (0 + 0) / 2 = 0
    td = (huber(math.log(2) - 1.75) + huber(0 - 1.75)) / 2
    assert d["cql_loss"] == pytest.approx(penalty) and d["td_loss"] == pytest.approx(td)
    assert d["critic_loss"] == pytest.approx(td + penalty)
    # d penalty / d Q_{k,1,b} = alpha / (N K) * (softmax(Ubar_1)_b - 1[b = 1]); softmax = [1, 2, 5] / 8
    q = agent.critic.q.detach().cpu().clone().requires_grad_(True)
    (g,) = torch.autograd.grad(0.25 * cql_penalty(q, A_D), q)
    assert g[1, 0, 1].tolist() == pytest.approx([0.25 / 4 * x for x in (1 / 8, 2 / 8 - 1, 5 / 8)])


# -- IQL ---------------------------------------------------------------------------------------------
def test_expectile_loss_weights_positive_errors_by_tau_and_negative_by_one_minus_tau(device):
    e = torch.tensor([2.0, -1.0], device=device)
    assert expectile_loss(e, 0.7).item() == pytest.approx((0.7 * 4 + 0.3 * 1) / 2)
    assert expectile_loss(e, 0.5).item() == pytest.approx(0.5 * (4 + 1) / 2)


def test_iql_value_loss_on_target_qhat_and_critic_target_from_v_of_next_state(device):
    agent = template_agent("algo=decqn_iql", "iql.expectile=0.7", device=device)
    pin_value(agent.rule.value, 2.0)
    d = agent.update(batch())
    # Qhat(s, a_D) = mean of [1, 3, 2, 0] = 1.5; e = 1.5 - 2 = -0.5 -> weight 0.3
    assert d["iql_loss"] == pytest.approx(0.3 * 0.25)
    # y = r + 0.5 * V(s') = 2; online joint Q at a_D: log 2 and 0
    td = (huber(math.log(2) - 2.0) + huber(0.0 - 2.0)) / 2
    assert d["td_loss"] == pytest.approx(td) and d["critic_loss"] == pytest.approx(td + 0.075)
    # terminal: y = r
    agent.rule.value.zero_grad()
    d = agent.update(batch(discount=0.0))
    assert d["td_loss"] == pytest.approx((huber(math.log(2) - 1) + huber(-1.0)) / 2)


def test_iql_value_network_learns_with_the_critic_and_is_checkpointed(device):
    built = Agent(make_cfg("algo=decqn_iql", "critic.hidden=8", "actor.hidden=8", "iql.hidden=8", "dataset=x"), 1,
                  BIN_VALUES, torch.zeros(2, 2, dtype=torch.bool), device)
    stepped = {id(p) for group in built.critic_opt.param_groups for p in group["params"]}
    critic_ids = {id(p) for p in built.critic.parameters()}
    value_ids = {id(p) for p in built.rule.value.parameters()}
    assert stepped == critic_ids | value_ids  # V is stepped by the critic's Adam
    agent = template_agent("algo=decqn_iql", device=device)
    value = agent.rule.value
    agent.critic_opt = torch.optim.SGD(value.parameters(), lr=0.1)  # the critic stays fixed: V -> Qhat
    state_zero = torch.zeros(1, 1, device=device)
    before = value(state_zero).item()
    for _ in range(50):
        agent.update(batch())
    assert abs(value(state_zero).item() - 1.5) < 0.1 < abs(before - 1.5)
    fresh = template_agent("algo=decqn_iql", device=device)
    state = agent.state_dict()
    fresh.load_state_dict({**state, "critic": fresh.critic.state_dict(), "critic_target": fresh.critic_target.state_dict(),
                           "critic_opt": fresh.critic_opt.state_dict()})
    assert fresh.rule.value(state_zero).item() == value(state_zero).item()


def test_iql_extraction_trades_utilities_against_the_bc_policy_by_lambda(device):
    q_mean = torch.tensor([[[1.0, 0.0, 0.0], [0.0, 0.0, 0.5]]], device=device)  # Ubar [B=1, N=2, bins]
    logits = PI.log().unsqueeze(0).to(device)
    # lambda 1: dim 0 [1 + log .1, log .6, log .3] = [-1.30, -0.51, -1.20] -> 1;
    #           dim 1 [log .7, log .2, 0.5 + log .1] = [-0.36, -1.61, -1.80] -> 0
    assert extract_actions(q_mean, logits, 1.0).tolist() == [[1, 0]]
    # lambda 0.1: utilities dominate: dim 0 [10 - 2.30, ...] -> 0, dim 1 [-0.36, -1.61, 5 - 2.30] -> 2
    assert extract_actions(q_mean, logits, 0.1).tolist() == [[0, 2]]
    # through the rule: Ubar at s is [0, 0, 0] and [0, log 2, log 5]; log 5 + log .1 = log .5 < log .7
    agent = template_agent("algo=decqn_iql", "iql.temperature=1.0", device=device)
    pin_actor(agent.actor, PI)
    assert agent.rule.greedy_actions(torch.zeros(1, 1, device=device)).tolist() == [[1, 0]]
    assert agent.act(np.zeros(1, np.float32), evaluate=True).tolist() == [1, 0]


# -- BC ----------------------------------------------------------------------------------------------
def test_bc_cross_entropy_is_the_mean_negative_log_likelihood_of_the_dataset_bins(device):
    expected = -(math.log(0.3) + math.log(0.2)) / 2  # pi_0(2), pi_1(1)
    assert cross_entropy_to_actions(PI.log().unsqueeze(0).to(device), A_D.to(device)).item() == pytest.approx(expected)


def test_bc_agent_has_no_critic_and_steps_the_actor_on_the_cross_entropy(device):
    cfg = make_cfg("algo=bc", "actor.hidden=8", "dataset=x")
    agent = ActorOnlyAgent(cfg, obs_dim=1, bin_values=BIN_VALUES, conditioning=None, device=device)
    assert not hasattr(agent, "critic")
    pin_actor(agent.actor, PI)
    d = agent.update(batch())
    assert d["actor_loss"] == pytest.approx(-(math.log(0.3) + math.log(0.2)) / 2, rel=1e-5)
    assert d["bc_loss"] == d["actor_loss"] and "critic_loss" not in d
    assert agent.update(batch())["actor_loss"] < d["actor_loss"]
    assert agent.act(np.zeros(1, np.float32), evaluate=True).tolist() == agent.actor.greedy(torch.zeros(1, 1, device=device))[0].tolist()


@pytest.mark.parametrize("overrides, expected", [
    (["algo=dac_ac_bc", "env=cheetah_run", "dataset=cheetah_run-medium-v0"], 0.5),
    (["algo=dac_ac_bc", "env=dog_trot", "dataset=dog_trot-medium-expert-v0"], 0.1),
    (["algo=dac_ac_bc", "env=dog_trot", "dataset=/data/dog_trot-random-medium-expert-v0"], 0.1),
    (["algo=dac_ac_bc", "env=humanoid_stand", "dataset=humanoid_stand-random-medium-expert-v0"], 0.2),
    (["algo=dac_ac_bc", "env=humanoid_stand", "dataset=humanoid_stand-medium-v0"], 0.5),
    (["algo=dac_ac_bc", "env=dog_trot", "dataset=someone-elses-data"], 0.5),
    (["algo=dac_ddpg_bc", "env=dog_trot", "dataset=dog_trot-medium-expert-v0"], 0.07),
    (["algo=dac_ddpg_bc", "bc.weight=0.3", "dataset=x"], 0.3),
])
def test_bc_lambda_defaults_follow_the_papers_table5(overrides, expected):
    assert bc_weight(make_cfg(*overrides)) == expected


@pytest.mark.parametrize("algo, strategy, lam", [("dac_ac_bc", "others", 0.5), ("dac_ddpg_bc", "full", 0.07)])
def test_bc_term_adds_lambda_times_cross_entropy_to_the_rules_actor_loss(algo, strategy, lam, device):
    """The same seeded agent and update with bc.weight=0 and with Table 5's lambda: the actor losses
    differ by exactly lambda * CE (the rule's own loss is unchanged)."""
    mask = torch.ones(2, 2, dtype=torch.bool)
    if strategy == "others":
        mask &= ~torch.eye(2, dtype=torch.bool)
    losses = {}
    for weight in ("0.0", "null"):
        torch.manual_seed(0)
        cfg = make_cfg(f"algo={algo}", "critic.ensemble=2", "critic.hidden=8", "actor.hidden=8", "actor_freq=1",
                       "env=cheetah_run", "dataset=cheetah_run-expert-v0", f"bc.weight={weight}")
        agent = Agent(cfg, obs_dim=1, bin_values=BIN_VALUES, conditioning=mask, device=device)
        pin_actor(agent.actor, PI)
        losses[weight] = agent.update(batch())
    ce = -(math.log(0.3) + math.log(0.2)) / 2
    assert losses["null"]["bc_loss"] == pytest.approx(lam * ce, rel=1e-5)
    assert losses["null"]["actor_loss"] - losses["0.0"]["actor_loss"] == pytest.approx(lam * ce, rel=1e-5)
    assert losses["null"]["critic_loss"] == losses["0.0"]["critic_loss"]
