"""`agent=actor_only`: the factorised actor and no critic, trained by its actor-side loss terms alone.

This is BC (algo=bc: extra_losses=[bc], bc.weight=1): L = mean_{batch, i} CE(pi_i(.|s), a_D,i), one
actor step per update. It acts greedily on the actor (argmax per dimension); `strategy`, the critic
keys and `actor.rule` do not apply to it (the config check asks for actor.rule=none).
"""
from __future__ import annotations

import numpy as np
import torch

from framework.actor import build_actor, with_epsilon_noise
from framework.agents.diagnostics import scalar_diagnostics
from framework.interfaces import UpdateContext
from framework.nets import adam, autocast
from framework.registry import AGENTS, EXTRA_LOSSES


@AGENTS.register("actor_only")
class ActorOnlyAgent:
    action_space = "discrete"
    offline = True

    def __init__(self, cfg, obs_dim: int, bin_values: np.ndarray, conditioning, device: torch.device,
                 structure=None):
        self.cfg, self.device, self.obs_dim = cfg, device, obs_dim
        self.n_dims, self.bins = bin_values.shape
        self.bin_values = torch.tensor(np.asarray(bin_values), dtype=torch.float32, device=device)  # [N, bins]
        a = cfg.actor
        self.actor = build_actor(a, obs_dim, self.n_dims, self.bins, structure).to(device)  # factorised (config check)
        self.actor_opt = adam(self.actor.parameters(), a.lr)
        self.extra_losses = [EXTRA_LOSSES.get(name)(cfg, self) for name in cfg.extra_losses]
        self.updates = 0

    @torch.inference_mode()
    def act(self, obs: np.ndarray, epsilon: float = 0.0, rng: np.random.Generator | None = None,
            evaluate: bool = False) -> np.ndarray:
        """`evaluate`: argmax per dimension; otherwise a sample with each dimension uniformly random w.p. epsilon."""
        obs_t = torch.as_tensor(obs, device=self.device).unsqueeze(0)
        if evaluate:
            return self.actor.greedy(obs_t)[0].cpu().numpy()
        return with_epsilon_noise(self.actor.sample(obs_t)[0].cpu().numpy(), epsilon, rng, self.bins)

    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, float]:
        b = {k: v.to(self.device, non_blocking=True) for k, v in batch.items()}
        action_values = self.bin_values.gather(1, b["action"].T).T
        with autocast(self.device, self.cfg.precision):
            ctx = UpdateContext(b, action_values, q=None, q_taken=None, per_dimension_targets=None,
                                logits=self.actor(b["obs"]))
            terms = [term(ctx) for term in self.extra_losses]
            actor_loss = sum(terms[1:], terms[0])
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.actor_opt.step()
        self.updates += 1
        values = {"actor_loss": actor_loss} | {f"{t.name}_loss": e for t, e in zip(self.extra_losses, terms)}
        return scalar_diagnostics(values, self.updates)

    def state_dict(self) -> dict:
        return {"actor": self.actor.state_dict(), "actor_opt": self.actor_opt.state_dict(), "updates": self.updates}

    def load_state_dict(self, state: dict) -> None:
        self.actor.load_state_dict(state["actor"])
        self.actor_opt.load_state_dict(state["actor_opt"])
        self.updates = state["updates"]
