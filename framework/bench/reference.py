"""A reference update with the structure of the REValueD authors' published code, for the
benchmark's `--reference` column: how this framework's DecQN / REValueD update compares with the
one a reader of the paper would run, on the same machine, in the same process.

The structure (from the authors' code, davidireland3/REValueD at 2e811a5, read for its shapes and
ops; written here from those facts):
- critic: per ensemble member, `x @ W + b` layers on [K, B, features] (the state repeated K
  times): an input layer (no activation), one residual block `x + relu(fc2(relu(fc1(x))))`, one
  `nn.LayerNorm` shared by the members, then N heads per member on the hidden features repeated N
  times ([K, N, B, hidden] @ [K, N, hidden, bins]); Q as [B, K, N, bins];
- target ("Mean"): y = r + discount * mean_i max_b mean_k Qbar_k,i(s', b), one value per sample;
- loss: Huber between mean_i Q_k,i(s, a_i) and y, over members and samples; plain
  `torch.optim.Adam`, `clip_grad_norm_`, and a Python loop over parameters for the Polyak update.
The published update has no regulariser; `regulariser_beta` adds the paper's (the target critic
on the observations, weighted by 1 - exp(-|TD|), as framework/losses/revalued.py) so that a row can
also be compared with a reference that does the same work as REValueD's loss here.
"""
from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn


def _uniform(*shape: int, fan_in: int) -> nn.Parameter:
    bound = 1.0 / math.sqrt(fan_in)
    return nn.Parameter(torch.empty(*shape).uniform_(-bound, bound))


class ReferenceCritic(nn.Module):
    def __init__(self, obs_dim: int, n_dims: int, bins: int, ensemble: int, hidden: int):
        super().__init__()
        self.ensemble, self.n_dims = ensemble, n_dims
        self.w_in, self.b_in = _uniform(ensemble, obs_dim, hidden, fan_in=obs_dim), _uniform(ensemble, 1, hidden,
                                                                                          fan_in=obs_dim)
        self.w1, self.b1 = _uniform(ensemble, hidden, hidden, fan_in=hidden), _uniform(ensemble, 1, hidden,
                                                                                    fan_in=hidden)
        self.w2, self.b2 = _uniform(ensemble, hidden, hidden, fan_in=hidden), _uniform(ensemble, 1, hidden,
                                                                                    fan_in=hidden)
        self.norm = nn.LayerNorm(hidden)
        self.w_heads = _uniform(ensemble, n_dims, hidden, bins, fan_in=hidden)
        self.b_heads = _uniform(ensemble, n_dims, 1, bins, fan_in=hidden)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """[B, obs_dim] -> Q [B, K, N, bins]."""
        x = obs.unsqueeze(1).repeat(1, self.ensemble, 1).transpose(0, 1)  # [K, B, obs]
        x = x @ self.w_in + self.b_in
        residual = x
        x = torch.relu(x @ self.w1 + self.b1)
        x = torch.relu(x @ self.w2 + self.b2)
        x = self.norm(residual + x)
        x = x.unsqueeze(1).repeat(1, self.n_dims, 1, 1)  # [K, N, B, hidden]
        q = x @ self.w_heads + self.b_heads  # [K, N, B, bins]
        return q.transpose(1, 2).transpose(0, 1)


class ReferenceAgent:
    """The reference update (above) at the bench row's sizes, with its own seeded weights."""

    def __init__(self, obs_dim: int, n_dims: int, bins: int, *, ensemble: int, hidden: int, lr: float, tau: float,
                 grad_clip: float, regulariser_beta: float | None = None, seed: int = 0):
        torch.manual_seed(seed)
        self.critic = ReferenceCritic(obs_dim, n_dims, bins, ensemble, hidden)
        self.critic_target = ReferenceCritic(obs_dim, n_dims, bins, ensemble, hidden)
        self.critic_target.load_state_dict(self.critic.state_dict())
        self.optimiser = torch.optim.Adam(self.critic.parameters(), lr=lr)
        self.tau, self.grad_clip, self.beta, self.ensemble = tau, grad_clip, regulariser_beta, ensemble

    def to(self, device: torch.device) -> "ReferenceAgent":
        self.critic.to(device)
        self.critic_target.to(device)
        return self

    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, float]:
        obs, action, reward, discount, next_obs = (batch[k] for k in ("obs", "action", "reward", "discount",
                                                                     "next_obs"))
        B, K = obs.shape[0], self.ensemble
        actions = action.view(B, 1, -1).repeat(1, K, 1)  # [B, K, N]
        rewards, discounts = reward.view(B, 1).repeat(1, K), discount.view(B, 1).repeat(1, K)
        q = self.critic(obs)
        selected = q.gather(-1, actions.unsqueeze(-1)).squeeze(-1)  # [B, K, N]
        q_value = selected.mean(-1)
        with torch.no_grad():
            next_q = self.critic_target(next_obs)
            targets = rewards + discounts * next_q.mean(1).max(-1)[0].mean(-1, keepdim=True).repeat(1, K)
        loss = F.huber_loss(q_value, targets)
        if self.beta is not None:
            with torch.no_grad():
                target_selected = self.critic_target(obs).gather(-1, actions.unsqueeze(-1)).squeeze(-1)
                weight = 1.0 - torch.exp(-(targets.unsqueeze(-1) - selected).abs())
            loss = loss + self.beta * (weight * (selected - target_selected) ** 2).mean()
        self.optimiser.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(self.critic.parameters(), self.grad_clip)
        self.optimiser.step()
        for param, target_param in zip(self.critic.parameters(), self.critic_target.parameters()):
            target_param.data.copy_(self.tau * param.data + (1 - self.tau) * target_param.data)
        return {"loss": loss.item(), "q_value": q_value.mean().item()}
