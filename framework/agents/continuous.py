"""What TD3 and SAC share: the twin critics on [s, a], plain MLPs, soft updates, checkpoints.

Shapes: K critic members (2 for the twin critics), B batch, N action dimensions. Actions are
normalised to [-1, 1]^N; the env rescales them to its own bounds.
"""
from __future__ import annotations

import copy

import numpy as np
import torch
from torch import nn

from framework.agents.diagnostics import scalar_diagnostics
from framework.nets import EnsembleMLP, adam, frozen


class QEnsemble(nn.Module):
    """K independent critics Q_k(s, a), batched as one EnsembleMLP on [s, a]: -> [K, B]."""

    def __init__(self, obs_dim: int, n_dims: int, members: int, hidden: int, layers: int, layer_norm: bool):
        super().__init__()
        self.members = members
        self.net = EnsembleMLP(members, obs_dim + n_dims, 1, hidden, layers, layer_norm)

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return self.net(torch.cat([obs, action], dim=-1)).squeeze(-1)


class ContinuousAgent:
    """The agent interface the loop uses (`act`, `update`, `state_dict`, `load_state_dict`,
    `updates`) for box actions; subclasses build their actor and implement `act` and `update`.

    The critics regress on the target with a squared error, summed over the K members (each
    member's loss is its mean over the batch). `critic.grad_clip` (null in the presets) clips
    the critics' gradient norm when set.
    """

    action_space = "continuous"
    # attributes with a state_dict that the checkpoint holds; subclasses extend it
    checkpointed: tuple[str, ...] = ("critic", "critic_target", "critic_opt")

    def __init__(self, cfg, obs_dim: int, n_dims: int, device: torch.device):
        self.cfg, self.device, self.n_dims = cfg, device, n_dims
        c = cfg.critic
        self.critic = QEnsemble(obs_dim, n_dims, c.ensemble, c.hidden, c.layers, c.layer_norm).to(device)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.critic_opt = adam(self.critic.parameters(), c.lr)
        self.tau = c.tau
        self.updates = 0

    @staticmethod
    def polyak_pairs(target: nn.Module, online: nn.Module) -> tuple[list, list]:
        return list(target.parameters()), list(online.parameters())

    @torch.no_grad()
    def soft_update(self, pairs: tuple[list, list]) -> None:
        """theta' <- (1 - tau) theta' + tau theta."""
        torch._foreach_lerp_(*pairs, self.tau)

    def batch(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        return {k: v.to(self.device, non_blocking=True) for k, v in batch.items()}

    def critic_update(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict]:
        """Move the batch to the device, take one critic step towards `self.targets`, count the
        update; returns the observations (for the actor step) and the diagnostics so far."""
        b = self.batch(batch)
        critic_loss, q = self.critic_step(b["obs"], b["action"], self.targets(b["reward"], b["discount"], b["next_obs"]))
        self.updates += 1
        return b["obs"], {"critic_loss": critic_loss.detach(), "q_mean": q.detach().mean()}

    def critic_step(self, obs: torch.Tensor, action: torch.Tensor, targets: torch.Tensor) -> tuple:
        """One gradient step of the critics towards `targets` [B]; returns (loss, q [K, B])."""
        q = self.critic(obs, action)
        loss = (q - targets).pow(2).mean(-1).sum()
        self.critic_opt.zero_grad(set_to_none=True)
        loss.backward()
        if self.cfg.critic.grad_clip:
            torch.nn.utils.clip_grad_norm_(self.critic.parameters(), self.cfg.critic.grad_clip)
        self.critic_opt.step()
        return loss, q

    def actor_objective_q(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Q_k(s, a) [K, B] with the critics frozen, so the actor's loss moves only the actor."""
        with frozen(self.critic):
            return self.critic(obs, action)

    @torch.inference_mode()
    def q_of(self, obs: np.ndarray, action: np.ndarray) -> np.ndarray:
        """The critics' mean value of the actions `action` [B, N] (in [-1, 1]) at `obs` [B, obs_dim]:
        [B, 1] (framework/value_accuracy.py). SAC's critics hold soft values, so theirs include the
        entropy bonus that the return does not."""
        obs_t = torch.as_tensor(np.asarray(obs, dtype=np.float32), device=self.device)
        action_t = torch.as_tensor(np.asarray(action, dtype=np.float32), device=self.device)
        return self.critic(obs_t, action_t).mean(0).unsqueeze(-1).cpu().numpy()

    def diagnostics(self, values: dict[str, torch.Tensor]) -> dict[str, float]:
        """Scalars for the loop (one device sync); raises NonFiniteLoss on a non-finite loss."""
        return scalar_diagnostics(values, self.updates)

    # -- checkpointing ---------------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {name: getattr(self, name).state_dict() for name in self.checkpointed} | {"updates": self.updates}

    def load_state_dict(self, state: dict) -> None:
        for name in self.checkpointed:
            getattr(self, name).load_state_dict(state[name])
        self.updates = state["updates"]
