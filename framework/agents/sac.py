"""SAC (Haarnoja et al. 2018, with the automatically tuned temperature of "SAC: algorithms and
applications"): maximum-entropy actor-critic with a tanh-squashed Gaussian policy.

- Actor: a trunk of `actor.layers` x `actor.hidden` ReLU layers, a mean head and a log-std head;
  the log-std is squashed smoothly into [sac.log_std_min, sac.log_std_max] (-5, 2). a = tanh(u),
  u ~ N(mean, std^2), reparameterised. Its log-density (change of variables) is
      log pi(a) = sum_i [log N(u_i; mean_i, std_i) - log(1 - tanh(u_i)^2)],
  with log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u)), exact and stable for large |u|.
- Twin critics: one QEnsemble of `critic.ensemble` members (2 in the preset); targets
      y = R^(n) + discount * (min_k Q'_k(s', a') - alpha log pi(a'|s')),  a' ~ pi(.|s'),
  the target critics following by Polyak averaging (critic.tau) after every update.
- Every `actor_freq` updates (1 in the preset): the actor minimises
  E[alpha log pi(a|s) - min_k Q_k(s, a)], then log alpha takes a step on
  -log alpha * (log pi(a|s) + target_entropy), target_entropy = -|A| unless sac.target_entropy
  is set: alpha falls while the policy's entropy is above the target and rises while below.
"""
from __future__ import annotations

from dataclasses import dataclass

import math

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from framework.actor import mlp
from framework.agents.continuous import ContinuousAgent
from framework.keys import INF, key, number_in, optional, piece_keys
from framework.nets import adam
from framework.registry import AGENTS

LOG_SQRT_2PI = 0.5 * math.log(2 * math.pi)


def log1m_tanh_sq(u: torch.Tensor) -> torch.Tensor:
    """log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u)), without cancellation at large |u|."""
    return 2.0 * (math.log(2.0) - u - F.softplus(-2.0 * u))


def squashed_gaussian_log_prob(u: torch.Tensor, mean: torch.Tensor, log_std: torch.Tensor) -> torch.Tensor:
    """log-density of a = tanh(u), u ~ N(mean, exp(log_std)^2) independently per dimension,
    at the pre-squash point u; summed over the last axis."""
    z = (u - mean) * torch.exp(-log_std)
    log_normal = -0.5 * z.pow(2) - log_std - LOG_SQRT_2PI
    return (log_normal - log1m_tanh_sq(u)).sum(-1)


@piece_keys("sac")
@dataclass
class SACKeys:
    init_alpha: float = key(1.0, number_in(0.0, INF))      # initial entropy temperature
    alpha_lr: float = key(3.0e-4, number_in(0.0, INF))     # Adam learning rate of log alpha
    target_entropy: float | None = key(None, optional(number_in(-INF, INF)))  # null: -|A|
    # the actor's log-std is squashed smoothly into [log_std_min, log_std_max]
    log_std_min: float = key(-5.0, number_in(-INF, INF))
    log_std_max: float = key(2.0, number_in(-INF, INF))

    @staticmethod
    def check_together(node) -> None:
        number_in(node.log_std_min, INF)("sac.log_std_max", node.log_std_max)


class SquashedGaussianActor(nn.Module):
    def __init__(self, obs_dim: int, n_dims: int, hidden: int, layers: int, log_std_min: float,
                 log_std_max: float):
        super().__init__()
        self.trunk = mlp(obs_dim, hidden, hidden, layers - 1)  # `layers` hidden layers with the ReLU below
        self.mean = nn.Linear(hidden, n_dims)
        self.log_std = nn.Linear(hidden, n_dims)
        self.log_std_min, self.log_std_max = log_std_min, log_std_max

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(mean [B, N], log_std [B, N]) of the pre-squash Gaussian."""
        h = F.relu(self.trunk(obs))
        raw = torch.tanh(self.log_std(h))
        log_std = self.log_std_min + 0.5 * (self.log_std_max - self.log_std_min) * (raw + 1.0)
        return self.mean(h), log_std

    def sample(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """A reparameterised sample a = tanh(mean + std * xi) [B, N] and log pi(a|s) [B]."""
        mean, log_std = self(obs)
        u = mean + torch.exp(log_std) * torch.randn_like(mean)
        return torch.tanh(u), squashed_gaussian_log_prob(u, mean, log_std)


class Temperature(nn.Module):
    """log alpha as a module, so it checkpoints like the networks."""

    def __init__(self, init_alpha: float):
        super().__init__()
        self.log_alpha = nn.Parameter(torch.tensor(math.log(init_alpha)))

    def forward(self) -> torch.Tensor:
        return self.log_alpha.exp()


@AGENTS.register("sac")
class SACAgent(ContinuousAgent):
    """SAC behind the loop's agent interface.

    `act(obs, epsilon, rng, evaluate)`: evaluation returns tanh(mean(s)); training returns a sample
    tanh(mean + std * xi) with xi drawn from `rng` (the loop's checkpointed exploration generator).
    epsilon is the discrete agents' and is ignored.
    """

    checkpointed = ContinuousAgent.checkpointed + ("actor", "actor_opt", "temperature", "alpha_opt")

    def __init__(self, cfg, obs_dim: int, n_dims: int, device: torch.device):
        super().__init__(cfg, obs_dim, n_dims, device)
        a, s = cfg.actor, cfg.sac
        self.actor = SquashedGaussianActor(obs_dim, n_dims, a.hidden, a.layers, s.log_std_min,
                                           s.log_std_max).to(device)
        self.actor_opt = adam(self.actor.parameters(), a.lr)
        self.temperature = Temperature(s.init_alpha).to(device)
        self.alpha_opt = adam(self.temperature.parameters(), s.alpha_lr)
        self.target_entropy = float(-n_dims if s.target_entropy is None else s.target_entropy)
        self.actor_freq = cfg.actor_freq
        self._critic_pairs = self.polyak_pairs(self.critic_target, self.critic)

    @property
    def alpha(self) -> torch.Tensor:
        return self.temperature().detach()

    # -- acting ----------------------------------------------------------------------------------
    @torch.inference_mode()
    def act(self, obs: np.ndarray, epsilon: float = 0.0, rng: np.random.Generator | None = None,
            evaluate: bool = False) -> np.ndarray:
        mean, log_std = self.actor(torch.as_tensor(obs, device=self.device).unsqueeze(0))
        mean, std = mean[0].cpu().numpy(), np.exp(log_std[0].cpu().numpy())
        if evaluate:
            return np.tanh(mean)
        return np.tanh(mean + std * rng.standard_normal(self.n_dims)).astype(np.float32)

    # -- learning --------------------------------------------------------------------------------
    @torch.no_grad()
    def targets(self, reward: torch.Tensor, discount: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
        """y = r^(n) + discount * (min_k Q'_k(s', a') - alpha log pi(a'|s')), a' ~ pi(.|s'): [B]."""
        next_action, next_log_prob = self.actor.sample(next_obs)
        q_next = self.critic_target(next_obs, next_action).min(0).values
        return reward + discount * (q_next - self.alpha * next_log_prob)

    def temperature_step(self, log_prob: torch.Tensor) -> torch.Tensor:
        """One step on J(alpha) = E[-log alpha (log pi + target_entropy)]: its gradient in log alpha
        is entropy - target_entropy, so alpha decreases above the target entropy, increases below."""
        alpha_loss = -(self.temperature.log_alpha * (log_prob.detach() + self.target_entropy)).mean()
        self.alpha_opt.zero_grad(set_to_none=True)
        alpha_loss.backward()
        self.alpha_opt.step()
        return alpha_loss.detach()

    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, float]:
        obs, values = self.critic_update(batch)
        if self.updates % self.actor_freq == 0:
            alpha = self.alpha
            new_action, log_prob = self.actor.sample(obs)
            actor_loss = (alpha * log_prob - self.actor_objective_q(obs, new_action).min(0).values).mean()
            self.actor_opt.zero_grad(set_to_none=True)
            actor_loss.backward()
            self.actor_opt.step()
            values |= {"actor_loss": actor_loss.detach(), "alpha_loss": self.temperature_step(log_prob),
                       "alpha": alpha, "entropy": -log_prob.detach().mean()}
        self.soft_update(self._critic_pairs)
        return self.diagnostics(values)
