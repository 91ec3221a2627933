"""SAC: the squashed Gaussian's log-density against numerical checks; the temperature's direction."""
import math

import numpy as np
import pytest
import torch

from framework.agents.sac import SACAgent, log1m_tanh_sq, squashed_gaussian_log_prob
from tests.helpers import make_cfg


def tiny_sac(obs_dim=1, n_dims=2, *overrides):
    cfg = make_cfg("algo=sac", "critic.hidden=8", "actor.hidden=8", *overrides)
    return SACAgent(cfg, obs_dim, n_dims, torch.device("cpu"))


def normal_cdf(x):
    return 0.5 * (1 + math.erf(x / math.sqrt(2)))


@pytest.mark.parametrize("mean, std", [(0.0, 1.0), (0.7, 0.3), (-1.5, 2.0)])
def test_1d_log_prob_matches_the_finite_difference_density_of_tanh_u(mean, std):
    # P(tanh(u) <= a) = Phi((atanh(a) - mean) / std); its derivative in a is the density of a.
    for z in (-2.5, -1.0, 0.0, 0.5, 2.0):
        a = math.tanh(mean + std * z)
        h = 1e-4 * (1 - abs(a))  # a step that shrinks towards the ends of (-1, 1)
        cdf = lambda x: normal_cdf((math.atanh(x) - mean) / std)  # noqa: E731
        density = (cdf(a + h) - cdf(a - h)) / (2 * h)
        u = torch.tensor([[math.atanh(a)]], dtype=torch.float64)
        log_prob = squashed_gaussian_log_prob(u, torch.tensor([[mean]], dtype=torch.float64),
                                              torch.tensor([[math.log(std)]], dtype=torch.float64))
        assert log_prob.shape == (1,)
        assert log_prob.item() == pytest.approx(math.log(density), abs=1e-5), a


def test_1d_log_prob_matches_a_monte_carlo_histogram():
    g = torch.Generator().manual_seed(0)
    mean, std = 0.4, 0.8
    a = torch.tanh(mean + std * torch.randn(2_000_000, generator=g, dtype=torch.float64))
    edges = torch.linspace(-0.9, 0.9, 19, dtype=torch.float64)
    counts = torch.histc(a, bins=18, min=-0.9, max=0.9)
    centres = (edges[:-1] + edges[1:]) / 2
    empirical = counts / (a.numel() * (edges[1] - edges[0]))
    u = torch.atanh(centres).unsqueeze(-1)
    model = squashed_gaussian_log_prob(u, torch.full_like(u, mean), torch.full_like(u, math.log(std))).exp()
    torch.testing.assert_close(empirical, model, rtol=0.02, atol=0.005)


def test_multi_dim_diagonal_closed_form_and_stability():
    g = torch.Generator().manual_seed(1)
    u = torch.randn(64, 4, generator=g, dtype=torch.float64) * 2
    mean = torch.randn(64, 4, generator=g, dtype=torch.float64)
    log_std = torch.rand(64, 4, generator=g, dtype=torch.float64) * 2 - 1.5
    std = log_std.exp()
    closed = (-0.5 * ((u - mean) / std) ** 2 - torch.log(std * math.sqrt(2 * math.pi))
              - torch.log(1 - torch.tanh(u) ** 2)).sum(-1)
    torch.testing.assert_close(squashed_gaussian_log_prob(u, mean, log_std), closed)
    # Independent reference: torch.distributions with a tanh transform.
    from torch.distributions import Independent, Normal, TransformedDistribution
    from torch.distributions.transforms import TanhTransform
    ref = TransformedDistribution(Independent(Normal(mean, std), 1), [TanhTransform()])
    torch.testing.assert_close(squashed_gaussian_log_prob(u, mean, log_std), ref.log_prob(torch.tanh(u)),
                               rtol=1e-6, atol=1e-6)
    # Where 1 - tanh(u)^2 underflows in float32, the stable form stays finite: log 4 - 2|u| asymptotically.
    big = torch.tensor([-30.0, 30.0, 60.0])
    assert torch.isinf(torch.log(1 - torch.tanh(big) ** 2)).all()
    torch.testing.assert_close(log1m_tanh_sq(big), math.log(4) - 2 * big.abs())


def test_actor_sample_log_prob_and_log_std_bounds():
    agent = tiny_sac(3, 2, "actor.layers=3")
    obs = torch.randn(128, 3) * 100  # big inputs push the log-std heads to their bounds
    mean, log_std = agent.actor(obs)
    assert log_std.min() >= -5.0 and log_std.max() <= 2.0
    torch.manual_seed(0)
    action, log_prob = agent.actor.sample(obs)
    torch.manual_seed(0)
    u = mean + log_std.exp() * torch.randn_like(mean)
    torch.testing.assert_close(action, torch.tanh(u))
    torch.testing.assert_close(log_prob, squashed_gaussian_log_prob(u, mean, log_std))
    assert torch.isfinite(log_prob).all() and log_prob.shape == (128,)


@pytest.mark.parametrize("log_prob, direction", [(0.0, -1), (-5.0, -1), (5.0, +1), (2.5, +1)])
def test_temperature_moves_towards_the_target_entropy(log_prob, direction):
    agent = tiny_sac(1, 2)  # target entropy -|A| = -2
    assert agent.target_entropy == -2.0
    entropy = -log_prob
    before = agent.alpha.item()
    agent.temperature_step(torch.full((32,), log_prob))
    after = agent.alpha.item()
    assert math.copysign(1, after - before) == direction, (entropy, before, after)
    assert (entropy > agent.target_entropy) == (direction < 0)


def test_target_entropy_key_and_update_diagnostics():
    assert tiny_sac(1, 3, "sac.target_entropy=-1.5").target_entropy == -1.5
    agent = tiny_sac(1, 2)
    g = torch.Generator().manual_seed(0)
    b = {"obs": torch.randn(16, 1, generator=g), "action": torch.rand(16, 2, generator=g) * 2 - 1,
         "reward": torch.randn(16, generator=g), "discount": torch.full((16,), 0.99),
         "next_obs": torch.randn(16, 1, generator=g)}
    out = agent.update(b)
    assert {"critic_loss", "q_mean", "actor_loss", "alpha", "alpha_loss", "entropy"} <= set(out)
    assert out["alpha"] == pytest.approx(1.0) and agent.alpha.item() != 1.0


def test_act_evaluation_is_tanh_mean_and_training_samples_from_the_given_rng():
    agent = tiny_sac(3, 2)
    obs = np.array([0.2, 0.1, -0.4], np.float32)
    with torch.no_grad():
        mean, log_std = agent.actor(torch.from_numpy(obs).unsqueeze(0))
    np.testing.assert_allclose(agent.act(obs, evaluate=True), np.tanh(mean[0].numpy()), rtol=1e-6)
    a = agent.act(obs, 0.3, np.random.default_rng(4))
    expected = np.tanh(mean[0].numpy() + np.exp(log_std[0].numpy()) * np.random.default_rng(4).standard_normal(2))
    np.testing.assert_allclose(a, expected, rtol=1e-5)
    np.testing.assert_array_equal(a, agent.act(obs, 1.0, np.random.default_rng(4)))
    np.testing.assert_array_equal(a, agent.act(obs, 0.0, np.random.default_rng(4)))  # epsilon 0 is not evaluation
    assert a.dtype == np.float32
