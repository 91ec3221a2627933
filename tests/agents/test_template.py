"""Targets and losses of Algorithm 1 on a 2-dimension, 3-bin case worked by hand.

The critics are replaced by lookup tables (one per input state), so every number below is
computed from the tables alone. K = 2 members, B = 1, N = 2, bins = 3, action taken [2, 0].
"""
import math

import numpy as np
import pytest
import torch
from torch import nn

from framework.agents.template import Agent
from tests.helpers import make_cfg

OBS, NEXT_OBS = 0.0, 1.0
ONLINE = {OBS: [[[0, 0, 1.0], [3.0, 0, 0]], [[0, 0, 0.5], [0.0, 0, 0]]]}
TARGET = {
    # At s_n: member mean of dim 0 is [1, 1, 1] (max 1, although each member's own max is 2),
    # member mean of dim 1 is [2, 0, 0] (max 2).
    NEXT_OBS: [[[0, 2, 1], [4, 0, 0]], [[2, 0, 1], [0, 0, 0]]],
    # At s, at the taken bins: member 0 -> [1, 2], member 1 -> [0.5, 1].
    OBS: [[[0, 0, 1], [2, 0, 0]], [[0, 0, 0.5], [1, 0, 0]]],
}
R, DISCOUNT = 1.0, 0.5


class TableCritic(nn.Module):
    """Q[K, 1, N, bins] looked up by the state's first feature."""

    def __init__(self, tables):
        super().__init__()
        self.keys = sorted(tables)
        self.tables = nn.ParameterList([nn.Parameter(torch.tensor(tables[k], dtype=torch.float32).unsqueeze(1)) for k in self.keys])
        self.ensemble, self.needs_actions = 2, False

    def forward(self, obs, action_values=None):
        return self.tables[self.keys.index(float(obs[0, 0]))]


def agent_with_tables(device, *overrides):
    """The agent on `device`, its critics the tables; the batch on the CPU, as the replay gives it."""
    cfg = make_cfg("critic.ensemble=2", "critic.grad_clip=null", *overrides)
    agent = Agent(cfg, obs_dim=1, bin_values=np.tile(np.array([-1.0, 0.0, 1.0], np.float32), (2, 1)),
                  conditioning=torch.zeros(2, 2, dtype=torch.bool), device=device)
    agent.critic = TableCritic({**ONLINE, NEXT_OBS: TARGET[NEXT_OBS]}).to(device)
    agent.critic_target = TableCritic(TARGET).to(device).requires_grad_(False)
    agent.critic_opt = torch.optim.SGD(agent.critic.parameters(), lr=0.0)
    batch = {"obs": torch.tensor([[OBS]]), "action": torch.tensor([[2, 0]]), "reward": torch.tensor([R]),
             "discount": torch.tensor([DISCOUNT]), "next_obs": torch.tensor([[NEXT_OBS]])}
    return agent, batch


def huber(x):
    return 0.5 * x * x if abs(x) <= 1 else abs(x) - 0.5


def test_joint_loss_is_huber_on_mean_over_dimensions_with_ensemble_mean_target(device):
    agent, batch = agent_with_tables(device, "algo=decqn")
    d = agent.update(batch)
    y = R + DISCOUNT * (1 + 2) / 2  # mean over dims of max over bins of the member-mean target
    expected = (huber((1 + 3) / 2 - y) + huber((0.5 + 0) / 2 - y)) / 2
    assert y == 1.75
    assert d["td_loss"] == pytest.approx(expected) and d["critic_loss"] == pytest.approx(expected)
    assert d["q_mean"] == pytest.approx((1 + 3 + 0.5 + 0) / 4)


def test_per_dimension_loss_regresses_each_dimension_on_its_own_target(device):
    agent, batch = agent_with_tables(device, "algo=decqn", "critic.loss_mode=per_dimension")
    d = agent.update(batch)
    y0, y1 = R + DISCOUNT * 1, R + DISCOUNT * 2
    expected = (huber(1 - y0) + huber(3 - y1) + huber(0.5 - y0) + huber(0 - y1)) / 4
    assert d["td_loss"] == pytest.approx(expected) == pytest.approx(0.65625)


@pytest.mark.parametrize("loss_mode, expected", [("joint", [[(0.75 + 1.5) / 2]]), ("per_dimension", [[0.75, 1.5]])])
def test_q_of_the_taken_action_is_the_ensemble_mean_joint_or_per_dimension(device, loss_mode, expected):
    # At OBS, bins [2, 0]: member 0 holds Q_0 = 1, Q_1 = 3, member 1 holds 0.5, 0; the ensemble means are
    # Q_0 = 0.75, Q_1 = 1.5, and the joint Q is their mean.
    agent, _ = agent_with_tables(device, "algo=decqn", f"critic.loss_mode={loss_mode}")
    assert agent.q_of(np.array([[OBS]], np.float32), np.array([[2, 0]])).tolist() == expected


def test_only_taken_bins_get_gradient_and_termination_removes_bootstrap(device):
    agent, batch = agent_with_tables(device, "algo=decqn")
    batch["discount"] = torch.tensor([0.0])
    agent.update(batch)
    grad = agent.critic.tables[agent.critic.keys.index(OBS)].grad[:, 0]  # [K, N, bins]
    taken = torch.zeros_like(grad, dtype=torch.bool)
    taken[:, 0, 2] = taken[:, 1, 0] = True
    assert torch.all(grad[~taken] == 0) and torch.all(grad[taken] != 0)
    # With y = R = 1: member 0's joint TD is 2 - 1 = 1 (Huber's quadratic edge), member 1's is
    # 0.25 - 1 = -0.75; d loss / d U = td / (K * N).
    assert grad[0, 0, 2].item() == pytest.approx(1.0 / 4)
    assert grad[1, 0, 2].item() == pytest.approx(-0.75 / 4)


def test_revalued_regulariser_formula_and_detached_weights(device):
    agent, batch = agent_with_tables(device, "algo=revalued", "revalued.beta=0.5")
    d = agent.update(batch)
    w = lambda x: 1 - math.exp(-x)  # noqa: E731
    y = 1.75
    # (U - U_target)^2 at the taken bins: member 0 [0, 1], member 1 [0, 1]; |y - U| there: 1.25, 1.75
    expected = 0.5 * (w(abs(y - 3)) * 1 + w(abs(y - 0)) * 1) / 4
    assert d["revalued_loss"] == pytest.approx(expected)
    td = (huber(2 - y) + huber(0.25 - y)) / 2
    assert d["critic_loss"] == pytest.approx(td + expected)
    # Gradient of the regulariser alone w.r.t. U_1 of member 0 is beta * w * 2 (U - U_t) / 4
    # (w is a constant): check it against autograd on a fresh table.
    agent2, batch2 = agent_with_tables(device, "algo=revalued", "revalued.beta=0.5", "critic.loss_mode=joint")
    batch2 = {k: v.to(device) for k, v in batch2.items()}
    agent2.extra_losses[0].beta = 0.5
    table = agent2.critic.tables[agent2.critic.keys.index(OBS)]
    from framework.interfaces import UpdateContext
    q_taken = table[:, :, [0, 1], [2, 0]]  # [K, 1, N]
    ctx = UpdateContext(batch2, torch.zeros(1, 2, device=device), None, q_taken, torch.full((1, 2), y, device=device))
    (g,) = torch.autograd.grad(agent2.extra_losses[0](ctx), table)
    assert g[0, 0, 1, 0].item() == pytest.approx(0.5 * w(1.25) * 2 * (3 - 2) / 4)
    assert g[0, 0, 0, 2].item() == 0.0  # U equals its target there: no pull, whatever w is


def test_polyak_update_moves_target_by_tau(device):
    cfg = make_cfg("algo=decqn", "critic.ensemble=2", "critic.tau=0.25", "critic.hidden=8")
    agent = Agent(cfg, obs_dim=3, bin_values=np.tile(np.linspace(-1, 1, 3, dtype=np.float32), (2, 1)),
                  conditioning=torch.zeros(2, 2, dtype=torch.bool), device=device)
    before = [p.clone() for p in agent.critic_target.parameters()]
    batch = {"obs": torch.randn(4, 3), "action": torch.randint(0, 3, (4, 2)), "reward": torch.randn(4),
             "discount": torch.full((4,), 0.9), "next_obs": torch.randn(4, 3)}
    agent.update(batch)
    for old, new, online in zip(before, agent.critic_target.parameters(), agent.critic.parameters()):
        assert torch.allclose(new, 0.75 * old + 0.25 * online)


@pytest.mark.parametrize("kind", ["factorised", "autoregressive"])
def test_the_actors_joint_probabilities_and_their_marginals(kind):
    cfg = make_cfg("algo=dac_ac", "critic.ensemble=2", "critic.hidden=8", "actor.hidden=8", f"actor.kind={kind}")
    torch.manual_seed(0)
    agent = Agent(cfg, 2, np.tile(np.array([-1.0, 0.0, 1.0], np.float32), (3, 1)), ~torch.eye(3, dtype=torch.bool),
                  torch.device("cpu"))
    if kind == "autoregressive":
        with torch.no_grad():
            agent.actor.context.mul_(10)  # conditionals far from independent
    obs = np.array([0.5, -1.0], np.float32)
    joint, marginals = agent.joint_action_probabilities(obs), agent.action_probabilities(obs)
    assert joint.shape == (3, 3, 3) and joint.sum() == pytest.approx(1.0, abs=1e-5)
    np.testing.assert_allclose(marginals, [joint.sum((1, 2)), joint.sum((0, 2)), joint.sum((0, 1))], atol=1e-6)
    product = np.einsum("i,j,k->ijk", *marginals)
    assert np.abs(joint - product).max() < 1e-6 if kind == "factorised" else np.abs(joint - product).max() > 0.01


@pytest.mark.parametrize("kind", ["factorised", "autoregressive"])
def test_one_dimensions_marginal_is_its_joint_probabilities(kind):
    cfg = make_cfg("algo=dac_ac", "critic.ensemble=2", "critic.hidden=8", "actor.hidden=8", f"actor.kind={kind}")
    torch.manual_seed(0)
    agent = Agent(cfg, 2, np.array([[-1.0, 0.0, 1.0]], np.float32), torch.zeros(1, 1, dtype=torch.bool),
                  torch.device("cpu"))
    obs = np.array([0.5, -1.0], np.float32)
    joint, marginals = agent.joint_action_probabilities(obs), agent.action_probabilities(obs)
    assert marginals.shape == (1, 3)
    np.testing.assert_allclose(marginals[0], joint, atol=1e-6)
