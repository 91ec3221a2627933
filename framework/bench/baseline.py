"""The straightforward implementation of the update, the benchmark's baseline.

The same losses as `framework.agents.template.Agent.update`, written the obvious way:
- the critic is a Python list of `nn.Sequential` MLPs (`nn.Linear`, `nn.LayerNorm`, `nn.ReLU`):
  one per ensemble member for the `shared` backbone, one per (member, dimension) for
  `per_dimension`, and for `torso_heads` one torso per member plus, per (member, dimension),
  a context `nn.Linear` and an output `nn.Linear`; Q[K, B, N, bins] is built by looping over
  members and dimensions and stacking;
- plain `torch.optim.Adam` over all those parameters, `clip_grad_norm_`, and a Python loop over
  parameter pairs for the Polyak update;
- the actor is the same plain MLP (`FactorisedActor`) as the batched agent's: only the critic
  side is looped.

`BaselineAgent.from_agent(agent)` copies the batched agent's weights (critic, target critic,
actor) into these modules, so the two compute the same numbers on the same batch;
`check_agreement` verifies that before anything is timed.
"""
from __future__ import annotations

import copy
import math

import torch
import torch.nn.functional as F
from torch import nn

from framework.nets import EnsembleInputLinear, EnsembleLayerNorm, EnsembleLinear, EnsembleMLP


class BaselineMismatch(RuntimeError):
    """The baseline's losses differ from the batched agent's on the same weights and batch."""


def sequential_from_member(mlp: EnsembleMLP, member: int) -> nn.Sequential:
    """Member `member` of a batched EnsembleMLP as an ordinary nn.Sequential with the same weights."""
    layers: list[nn.Module] = []
    for block in mlp.net:
        if isinstance(block, (EnsembleLinear, EnsembleInputLinear)):  # an input layer's parts stacked, masked
            with torch.no_grad():
                rows = block.member_rows(member)
                linear = nn.Linear(*rows.shape, device=rows.device, dtype=rows.dtype)
                linear.weight.copy_(rows.T)
                linear.bias.copy_(block.bias[member, 0])
            layers.append(linear)
        elif isinstance(block, EnsembleLayerNorm):
            features = block.weight.shape[-1]
            norm = nn.LayerNorm(features, eps=block.eps, device=block.weight.device, dtype=block.weight.dtype)
            with torch.no_grad():
                norm.weight.copy_(block.weight[member, 0])
                norm.bias.copy_(block.bias[member, 0])
            layers.append(norm)
        elif isinstance(block, nn.ReLU):
            layers.append(nn.ReLU())
        else:
            raise TypeError(f"baseline: unexpected block {type(block).__name__} in EnsembleMLP")
    return nn.Sequential(*layers)


def heads_from_member(critic, member: int) -> tuple[nn.ModuleList, nn.ModuleList]:
    """Member `member`'s heads of a torso_heads critic as plain modules: per dimension the
    nn.Linear from its masked actions to its hidden units (no bias: the torso's output layer
    holds it) and its output nn.Linear."""
    h, heads = critic.head_hidden, critic.heads
    contexts, outs = nn.ModuleList(), nn.ModuleList()
    with torch.no_grad():
        context_rows = critic.head_context.member_rows(member)  # [N, N*h], the mask applied
        for i in range(critic.n_dims):
            rows = context_rows[:, i * h:(i + 1) * h]  # head i's columns
            context = nn.Linear(*rows.shape, bias=False, device=rows.device, dtype=rows.dtype)
            context.weight.copy_(rows.T)
            out = nn.Linear(h, heads.out_features, device=rows.device, dtype=rows.dtype)
            out.weight.copy_(heads.weight[member, i].T)
            out.bias.copy_(heads.bias[member, 0, i * heads.out_features:(i + 1) * heads.out_features])
            contexts.append(context)
            outs.append(out)
    return contexts, outs


class BaselineCritic(nn.Module):
    """Q[K, B, N, bins] from loops over nn.Sequential members (and dimensions)."""

    def __init__(self, critic):
        super().__init__()
        if critic.context is not None:
            raise NotImplementedError("baseline: only fixed-mask strategies (no learned context) are implemented")
        K, N = critic.ensemble, critic.n_dims
        self.backbone, self.ensemble, self.n_dims, self.bins = critic.backbone, K, N, critic.bins
        self.register_buffer("mask", critic.mask.clone())
        self.register_buffer("mask_values", critic.mask.float())
        self.needs_actions = bool(critic.mask.any())
        if self.backbone == "shared":
            self.columns = critic.context_columns.tolist()
            self.members = nn.ModuleList(sequential_from_member(critic.net, k) for k in range(K))
        elif self.backbone == "per_dimension":
            self.members = nn.ModuleList(
                nn.ModuleList(sequential_from_member(critic.net, k * N + i) for i in range(N)) for k in range(K))
        elif self.backbone == "torso_heads":
            self.head_hidden = critic.head_hidden
            self.torsos = nn.ModuleList(sequential_from_member(critic.torso, k) for k in range(K))
            heads = [heads_from_member(critic, k) for k in range(K)]
            self.head_contexts = nn.ModuleList(contexts for contexts, _ in heads)
            self.heads = nn.ModuleList(outs for _, outs in heads)
        else:
            raise ValueError(f"baseline: unknown backbone {self.backbone}")

    def forward(self, obs: torch.Tensor, action_values: torch.Tensor | None = None) -> torch.Tensor:
        B, N = obs.shape[0], self.n_dims
        if self.backbone == "shared":
            x = obs
            if self.columns:
                x = torch.cat([obs, action_values[:, self.columns]], dim=-1)
            return torch.stack([member(x).view(B, N, self.bins) for member in self.members])
        if action_values is None:
            action_values = obs.new_zeros(B, N)
        # Dimension i's context: the actions of its conditioning set, the others set to zero.
        contexts = [action_values * self.mask_values[i] for i in range(N)]
        q_members = []
        for k in range(self.ensemble):
            if self.backbone == "per_dimension":
                q_dims = [self.members[k][i](torch.cat([obs, contexts[i]], dim=-1)) for i in range(N)]
            else:
                state_part = self.torsos[k](obs).view(B, N, self.head_hidden)
                q_dims = [self.heads[k][i](torch.relu(state_part[:, i] + self.head_contexts[k][i](contexts[i])))
                          for i in range(N)]
            q_members.append(torch.stack(q_dims, dim=1))  # [B, N, bins]
        return torch.stack(q_members)  # [K, B, N, bins]


class BaselineAgent:
    """The update of `framework.agents.template.Agent`, written with loops and per-network modules."""

    def __init__(self, cfg, agent):
        self.cfg, self.device = cfg, agent.device
        self.n_dims, self.bins = agent.n_dims, agent.bins
        self.bin_values = agent.bin_values.clone()
        self.critic = BaselineCritic(agent.critic)
        self.critic_target = BaselineCritic(agent.critic_target).requires_grad_(False)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=cfg.critic.lr)
        self.rule = cfg.actor.rule
        self.actor = self.actor_opt = None
        if agent.actor is not None:
            self.actor = copy.deepcopy(agent.actor)
            self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.actor.lr)
        self.extra = list(cfg.extra_losses)
        unknown = set(self.extra) - {"revalued"}
        if agent.actor is not None and agent.actor.autoregressive:
            raise NotImplementedError("baseline: the autoregressive actor is not implemented")
        if unknown or self.rule not in ("none", "imitation", "gumbel"):
            raise NotImplementedError(f"baseline: rule {self.rule} / extra losses {sorted(unknown)} not implemented")
        self.loss_mode = cfg.critic.loss_mode
        self.rounds = int(cfg.actor.get("best_response_rounds", 2))
        self.updates = 0

    @classmethod
    def from_agent(cls, agent) -> "BaselineAgent":
        return cls(agent.cfg, agent)

    def values_of(self, action: torch.Tensor) -> torch.Tensor:
        """Bin indices [B, N] -> their continuous values [B, N]."""
        columns = [self.bin_values[i][action[:, i]] for i in range(self.n_dims)]
        return torch.stack(columns, dim=1)

    def greedy(self, critic: BaselineCritic, obs: torch.Tensor) -> torch.Tensor:
        """Greedy bins on the ensemble mean; best responses when the critic conditions on actions."""
        if not critic.needs_actions:
            return critic(obs).mean(0).argmax(-1)
        action = critic(obs, torch.zeros(obs.shape[0], self.n_dims, device=obs.device)).mean(0).argmax(-1)
        for _ in range(self.rounds):
            action = critic(obs, self.values_of(action)).mean(0).argmax(-1)
        return action

    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, float]:
        b = {k: v.to(self.device) for k, v in batch.items()}
        obs, action, reward, discount, next_obs = b["obs"], b["action"], b["reward"], b["discount"], b["next_obs"]
        critic, target = self.critic, self.critic_target

        with torch.no_grad():
            next_values_in = None
            if target.needs_actions:
                if self.actor is None:
                    next_values_in = self.values_of(self.greedy(target, next_obs))
                else:
                    next_values_in = self.values_of(self.actor.sample(next_obs))
            next_max = target(next_obs, next_values_in).mean(0).max(-1).values  # [B, N]
            if self.loss_mode == "joint":
                joint_y = reward + discount * next_max.mean(-1)
                y = joint_y.unsqueeze(-1).expand(-1, self.n_dims)
            else:
                y = reward.unsqueeze(-1) + discount.unsqueeze(-1) * next_max

        values = self.values_of(action)
        q = critic(obs, values if critic.needs_actions else None)
        # Q of the taken bin, member by member.
        q_taken = torch.stack([q[k].gather(-1, action.unsqueeze(-1)).squeeze(-1) for k in range(q.shape[0])])
        if self.loss_mode == "joint":
            td_loss = torch.stack([F.huber_loss(q_taken[k].mean(-1), joint_y) for k in range(q.shape[0])]).mean()
        else:
            td_loss = torch.stack([F.huber_loss(q_taken[k], y) for k in range(q.shape[0])]).mean()
        critic_loss = td_loss
        diagnostics = {}
        if "revalued" in self.extra:
            with torch.no_grad():
                tq = target(obs, values)
                target_taken = torch.stack([tq[k].gather(-1, action.unsqueeze(-1)).squeeze(-1)
                                            for k in range(tq.shape[0])])
                weight = 1.0 - torch.exp(-(y - q_taken).abs())
            reg = self.cfg.revalued.beta * (weight * (q_taken - target_taken) ** 2).mean()
            critic_loss = critic_loss + reg
            diagnostics["revalued_loss"] = reg.detach()

        self.critic_opt.zero_grad()
        critic_loss.backward()
        if self.cfg.critic.grad_clip:
            torch.nn.utils.clip_grad_norm_(critic.parameters(), self.cfg.critic.grad_clip)
        self.critic_opt.step()

        self.updates += 1
        actor_loss = None
        if self.actor is not None and self.updates % self.cfg.actor_freq == 0:
            if self.rule == "imitation":
                with torch.no_grad():
                    greedy = self.cfg.actor.get("label_others", "sample") == "greedy"
                    others = self.actor(obs).argmax(-1) if greedy else self.actor.sample(obs)
                    q_mean = critic(obs, self.values_of(others) if critic.needs_actions else None).mean(0)
                    tau = float(self.cfg.actor.imitation_tau)
                    labels = q_mean.argmax(-1) if tau == 0 else (q_mean / tau).softmax(-1)
                logits = self.actor(obs)
                actor_loss = F.cross_entropy(logits.flatten(0, 1), labels.flatten(0, 1))
                steered = labels if tau == 0 else labels.argmax(-1)
            else:  # gumbel
                logits = self.actor(obs)
                soft = F.gumbel_softmax(logits, tau=float(self.cfg.actor.gumbel_temperature), hard=False)
                for p in critic.parameters():
                    p.requires_grad_(False)
                expected = (soft * self.bin_values).sum(-1)
                q_soft = critic(obs, expected if critic.needs_actions else None)
                actor_loss = -(soft * q_soft).sum((-1, -2)).mean()
                for p in critic.parameters():
                    p.requires_grad_(True)
                steered = q_soft.detach().mean(0).argmax(-1)  # the critics' best response to the sample
            # The template's fidelity diagnostics: the actor's entropy per dimension, and how often its
            # argmax already picks the bins its rule steers it to.
            with torch.no_grad():
                diagnostics["actor_entropy"] = -(logits.softmax(-1) * logits.log_softmax(-1)).sum(-1).mean()
                diagnostics["actor_agreement"] = (logits.argmax(-1) == steered).float().mean()
            self.actor_opt.zero_grad()
            actor_loss.backward()
            self.actor_opt.step()

        tau = self.cfg.critic.tau
        with torch.no_grad():
            for p_target, p in zip(target.parameters(), critic.parameters()):
                p_target.mul_(1.0 - tau).add_(p, alpha=tau)

        out = {"critic_loss": critic_loss.item(), "td_loss": td_loss.item(), "q_mean": q_taken.detach().mean().item()}
        out.update({k: v.item() for k, v in diagnostics.items()})
        if actor_loss is not None:
            out["actor_loss"] = actor_loss.item()
        return out


def check_agreement(agent, baseline: BaselineAgent, batches, seed: int = 0, rtol: float = 1e-4) -> dict:
    """Run both updates on the same batches with the same random draws; raise BaselineMismatch if
    any loss differs by more than `rtol` relative. One batch per update; give at least
    `actor_freq` batches so the actor loss is compared too. Both agents are updated in place.

    Returns {"losses": {name: [batched, baseline] per update}, "max_rel_diff": float}.
    """
    losses: dict[str, list] = {}
    worst = 0.0
    for u, batch in enumerate(batches):
        torch.manual_seed(seed + u)
        got = agent.update(batch)
        torch.manual_seed(seed + u)
        ref = baseline.update(batch)
        if set(got) != set(ref):
            raise BaselineMismatch(f"update {u}: batched reports {sorted(got)}, baseline {sorted(ref)}")
        for name, value in got.items():
            other = ref[name]
            rel = abs(value - other) / max(abs(value), abs(other), 1e-6)
            if not math.isfinite(rel):
                rel = math.inf
            losses.setdefault(name, []).append([value, other])
            worst = max(worst, rel)
            if rel > rtol:
                raise BaselineMismatch(f"update {u}: {name} is {value:.8g} batched but {other:.8g} in the baseline "
                                       f"(relative difference {rel:.2e} > {rtol:g})")
    return {"losses": losses, "max_rel_diff": worst}
