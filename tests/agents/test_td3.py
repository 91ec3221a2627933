"""TD3: the smoothed, clipped target on a hand-made batch; delayed actor/target updates; acting."""
import io

import numpy as np
import pytest
import torch
from torch import nn

from framework.agents.td3 import TD3Agent
from tests.helpers import make_cfg


def tiny_td3(obs_dim=1, n_dims=2, *overrides, device=torch.device("cpu")):
    cfg = make_cfg("algo=td3", "critic.hidden=8", "actor.hidden=8", *overrides)
    return TD3Agent(cfg, obs_dim, n_dims, device)


class TableActor(nn.Module):
    """mu'(s) = table[s[0]]: the row index is the observation."""

    def __init__(self, table):
        super().__init__()
        self.register_buffer("table", torch.tensor(table))

    def forward(self, obs):
        return self.table[obs[:, 0].long()]


class LinearCritics(nn.Module):
    """Q'_1(s, a) = a1 + 2 a2,  Q'_2(s, a) = 2 a1 - a2 - 1: [K=2, B]."""

    def forward(self, obs, action):
        a1, a2 = action[:, 0], action[:, 1]
        return torch.stack([a1 + 2 * a2, 2 * a1 - a2 - 1])


def test_target_with_smoothing_and_clipping_by_hand(device):
    agent = tiny_td3(device=device)
    assert (agent.policy_noise, agent.noise_clip) == (0.2, 0.5)
    # Row 0: nothing clips. Row 1: the noise clip binds (0.2 * 3 = 0.6 -> 0.5), and min picks Q'_2.
    # Row 2: the action clip binds in both dimensions. Row 3: a termination (discount 0).
    agent.actor_target = TableActor([[0.1, -0.2], [0.2, 0.0], [0.9, -0.8], [0.0, 0.0]]).to(device)
    xi = torch.tensor([[1.0, -1.0], [3.0, 0.0], [1.0, -2.0], [5.0, 5.0]], device=device)
    agent.smoothing_noise = lambda like: xi
    agent.critic_target = LinearCritics()
    next_obs = torch.arange(4.0, device=device).unsqueeze(1)
    expected_actions = torch.tensor([[0.3, -0.4], [0.7, 0.0], [1.0, -1.0], [0.5, 0.5]])
    torch.testing.assert_close(agent.target_actions(next_obs).cpu(), expected_actions)
    # min_k Q'_k at those actions: row 0 min(-0.5, 0.0), row 1 min(0.7, 0.4), row 2 min(-1, 2)
    reward = torch.tensor([1.0, 0.5, -0.2, 2.0], device=device)
    discount = torch.tensor([0.99, 0.99, 0.9801, 0.0], device=device)
    expected = torch.tensor([1 + 0.99 * -0.5, 0.5 + 0.99 * 0.4, -0.2 + 0.9801 * -1.0, 2.0])
    torch.testing.assert_close(agent.targets(reward, discount, next_obs).cpu(), expected)


def test_smoothing_noise_statistics(device):
    agent = tiny_td3(device=device)
    agent.actor_target = TableActor([[0.0, 0.0]]).to(device)
    torch.manual_seed(0)
    noise = agent.target_actions(torch.zeros(20000, 1, device=device))
    assert noise.abs().max() <= 0.5 + 1e-7 and (noise.abs() == 0.5).float().mean() > 0.005  # clipped at 2.5 sigma
    assert abs(noise.std().item() - 0.2) < 0.01


def batch(B=16, obs_dim=1, n_dims=2, seed=0):
    g = torch.Generator().manual_seed(seed)
    return {"obs": torch.randn(B, obs_dim, generator=g), "action": torch.rand(B, n_dims, generator=g) * 2 - 1,
            "reward": torch.randn(B, generator=g), "discount": torch.full((B,), 0.99),
            "next_obs": torch.randn(B, obs_dim, generator=g)}


def params(module):
    return [p.detach().clone() for p in module.parameters()]


def same(a, b):
    return all(torch.equal(x, y) for x, y in zip(a, b))


def test_actor_and_targets_update_every_actor_freq_critic_updates(device):
    agent = tiny_td3(device=device)
    actor, actor_t, critic, critic_t = (params(m) for m in (agent.actor, agent.actor_target, agent.critic,
                                                             agent.critic_target))
    first = agent.update(batch())
    assert "actor_loss" not in first and {"critic_loss", "q_mean"} <= set(first)
    assert not same(params(agent.critic), critic)
    assert same(params(agent.actor), actor) and same(params(agent.actor_target), actor_t)
    assert same(params(agent.critic_target), critic_t)
    second = agent.update(batch(seed=1))
    assert "actor_loss" in second and agent.updates == 2
    assert not same(params(agent.actor), actor)
    assert not same(params(agent.actor_target), actor_t) and not same(params(agent.critic_target), critic_t)
    # Polyak with tau = 0.005: the target moved by tau of the gap, no more
    gap = [(p - q).abs().max() for p, q in zip(params(agent.actor_target), actor_t)]
    assert max(gap) < 0.05


def test_twin_critics_are_one_ensemble_of_two_with_layer_norm_toggle(device):
    from framework.nets import EnsembleLayerNorm
    agent = tiny_td3(3, 2, device=device)
    q = agent.critic(torch.zeros(5, 3, device=device), torch.zeros(5, 2, device=device))
    assert agent.critic.members == 2 and q.shape == (2, 5)
    assert any(isinstance(m, EnsembleLayerNorm) for m in agent.critic.modules())
    plain = tiny_td3(3, 2, "critic.layer_norm=false", device=device)
    assert not any(isinstance(m, EnsembleLayerNorm) for m in plain.critic.modules())


def test_act_evaluation_is_mu_and_training_adds_noise_from_the_given_rng(device):
    agent = tiny_td3(3, 2, device=device)
    obs = np.array([0.1, -0.3, 0.5], np.float32)
    with torch.no_grad():
        mu = agent.actor(torch.from_numpy(obs).unsqueeze(0).to(device))[0].cpu().numpy()
    np.testing.assert_array_equal(agent.act(obs, evaluate=True), mu)
    a = agent.act(obs, 0.5, np.random.default_rng(3))
    b = agent.act(obs, 0.05, np.random.default_rng(3))  # the value of epsilon is ignored
    c = agent.act(obs, 0.0, np.random.default_rng(3))   # even 0: training still explores (was evaluation)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, c)
    expected = np.clip(mu + np.random.default_rng(3).normal(0, 0.1, 2), -1, 1)
    np.testing.assert_allclose(a, expected, rtol=1e-6)
    assert a.dtype == np.float32 and np.all(np.abs(a) <= 1)


@pytest.mark.parametrize("algo", ["td3", "sac"])
def test_q_of_is_the_critics_mean(algo, device):
    from framework.registry import AGENTS

    agent = AGENTS.get(algo)(make_cfg(f"algo={algo}", "critic.hidden=8", "actor.hidden=8"), 1, 2, device)
    obs, action = np.array([[0.3], [-0.2]], np.float32), np.array([[0.5, -1.0], [0.0, 1.0]], np.float32)
    with torch.no_grad():
        members = agent.critic(torch.tensor(obs, device=device), torch.tensor(action, device=device))  # [K, B]
    assert agent.q_of(obs, action) == pytest.approx(members.mean(0).unsqueeze(-1).cpu().numpy())


@pytest.mark.parametrize("algo", ["td3", "sac"])
def test_state_dict_round_trip(algo, device):
    from framework.registry import AGENTS

    cfg = make_cfg(f"algo={algo}", "critic.hidden=8", "actor.hidden=8")
    a = AGENTS.get(algo)(cfg, 1, 2, device)
    for i in range(3):
        a.update(batch(seed=i))
    b = AGENTS.get(algo)(cfg, 1, 2, device)
    buffer = io.BytesIO()  # through bytes, as in a checkpoint (optimiser states would alias otherwise)
    torch.save(a.state_dict(), buffer)
    buffer.seek(0)
    b.load_state_dict(torch.load(buffer, weights_only=True))
    assert b.updates == 3
    torch.manual_seed(5)
    da = a.update(batch(seed=9))
    torch.manual_seed(5)
    db = b.update(batch(seed=9))
    assert da == db
