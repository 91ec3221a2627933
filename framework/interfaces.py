"""The contracts between the learner loop and its pieces, as typing.Protocol classes.

Each registry holds implementations of one of these (framework/registry.py); tests/test_interfaces.py
checks every registered piece against its protocol. Shapes: K members, B batch, N action dimensions,
`bins` choices per dimension.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal, Protocol, runtime_checkable

import numpy as np
import torch


@dataclass
class UpdateContext:
    """What a loss term sees of one update (the template builds one per update). `q` and `logits` come
    masked: a growing grid's inactive bins hold framework.resolution.MASKED, so a max, argmax, softmax
    or logsumexp over bins sees the active bins only, a weighted sum with softmax weights adds 0 for
    them, and a value read at the batch's actions reads an active bin. A mean, sum, square or norm over
    bins does not: take it over `ctx.active(ctx.q)` (the active bins alone; on a fixed grid every bin).
    framework/resolution.py says why."""
    batch: dict[str, torch.Tensor]
    """obs, action (the batch's, i.e. the dataset's offline), reward, discount, next_obs."""
    action_values: torch.Tensor
    """[B, N] the continuous values of batch["action"] (the critics' context)."""
    q: torch.Tensor | None
    """[K, B, N, bins] Q_i(s, a_{C_i}) of every member, with grad; None without a critic."""
    q_taken: torch.Tensor | None
    """[K, B, N] q at the batch's bins."""
    per_dimension_targets: torch.Tensor | None
    """[B, N] y_i (the joint target broadcast in joint mode)."""
    logits: torch.Tensor | None = None
    """[B, N, bins] the actor's logits at obs, with grad: set at the actor update."""
    active_bins: torch.Tensor | None = None
    """bool [bins]: a growing grid's active bins; None: every bin."""

    def active(self, values: torch.Tensor) -> torch.Tensor:
        """values [..., bins] (q, logits, or anything over bins) at the active bins only, [..., active]: safe
        to average, sum or square over bins. On a fixed grid `values` itself."""
        return values if self.active_bins is None else values[..., self.active_bins]

    @property
    def obs(self) -> torch.Tensor:
        """[B, obs_dim] the batch's observations."""
        return self.batch["obs"]

    @property
    def action(self) -> torch.Tensor:
        """[B, N] the batch's actions as bin indices."""
        return self.batch["action"]


@runtime_checkable
class Agent(Protocol):
    """What the loop and the sources use of an agent (registry AGENTS, root key `agent`).

    `action_space` ("discrete" or "continuous") is the action space it acts in; `offline = True`
    marks an agent that learns from a fixed dataset only."""
    action_space: str
    """"discrete" or "continuous"."""
    updates: int
    """Gradient updates so far."""

    def act(self, obs: np.ndarray, epsilon: float = 0.0, rng: np.random.Generator | None = None,
            evaluate: bool = False) -> np.ndarray:
        """The action for one observation (bins [N]; a continuous agent's values): the greedy one where
        `evaluate`, else the behaviour action with the exploration noise `epsilon` sets, drawn from `rng`."""

    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, float]:
        """One gradient update from `batch`; returns its scalar diagnostics (train.jsonl's columns)."""

    def state_dict(self) -> dict:
        """Everything a checkpoint needs to continue: networks, optimisers, counters."""

    def load_state_dict(self, state: dict) -> None:
        """Restore what `state_dict` returned."""


@runtime_checkable
class ActorRule(Protocol):
    """How the template's actor learns and how next actions are picked for targets (registry
    ACTOR_RULES, key `actor.rule`); built as `rule_class(cfg, agent)`. `has_actor` says whether
    the agent builds an actor for it; a rule with one also defines `actor_logits_and_loss(obs) ->
    (logits, scalar)`, the actor's logits and the loss of each actor update (ActorRule's forms them
    from `actor_loss(obs, logits)`; an autoregressive actor's logits are conditioned on the actions
    the rule draws, framework/actor.py)."""
    has_actor: bool
    """Whether the agent builds an actor (`actor.kind`) for this rule."""

    def greedy_actions(self, obs: torch.Tensor) -> torch.Tensor:
        """[B, obs_dim] -> [B, N] the greedy bins (evaluation)."""

    def behaviour_actions(self, obs: torch.Tensor) -> torch.Tensor:
        """[B, obs_dim] -> [B, N] bins: what exploration adds its noise to."""

    def next_values(self, next_obs: torch.Tensor) -> torch.Tensor:
        """[B, N] what each target y_i bootstraps from at `next_obs`."""

    def next_action_values(self, next_obs: torch.Tensor) -> torch.Tensor | None:
        """The next actions a' as values [B, N] (the target critics' context), or None where unused."""


@runtime_checkable
class LossTerm(Protocol):
    """An extra loss term (registry EXTRA_LOSSES, listed in `extra_losses`); built as
    `term_class(cfg, agent)`, called once per update as `term(ctx) -> scalar`.

    `adds_to` "critic": summed into the critic loss, formed with the critic update; "actor": summed
    into the actor loss at each actor update. Its diagnostic is `<name>_loss`. A term that learns a
    network of its own (IQL's V(s)) exposes it as `module`: stepped with the side the term adds to
    and saved in the agent's checkpoint. `offline = True`: it needs a dataset (`dataset=`)."""
    name: str
    """The name it is registered and listed under (`extra_losses`)."""
    adds_to: Literal["critic", "actor"]
    """Which loss it is summed into."""

    def __call__(self, ctx: UpdateContext) -> torch.Tensor:
        """The term's scalar loss for one update, from what the update's
        [UpdateContext][framework.interfaces.UpdateContext] holds."""


@runtime_checkable
class Source(Protocol):
    """Where the loop's batches come from (framework/sources.py: online; framework/datasets: a dataset).

    A step is what `total_steps`, `eval_every`, `log_every` and `checkpoint_every` count: one env
    step online, one gradient step offline."""
    updates_per_step: float
    """Gradient updates per step on average."""
    episodes: int
    """Env episodes finished (0 offline)."""

    def advance(self, step: int) -> bool:
        """Take one step; True where a checkpoint now resumes exactly."""

    def can_update(self, step: int) -> bool:
        """Whether updates may run after this step."""

    def sample(self, batch_size: int) -> dict[str, torch.Tensor]:
        """A batch: obs, action, reward, discount, next_obs."""

    def log_row(self, step: int) -> dict:
        """Extra train.jsonl columns."""

    def eval_obs(self, obs: np.ndarray) -> np.ndarray:
        """An evaluation observation as the agent learnt them (offline: normalised like the dataset's)."""

    def eval_columns(self, returns: np.ndarray) -> dict:
        """Extra metrics.csv columns of an evaluation (offline: `normalised_score`)."""

    def state_dict(self) -> dict:
        """What a checkpoint needs to continue exactly (online: the replay, episodes, random states)."""

    def load_state_dict(self, state: dict) -> None:
        """Restore what `state_dict` returned."""


@runtime_checkable
class Logger(Protocol):
    """A tracker the run's numbers and videos also go to (registry LOGGERS, root key `logger`); built as
    `logger_class(cfg, run_dir, resume, step)`. Names are the fan-out's (framework.loggers.Loggers:
    train/<column>, eval/<column>, eval/video); a logger records what it is given and changes nothing."""

    def log_scalars(self, values: dict[str, float], step: int) -> None:
        """Record `values` (name -> number) at `step`."""

    def log_video(self, name: str, path: Any, frames: np.ndarray, fps: float, step: int) -> None:
        """Record an evaluation video: its file `path` and its `frames` [T, H, W, 3] at `fps`, at `step`."""

    def close(self) -> None:
        """Flush and release what the logger holds (files, a tracker's run)."""


@runtime_checkable
class Strategy(Protocol):
    """A conditioning-set strategy (registry STRATEGIES, group `strategy`): `(cfg, n_dims, structure)`
    -> a boolean mask M [N, N] (row i is C_i; M[i, i] only where i conditions on itself), a builder
    `(obs_dim=...) -> nn.Module` of a learned context module that carries its `mask`, or an
    [AdaptiveConditioning][framework.interfaces.AdaptiveConditioning]."""

    def __call__(self, cfg: Any, n_dims: int, structure: Any) -> Any:
        """The conditioning for a run's config `cfg`, `n_dims` action dimensions and the env's `structure`."""


@runtime_checkable
class AdaptiveConditioning(Protocol):
    """A strategy's mask that the learner loop lets it revise during training (strategies/adaptive.py).

    After the updates of each step the loop asks `due(step)`; where due, it samples a replay batch
    and the agent calls `select(agent, batch, step)`, which may read the agent's critic and actor and
    sets `mask` (bool [N, N], never with a different backbone: the agent installs it in both
    critics). The record it returns (step, influence, sets) goes to the run's conditioning.jsonl; it
    returns None where it only measured and kept the sets (a check of a schedule that waits).
    Its state (the mask, the selection history) is part of the agent's checkpoint."""
    mask: torch.Tensor
    """bool [N, N], row i = C_i: the sets the critics read now."""

    def due(self, step: int) -> bool:
        """Whether a selection (or a check of the ranking) is due after `step`."""

    def select(self, agent: Any, batch: dict[str, torch.Tensor], step: int) -> dict | None:
        """Measure on `batch`, set `mask` where it selects; the record for conditioning.jsonl, or None."""

    def state_dict(self) -> dict:
        """The mask and the selection history, for the agent's checkpoint."""

    def load_state_dict(self, state: dict) -> None:
        """Restore what `state_dict` returned."""
