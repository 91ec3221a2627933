"""Algorithm 1: one update from one batch, written once for every configuration.

Shapes: K ensemble members, B batch, N action dimensions, `bins` choices per dimension.
The pieces come from the config: the conditioning mask M (strategy), the actor-update rule,
the loss mode over dimensions and the extra loss terms (each adds to the critic or the actor loss;
framework/interfaces.py). The same update learns online and offline: offline, the batch's actions
are the dataset's.
"""
from __future__ import annotations

import copy
from dataclasses import dataclass, replace

import numpy as np
import torch
import torch.nn.functional as F
from torch.profiler import record_function

import framework.losses  # noqa: F401  (registers the loss terms)
import framework.rules  # noqa: F401  (registers the actor-update rules)
from framework.actor import build_actor, with_epsilon_noise
from framework.agents.diagnostics import scalar_diagnostics
from framework.critic import Critic
from framework.interfaces import AdaptiveConditioning, UpdateContext
from framework.keys import key, one_of, piece_keys
from framework.nets import adam, autocast, compile_modules
from framework.registry import ACTOR_RULES, AGENTS, EXTRA_LOSSES
from framework.resolution import growing_resolution
from framework.rules.greedy import CriticGreedy, critic_greedy

LOSS_MODES = ("joint", "per_dimension")


@piece_keys("critic")
@dataclass
class LossModeKeys:
    loss_mode: str = key("joint", one_of(*LOSS_MODES))  # joint: Huber on mean_i TD (DecQN) | per_dimension (Algorithm 1)


def actor_diagnostics(logits: torch.Tensor, steered_bins: torch.Tensor | None) -> dict[str, torch.Tensor]:
    """The actor's mean entropy per dimension and, where the rule steers it towards bins, the fraction
    of dimensions whose argmax already agrees with them."""
    out = {"actor_entropy": torch.special.entr(logits.softmax(-1)).sum(-1).mean()}  # entr(0) = 0
    if steered_bins is not None:
        out["actor_agreement"] = (logits.argmax(-1) == steered_bins).float().mean()
    return out


@AGENTS.register("template")
class Agent:
    action_space = "discrete"

    def __init__(self, cfg, obs_dim: int, bin_values: np.ndarray, conditioning, device: torch.device,
                 structure=None):
        """`conditioning`: the strategy's boolean mask [N, N], learned context module, or adaptive
        conditioning (its mask revised during training: `revise_conditioning`). `structure`: the env's
        (framework.envs.EnvStructure), which an autoregressive actor's `actor.order=kinematic` reads."""
        self.cfg, self.device, self.obs_dim = cfg, device, obs_dim
        self.n_dims, self.bins = bin_values.shape
        self.bin_values = torch.tensor(np.asarray(bin_values), dtype=torch.float32, device=device)  # [N, bins]
        c = cfg.critic
        self.conditioning = conditioning if isinstance(conditioning, AdaptiveConditioning) else None
        if self.conditioning is not None:
            conditioning = self.conditioning.mask
        self.critic = Critic(obs_dim, self.n_dims, self.bins, conditioning, ensemble=c.ensemble, hidden=c.hidden,
                             layers=c.layers, layer_norm=c.layer_norm, backbone=c.backbone,
                             head_hidden=c.head_hidden).to(device)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        rule_class = ACTOR_RULES.get(cfg.actor.rule)
        self.actor = self.actor_opt = None
        if rule_class.has_actor:
            a = cfg.actor
            self.actor = build_actor(a, obs_dim, self.n_dims, self.bins, structure).to(device)
            self.actor_opt = adam(self.actor.parameters(), a.lr)
        # Loss terms before the rule: a rule may read a term's network (IQL's V(s)).
        self.extra_losses = [EXTRA_LOSSES.get(name)(cfg, self) for name in cfg.extra_losses]
        self.critic_terms = [t for t in self.extra_losses if t.adds_to == "critic"]
        self.actor_terms = [t for t in self.extra_losses if t.adds_to == "actor"]
        self.term_modules = {t.name: t.module for t in self.extra_losses if getattr(t, "module", None) is not None}
        # The critic's optimiser also steps the critic-side terms' networks (same Adam, critic.lr).
        self.critic_params = list(self.critic.parameters())
        for t in self.critic_terms:
            if t.name in self.term_modules:
                self.critic_params += list(self.term_modules[t.name].parameters())
        self.critic_opt = adam(self.critic_params, c.lr)
        self.rule = rule_class(cfg, self)
        self.greedy = CriticGreedy(cfg, self, self.critic)  # the critic's greedy joint action (rules/greedy.py)
        self.loss_mode = c.loss_mode
        if cfg.compile is True:  # compile=auto: the training run decides (framework.nets.precision.run_compile)
            self.compile()
        self._polyak_pairs = (list(self.critic_target.parameters()), list(self.critic.parameters()))
        self.updates = 0
        # A growing grid (resolution.levels): its level's mask in every network's outputs; None: fixed grid.
        self.resolution = growing_resolution(cfg, self.bins)
        self.active_bins: torch.Tensor | None = None  # bool [bins] on the device, the loss terms' (UpdateContext)
        self._install_level()

    def compile(self) -> None:
        """torch.compile the critic, target critic and actor in place (framework.nets.precision)."""
        compile_modules(self.critic, self.critic_target, self.actor)

    def autocast(self):
        """bf16 autocast for `precision=bf16`, else a no-op (see framework.nets.precision)."""
        return autocast(self.device, self.cfg.precision)

    def action_values(self, action: torch.Tensor) -> torch.Tensor:
        """Bin indices [B, N] -> continuous values [B, N] (what the critics condition on)."""
        return self.bin_values.gather(1, action.T).T

    # -- acting ----------------------------------------------------------------------------------
    @torch.inference_mode()
    def act(self, obs: np.ndarray, epsilon: float = 0.0, rng: np.random.Generator | None = None,
            evaluate: bool = False) -> np.ndarray:
        """`evaluate`: the greedy action. Otherwise the rule's behaviour action (a sample from the
        actor, or the greedy one without an actor) where each dimension independently takes a
        uniformly random bin with probability epsilon, drawn from `rng` (epsilon=0: no noise, but
        still the behaviour action: a training epsilon of 0 is not evaluation)."""
        obs_t = torch.as_tensor(obs, device=self.device).unsqueeze(0)
        if evaluate:
            return self.rule.greedy_actions(obs_t)[0].cpu().numpy()
        return with_epsilon_noise(self.rule.behaviour_actions(obs_t)[0].cpu().numpy(), epsilon, rng, self.bins,
                                  self.resolution)

    @torch.inference_mode()
    def act_critic_greedy(self, obs: np.ndarray) -> np.ndarray:
        """Greedy on the critic alone (its greedy joint action, as actor.rule=none acts), for an agent with
        an actor: evaluating both shows how far the actor lags its critic."""
        obs_t = torch.as_tensor(obs, device=self.device).unsqueeze(0)
        return critic_greedy(self, obs_t)[0].cpu().numpy()

    @torch.inference_mode()
    def action_probabilities(self, obs: np.ndarray) -> np.ndarray | None:
        """The actor's marginal pi_i(b | s) at one observation, [N, bins] (None without an actor): what a
        figure of the policy's path reads after an evaluation. An autoregressive actor's marginals
        come from its joint probabilities (`joint_action_probabilities`, enumerated)."""
        if self.actor is None:
            return None
        obs_t = torch.as_tensor(obs, device=self.device).unsqueeze(0)
        if not self.actor.autoregressive:
            return self.actor(obs_t)[0].softmax(-1).cpu().numpy()
        joint = self.actor.joint_probabilities(obs_t)  # [bins] * N
        # each dimension's axis first, the others summed (an empty list of axes would sum them all at N=1)
        marginals = [joint.movedim(i, 0).reshape(self.bins, -1).sum(-1) for i in range(self.n_dims)]
        return torch.stack(marginals).cpu().numpy()

    @torch.inference_mode()
    def joint_action_probabilities(self, obs: np.ndarray) -> np.ndarray | None:
        """The actor's pi(a | s) of every joint action at one observation, [bins] * N with axis i = a_i
        (None without an actor), by enumeration: for small N (framework.actor.JOINT_LIMIT)."""
        if self.actor is None:
            return None
        return self.actor.joint_probabilities(torch.as_tensor(obs, device=self.device).unsqueeze(0)).cpu().numpy()

    @torch.inference_mode()
    def q_of(self, obs: np.ndarray, action: np.ndarray) -> np.ndarray:
        """The ensemble-mean value of taking bin indices `action` [B, N] at `obs` [B, obs_dim]: [B, 1],
        the joint Q = mean_i Q_i, under the joint loss; [B, N], each dimension's Q_i (each a full Q),
        under the per-dimension loss (framework/value_accuracy.py)."""
        obs_t = torch.as_tensor(np.asarray(obs, dtype=np.float32), device=self.device)
        action_t = torch.as_tensor(np.asarray(action), dtype=torch.long, device=self.device)
        with self.autocast():
            q = self.critic(obs_t, self.action_values(action_t) if self.critic.needs_actions else None)
        q_taken = q.float().mean(0).gather(-1, action_t.unsqueeze(-1)).squeeze(-1)  # [B, N]
        if self.loss_mode == "joint":
            q_taken = q_taken.mean(-1, keepdim=True)
        return q_taken.cpu().numpy()

    # -- learning --------------------------------------------------------------------------------
    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, float]:
        b = {k: v.to(self.device, non_blocking=True) for k, v in batch.items()}
        obs, action, reward, discount, next_obs = b["obs"], b["action"], b["reward"], b["discount"], b["next_obs"]
        K = self.critic.ensemble

        # Targets: y_i = R^(n) + gamma^n * max_{a_i} Qbar_i(s_n, a'_{C_i})[a_i], Qbar the
        # ensemble-mean target critic and a' the next actions the rule picks at s_n (the rule's
        # next_values; IQL's is V(s_n) instead of the max).
        # `discount` already holds gamma^m (m <= n) or 0 at a termination.
        # (record_function names the phases for `python -m framework.bench --profile`.)
        with record_function("targets"), torch.no_grad(), self.autocast():
            next_values = self.rule.next_values(next_obs)  # [B, N]
            if self.loss_mode == "joint":  # DecQN eq. 1-2: Q(s, a) = mean_i U_i(s, a_i)
                joint_targets = reward + discount * next_values.mean(-1)  # [B]
                per_dimension_targets = joint_targets.unsqueeze(-1).expand(-1, self.n_dims)
            else:  # Algorithm 1: every dimension regresses on the shared reward
                per_dimension_targets = reward.unsqueeze(-1) + discount.unsqueeze(-1) * next_values

        # Critic: Huber on the TD error, of the mean over dimensions (joint) or of each dimension,
        # plus the critic-side loss terms (REValueD's regulariser, CQL's penalty, IQL's expectile V).
        action_values = self.action_values(action)
        with record_function("critic_loss"), self.autocast():
            q = self.critic(obs, action_values if self.critic.needs_actions else None)  # [K, B, N, bins]
            q_taken = q.gather(-1, action.expand(K, -1, -1).unsqueeze(-1)).squeeze(-1)  # [K, B, N]
            if self.loss_mode == "joint":
                td_loss = F.huber_loss(q_taken.mean(-1), joint_targets.expand(K, -1))
            else:
                td_loss = F.huber_loss(q_taken, per_dimension_targets.expand(K, -1, -1))
            ctx = UpdateContext(b, action_values, q, q_taken, per_dimension_targets, active_bins=self.active_bins)
            extra = [term(ctx) for term in self.critic_terms]
            critic_loss = td_loss + sum(extra) if extra else td_loss

        with record_function("critic_step"):
            self.critic_opt.zero_grad(set_to_none=True)
            critic_loss.backward()
            if self.cfg.critic.grad_clip:
                torch.nn.utils.clip_grad_norm_(self.critic_params, self.cfg.critic.grad_clip)
            self.critic_opt.step()

        # Actor: every `actor_freq` critic updates, with the loss its rule defines plus the actor-side
        # terms (BC's lambda * CE(pi, a_D)); they see this update's Q as it was before the critic step.
        actor_loss, actor_extra = None, []
        self.updates += 1
        if self.actor is not None and self.updates % self.cfg.actor_freq == 0:
            with record_function("actor"):
                with self.autocast():
                    # logits [B, N, bins]: an autoregressive actor's conditioned on the action the rule drew
                    logits, actor_loss = self.rule.actor_logits_and_loss(obs)
                    diagnostics = actor_diagnostics(logits.detach(), getattr(self.rule, "steered_bins", None))
                    actor_ctx = replace(ctx, q=q.detach(), q_taken=q_taken.detach(), logits=logits)
                    actor_extra = [term(actor_ctx) for term in self.actor_terms]
                    actor_loss = actor_loss + sum(actor_extra) if actor_extra else actor_loss
                self.actor_opt.zero_grad(set_to_none=True)
                actor_loss.backward()
                self.actor_opt.step()

        # Polyak averaging of the target critic: theta' <- (1 - tau) theta' + tau theta.
        with record_function("polyak"), torch.no_grad():
            torch._foreach_lerp_(*self._polyak_pairs, self.cfg.critic.tau)

        values = {"critic_loss": critic_loss, "td_loss": td_loss, "q_mean": q_taken.mean()}
        values |= {f"{term.name}_loss": e for term, e in zip(self.critic_terms, extra)}
        values |= {f"{term.name}_loss": e for term, e in zip(self.actor_terms, actor_extra)}
        if actor_loss is not None:
            values |= {"actor_loss": actor_loss, **diagnostics}
        return scalar_diagnostics(values, self.updates)

    # -- adaptive conditioning sets ----------------------------------------------------------------
    def revise_conditioning(self, batch: dict[str, torch.Tensor], step: int) -> dict | None:
        """The adaptive strategy's selection at `step` on a replay batch; both critics then read its new
        sets. Returns the selection's record (the influence matrix and the sets) for the run's log, or
        None where the strategy only checked its ranking and kept the sets."""
        record = self.conditioning.select(self, batch, step)
        for critic in (self.critic, self.critic_target):
            critic.set_mask(self.conditioning.mask)
        return record

    # -- growing resolution ----------------------------------------------------------------------
    def _install_level(self) -> None:
        """The current level's active bins into the critics' and the actor's outputs (where the mask is
        applied, framework/resolution.py)."""
        if self.resolution is None:
            return
        self.active_bins = self.resolution.active_bins().to(self.device)
        for network in (self.critic, self.critic_target, self.actor):
            if network is not None:
                network.set_active_bins(self.active_bins)

    def grow_resolution(self, step: int) -> None:
        """The next level of the grid from `step` on; its new bins start from what the networks output there."""
        self.resolution.grow(step)
        self._install_level()

    # -- checkpointing ---------------------------------------------------------------------------
    def state_dict(self) -> dict:
        state = {"critic": self.critic.state_dict(), "critic_target": self.critic_target.state_dict(),
                 "critic_opt": self.critic_opt.state_dict(), "updates": self.updates}
        if self.actor is not None:
            state |= {"actor": self.actor.state_dict(), "actor_opt": self.actor_opt.state_dict()}
        if self.term_modules:
            state["terms"] = {name: m.state_dict() for name, m in self.term_modules.items()}
        if self.conditioning is not None:  # the masks themselves are the critics' buffers
            state["conditioning"] = self.conditioning.state_dict()
        if self.resolution is not None:
            state["resolution"] = self.resolution.state_dict()
        return state

    def load_state_dict(self, state: dict) -> None:
        self.critic.load_state_dict(state["critic"])
        self.critic_target.load_state_dict(state["critic_target"])
        self.critic_opt.load_state_dict(state["critic_opt"])
        self.updates = state["updates"]
        if self.actor is not None:
            self.actor.load_state_dict(state["actor"])
            self.actor_opt.load_state_dict(state["actor_opt"])
        for name, module in self.term_modules.items():
            module.load_state_dict(state["terms"][name])
        if self.conditioning is not None:
            self.conditioning.load_state_dict(state["conditioning"])
        if self.resolution is not None:
            self.resolution.load_state_dict(state["resolution"])
            self._install_level()
