"""TD3 (Fujimoto, van Hoof & Meger 2018): twin delayed deep deterministic policy gradient.

- Twin critics: one QEnsemble of `critic.ensemble` members (2 in the preset) on [s, a]; the
  target takes the minimum over the members.
- Target policy smoothing: a' = clip(mu'(s') + clip(sigma * xi, -c, c), -1, 1), xi ~ N(0, I),
  sigma = td3.policy_noise (0.2), c = td3.noise_clip (0.5), in normalised action units.
- Target: y = R^(n) + discount * min_k Q'_k(s', a'), where the replay's `discount` is gamma^m,
  or 0 at a termination.
- Delayed updates: every `actor_freq` critic updates (2) the deterministic actor mu (tanh
  output, `actor.layers` x `actor.hidden` ReLU) ascends Q_1(s, mu(s)), and then the target actor
  and target critics move by Polyak averaging with rate critic.tau (0.005 in the preset).
"""
from __future__ import annotations

from dataclasses import dataclass

import copy

import numpy as np
import torch
from torch import nn

from framework.actor import mlp
from framework.agents.continuous import ContinuousAgent
from framework.keys import INF, key, number_in, piece_keys
from framework.nets import adam
from framework.registry import AGENTS


@piece_keys("td3")
@dataclass
class TD3Keys:
    explore_noise: float = key(0.1, number_in(0.0, INF, low_open=False))  # std of the Gaussian exploration noise
    policy_noise: float = key(0.2, number_in(0.0, INF, low_open=False))   # target smoothing: std of the noise on mu'(s')
    noise_clip: float = key(0.5, number_in(0.0, INF, low_open=False))     # ... clipped to [-noise_clip, noise_clip]


class DeterministicActor(nn.Module):
    def __init__(self, obs_dim: int, n_dims: int, hidden: int, layers: int):
        super().__init__()
        self.net = mlp(obs_dim, n_dims, hidden, layers)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.net(obs))


@AGENTS.register("td3")
class TD3Agent(ContinuousAgent):
    """TD3 behind the loop's agent interface.

    `act(obs, epsilon, rng, evaluate)`: evaluation returns mu(s); training returns
    clip(mu(s) + N(0, td3.explore_noise^2), -1, 1) with the noise drawn from `rng` (the loop's
    checkpointed exploration generator). epsilon is the discrete agents' and is ignored.
    """

    checkpointed = ContinuousAgent.checkpointed + ("actor", "actor_target", "actor_opt")

    def __init__(self, cfg, obs_dim: int, n_dims: int, device: torch.device):
        super().__init__(cfg, obs_dim, n_dims, device)
        a = cfg.actor
        self.actor = DeterministicActor(obs_dim, n_dims, a.hidden, a.layers).to(device)
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        self.actor_opt = adam(self.actor.parameters(), a.lr)
        t = cfg.td3
        self.explore_noise, self.policy_noise, self.noise_clip = t.explore_noise, t.policy_noise, t.noise_clip
        self.actor_freq = cfg.actor_freq
        actor_pairs = self.polyak_pairs(self.actor_target, self.actor)
        critic_pairs = self.polyak_pairs(self.critic_target, self.critic)
        self._target_pairs = (actor_pairs[0] + critic_pairs[0], actor_pairs[1] + critic_pairs[1])

    # -- acting ----------------------------------------------------------------------------------
    @torch.inference_mode()
    def act(self, obs: np.ndarray, epsilon: float = 0.0, rng: np.random.Generator | None = None,
            evaluate: bool = False) -> np.ndarray:
        mu = self.actor(torch.as_tensor(obs, device=self.device).unsqueeze(0))[0].cpu().numpy()
        if evaluate:
            return mu
        return np.clip(mu + rng.normal(0.0, self.explore_noise, self.n_dims), -1.0, 1.0).astype(np.float32)

    # -- learning --------------------------------------------------------------------------------
    def smoothing_noise(self, like: torch.Tensor) -> torch.Tensor:
        """Standard-normal draws xi for the target smoothing (torch's checkpointed generator)."""
        return torch.randn_like(like)

    @torch.no_grad()
    def target_actions(self, next_obs: torch.Tensor) -> torch.Tensor:
        """a' = clip(mu'(s') + clip(policy_noise * xi, -noise_clip, noise_clip), -1, 1): [B, N]."""
        mu = self.actor_target(next_obs)
        noise = (self.policy_noise * self.smoothing_noise(mu)).clamp(-self.noise_clip, self.noise_clip)
        return (mu + noise).clamp(-1.0, 1.0)

    @torch.no_grad()
    def targets(self, reward: torch.Tensor, discount: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
        """y = r^(n) + discount * min_k Q'_k(s', a'): [B]."""
        q_next = self.critic_target(next_obs, self.target_actions(next_obs)).min(0).values
        return reward + discount * q_next

    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, float]:
        obs, values = self.critic_update(batch)
        if self.updates % self.actor_freq == 0:
            actor_loss = -self.actor_objective_q(obs, self.actor(obs))[0].mean()  # Q_1 only, as in the paper
            self.actor_opt.zero_grad(set_to_none=True)
            actor_loss.backward()
            self.actor_opt.step()
            self.soft_update(self._target_pairs)
            values["actor_loss"] = actor_loss.detach()
        return self.diagnostics(values)
