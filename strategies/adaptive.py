"""C_i chosen from data: start wide, keep the k most influential dimensions.

The critics start from the sets of the `strategy.start` strategy (default `others`: every other
dimension). At the selection step (below) the learner loop hands a replay batch to `select`, which
measures influence[i, j], how much dimension j's action matters to dimension i's critic, over the
start sets, and sets C_i to the k candidates of highest influence (root key `k`; ties and a k above
N-1 as the fixed strategies treat them: `strategies._neighbours.nearest_mask`). Steps count what
`total_steps` counts.

Measures (`strategy.measure`):
- `sensitivity`: on the batch's states, with every dimension's action at the actor's greedy choice
  (the batch's own actions without an actor), a_j alone is set to each of its bins; influence[i, j]
  is the mean over states of max_{a_i} (max_b Q_i - min_b Q_i), the largest change of any of Q_i's
  outputs, on the ensemble-mean online critic. The largest change rather than how often argmax_{a_i}
  flips: it ranks every pair, while early in training the argmax rarely flips at all.
- `interaction`: the same variants, with each of Q_i's output vectors first centred over a_i:
      D_i(s, b)[a_i] = Q_i(s, a with a_j = b)[a_i] - mean_{a_i'} Q_i(s, a with a_j = b)[a_i']
      influence[i, j] = mean_s max_{a_i} (max_b D_i(s, b)[a_i] - min_b D_i(s, b)[a_i])
  How much a_j changes Q_i's differences between its own choices, i.e. which a_i is best: a change
  of a_j that shifts all of Q_i's outputs alike (a level shift, Q_i + c(a_j)) cancels in D_i and
  scores zero, though it is what `sensitivity` ranks highest. With two bins each it is half the
  discrete mixed second difference |Q_i[1; a_j=1] - Q_i[0; a_j=1] - Q_i[1; a_j=0] + Q_i[0; a_j=0]|.
  Only a dimension whose best action depends on a_j is a reason to put j in C_i.
- `weights`: the norm of the critic's input weights that read a_j in dimension i's critic, mean over
  members (framework.critic.Critic.action_weight_norms): no forward pass.

When (`strategy.select_when`):
- `fixed` (default): at step `strategy.select_at` (null: max(warmup_steps, total_steps / 10)).
- `settled`: once the influence ranking has settled. From the first multiple of
  `strategy.check_every` (M) at or after warm-up, every M steps the measure is taken and the top-k
  sets it would choose are noted (nothing changes yet); the selection is made at the first check
  whose sets equal those of the `strategy.settle_checks` - 1 checks before it (R checks in a row
  with the same sets), each of them decided by at least `strategy.settle_margin` (m), or at step
  `strategy.select_by` (L; null: half the run) if the ranking never settles by then. A check's
  margin is the smallest over dimensions of the relative gap between the k-th and (k+1)-th largest
  influence among i's candidates, (I_(k) - I_(k+1)) / I_(k) (0 where I_(k) = 0; 1 where every
  candidate is kept): with m > 0 a ranking that repeats only because near ties, or the all-zero
  influence of a critic that has learned nothing, are broken the same way by index does not count
  as settled. m = 0 is the exact-sets rule alone; the default 0.05 was measured on the coordination
  suite (paper_figures/RESULTS.md, "A margin for the settled rule"). The checks (step, sets, margin,
  influence, and recovery against G where the env declares it) go into the selection's record
  (`checks`).
Either way `strategy.reselect_every` (where set) selects again every that many steps after the
selection.
Where the env declares a coupling graph G (env=coord_*), each selection's record also carries the
sets' precision and recall against G (overall and per dimension; strategies.show.recovery).
A re-selection measures over the start sets again; a dimension dropped earlier is read with the
weights it had when it was dropped (masked inputs get no gradient). Influence is measured on the
critic as it was trained: under `strategy.start=full` C_i holds i itself, and Q_i's output c is
trained only for the input a_i = c, so the measure reads output c with a_i set to c (the others'
actions as in the variant), never a critic with its own input zeroed.
"""
from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
import torch

from framework.errors import ConfigError, Problems
from framework.registry import STRATEGIES
from framework.resolution import active_bins
from framework.rules.greedy import own_consistent_utilities
from strategies._neighbours import check_k, nearest_mask
from strategies.show import recovery

MEASURES = ("sensitivity", "interaction", "weights")
WHEN = ("fixed", "settled")
FIXED_STARTS = ("others", "full")  # wide sets to select from (a k-sized start would leave no choice)


class AdaptiveConditioning:
    """The conditioning mask an agent's critics read, and when and how it is revised."""

    def __init__(self, start_mask: torch.Tensor, k: int, measure: str, select_at: int, reselect_every: int | None,
                 graph: np.ndarray | None = None, settle: "Settle | None" = None):
        self.trained_mask = start_mask.clone()  # the start sets as trained (C_i holds i under start=full)
        self.start_mask = start_mask & ~torch.eye(len(start_mask), dtype=torch.bool)  # candidates: never i itself
        self.mask = start_mask.clone()
        self.k, self.measure, self.select_at, self.reselect_every = k, measure, select_at, reselect_every
        self.graph = graph  # the env's coupling graph G, where it declares one: each record scores the sets
        self.settle = settle  # select_when=settled: its rule; select_at is then its latest step
        self.history: list[dict] = []  # one record per selection: step, influence, the chosen sets
        self.checks: list[dict] = []  # select_when=settled: the checks since the last selection (step, sets)

    def due(self, step: int) -> bool:
        if self.settle is not None and not self.history:
            return step == self.select_at or self.settle.is_check(step)
        first = self.history[0]["step"] if self.settle is not None else self.select_at
        if step == first:
            return True
        return bool(self.reselect_every) and step > first and (step - first) % self.reselect_every == 0

    @torch.no_grad()
    def select(self, agent, batch: dict[str, torch.Tensor], step: int) -> dict | None:
        """Measure influence on `agent`'s critic over the start sets and revise `self.mask` (the caller
        hands it to the critics); return the selection's record. Under select_when=settled a check
        whose ranking has not settled yet changes nothing and returns None."""
        critic = agent.critic
        chosen_before = self.mask.clone()
        critic.set_mask(self.trained_mask.to(critic.mask.device))  # measure every candidate, as trained
        if self.measure == "weights":
            influence = critic.action_weight_norms()
        else:
            obs = batch["obs"].to(agent.device)
            base = agent.actor.greedy(obs) if agent.actor is not None else batch["action"].to(agent.device)
            measure = sensitivity if self.measure == "sensitivity" else interaction
            active = active_bins(agent)  # a growing grid's (framework/resolution.py), None: every bin
            influence = measure(critic, agent.bin_values, obs, base, None if active is None else active.to(obs.device))
        critic.set_mask(chosen_before.to(critic.mask.device))  # the caller installs the new sets in both critics
        influence = influence.float().cpu()
        distance = np.where(self.start_mask.numpy(), -influence.numpy(), np.inf)  # candidates first, most influential first
        chosen = nearest_mask(distance, self.k) & self.start_mask
        sets = [torch.nonzero(row).flatten().tolist() for row in chosen]
        record = {"step": step, "measure": self.measure, "k": self.k, "influence": influence.tolist(), "sets": sets}
        if self.settle is not None and not self.history:
            margin = ranking_margin(influence.numpy(), self.start_mask.numpy(), self.k)
            check = {"step": step, "sets": sets, "margin": margin, "influence": record["influence"]}
            if self.graph is not None:
                scores = recovery(chosen, self.graph)
                check |= {"precision": scores["precision"], "recall": scores["recall"]}
            self.checks.append(check)
            if step != self.select_at and not self.settle.settled(self.checks):
                return None
            record["checks"], self.checks = self.checks, []
        self.mask = chosen
        if self.graph is not None:
            record |= recovery(self.mask, self.graph)
        self.history.append(record)
        return record

    def state_dict(self) -> dict:
        return {"mask": self.mask.clone(), "history": copy.deepcopy(self.history), "checks": copy.deepcopy(self.checks)}

    def load_state_dict(self, state: dict) -> None:
        self.mask = state["mask"].clone()
        self.history = copy.deepcopy(state["history"])
        self.checks = copy.deepcopy(state.get("checks", []))  # absent in checkpoints from before the checks


@dataclass(frozen=True)
class Settle:
    """select_when=settled: a check every `every` steps from `first`; settled at `checks` in a row with
    the same top-k sets, each with a ranking margin of at least `margin`."""
    first: int
    every: int
    checks: int
    margin: float = 0.0

    def is_check(self, step: int) -> bool:
        return step >= self.first and (step - self.first) % self.every == 0

    def settled(self, checks: list[dict]) -> bool:
        last = checks[-self.checks:]
        return (len(last) == self.checks and all(c["sets"] == last[0]["sets"] for c in last)
                and all(c.get("margin", 0.0) >= self.margin for c in last))


def ranking_margin(influence: np.ndarray, candidates: np.ndarray, k: int) -> float:
    """How decided the top-k sets are: min over dimensions i of (I_(k) - I_(k+1)) / I_(k), the relative
    gap between the k-th and (k+1)-th largest influence[i, j] over i's candidates j; 0 where I_(k) = 0
    (nothing measured: the sets are the index tie-break's), 1 where i keeps every candidate."""
    margins = []
    for row, allowed in zip(influence, candidates):
        values = np.sort(row[allowed])[::-1]
        if len(values) <= k:
            margins.append(1.0)
        elif values[k - 1] <= 0:
            margins.append(0.0)
        else:
            margins.append(float((values[k - 1] - values[k]) / values[k - 1]))
    return min(margins)


def _variant_q(critic, bin_values: torch.Tensor, obs: torch.Tensor, base_actions: torch.Tensor,
               active: torch.Tensor | None) -> torch.Tensor:
    """Qbar_i(s, a with a_j = b)[a_i] for every (j, b) variant of the base actions in one batched forward
    pass: [N_j, bins_b, B, N_i, bins_i]. Under a growing grid (framework/resolution.py; `active`, its
    active bins as bool [bins], None: every bin) both b and a_i range over the active bins only: an
    inactive a_j is an action no policy takes yet, and an inactive a_i's output is the mask's constant,
    which would swamp the mean over a_i that `interaction` takes. Where the critic's C_i holds i
    (start=full), output a_i = c is read with the input a_i set to c
    (framework.rules.greedy.own_consistent_utilities)."""
    n_dims, batch = bin_values.shape[0], obs.shape[0]
    bins = torch.arange(bin_values.shape[1], device=obs.device)
    bins = bins if active is None else bins[active]
    variants = base_actions.expand(n_dims, len(bins), batch, n_dims).clone()  # [N_j, bins_b, B, N] bin indices
    dims = torch.arange(n_dims, device=obs.device)
    variants[dims, :, :, dims] = bins.unsqueeze(-1).expand(n_dims, -1, batch)  # a_j <- bin b
    variants, variant_obs = variants.reshape(-1, n_dims), obs.repeat(n_dims * len(bins), 1)
    own = critic.mask.diagonal()  # C_i holds i
    if own.all():
        q = own_consistent_utilities(critic, bin_values, variant_obs, variants)  # [N_j*bins*B, N_i, bins]
    else:
        q = critic(variant_obs, bin_values.gather(1, variants.T).T).mean(0)
        if own.any():
            q = torch.where(own.unsqueeze(-1), own_consistent_utilities(critic, bin_values, variant_obs, variants), q)
    q = q.view(n_dims, len(bins), batch, n_dims, -1)
    return q if active is None else q[..., active]


def sensitivity(critic, bin_values: torch.Tensor, obs: torch.Tensor, base_actions: torch.Tensor,
                active: torch.Tensor | None = None) -> torch.Tensor:
    """influence [N_i, N_j]: mean over states of max_{a_i} (max_b - min_b) Qbar_i(s, a with a_j = b)[a_i]."""
    q = _variant_q(critic, bin_values, obs, base_actions, active)
    spread = q.amax(1) - q.amin(1)  # [N_j, B, N_i, bins_i]
    return spread.amax(-1).mean(1).T  # [N_i, N_j]


def interaction(critic, bin_values: torch.Tensor, obs: torch.Tensor, base_actions: torch.Tensor,
                active: torch.Tensor | None = None) -> torch.Tensor:
    """influence [N_i, N_j]: mean over states of max_{a_i} (max_b - min_b) of Qbar_i(s, a with a_j = b)[a_i]
    centred over a_i (level shifts in a_j removed; the module docstring)."""
    q = _variant_q(critic, bin_values, obs, base_actions, active)
    centred = q - q.mean(-1, keepdim=True)  # [N_j, bins_b, B, N_i, bins_i]
    spread = centred.amax(1) - centred.amin(1)
    return spread.amax(-1).mean(1).T


def _steps(value, key: str) -> int | None:
    if value is not None and (isinstance(value, bool) or not isinstance(value, int) or value <= 0):
        raise ConfigError(f"strategy.{key} must be a positive number of steps or null, got {value!r}")
    return value


def check_settle(cfg) -> tuple[int, Settle]:
    """select_when=settled: (the latest step L, the rule), one ConfigError line each."""
    s, total = cfg.strategy, int(cfg.total_steps)
    if s.select_at is not None:
        raise ConfigError(f"strategy.select_at={s.select_at} is for select_when=fixed; select_when=settled selects "
                          "by its checks (strategy.check_every, settle_checks) and at the latest at strategy.select_by")
    every = _steps(s.check_every, "check_every") or max(1, total // 50)
    checks = s.settle_checks
    if isinstance(checks, bool) or not isinstance(checks, int) or checks < 2:
        raise ConfigError(f"strategy.settle_checks must be an integer >= 2 (checks in a row with the same sets), "
                          f"got {checks!r}")
    margin = s.get("settle_margin", 0.0)
    if isinstance(margin, bool) or not isinstance(margin, (int, float)) or not 0 <= margin < 1:
        raise ConfigError(f"strategy.settle_margin must be a number in [0, 1) (the relative gap between the k-th and "
                          f"(k+1)-th influence every settled check needs), got {margin!r}")
    warmup = 0 if cfg.get("dataset") is not None else int(cfg.warmup_steps)
    first = max(every, -(-warmup // every) * every)  # the first multiple of check_every at or after warm-up
    latest = _steps(s.select_by, "select_by") or max(first, total // 2)
    if not first <= latest <= total:
        raise ConfigError(f"strategy.select_by={latest} must lie in [{first} (the first check, after warm-up), "
                          f"total_steps={total}]")
    return latest, Settle(first=first, every=every, checks=checks, margin=float(margin))


def check(cfg, n_dims: int) -> tuple[int, int, int | None, Settle | None]:
    """k, the (latest) selection step, reselect_every and the settled rule checked against the run:
    one ConfigError line each, every independent problem at once."""
    s = cfg.strategy
    problems = Problems()  # the keys' own problems, all of them; then those of the selection step
    with problems.check():
        k = check_k(cfg.k, n_dims)
        if k == 0:
            raise ConfigError("strategy=adaptive selects the k most influential dimensions: k=0 leaves nothing to "
                              "select (give k >= 1, or strategy=empty)")
    with problems.check():
        if s.measure not in MEASURES:
            raise ConfigError(f"strategy.measure must be one of {', '.join(MEASURES)}, got {s.measure!r}")
    with problems.check():
        if s.start not in FIXED_STARTS:
            raise ConfigError(f"strategy.start must be one of {', '.join(FIXED_STARTS)} (a fixed strategy), "
                              f"got {s.start!r}")
    with problems.check():
        if cfg.critic.backbone == "shared":
            raise ConfigError("strategy=adaptive changes C_i during training: critic.backbone=shared cannot read a "
                              "changed mask; use per_dimension, torso_heads or auto")
    with problems.check():
        every = _steps(s.reselect_every, "reselect_every")
    when = s.get("select_when", "fixed")
    with problems.check():
        if when not in WHEN:
            raise ConfigError(f"strategy.select_when must be one of {', '.join(WHEN)}, got {when!r}")
    problems.raise_any()
    settle = None
    if when == "settled":
        select_at, settle = check_settle(cfg)
    else:
        select_at = s.select_at
    if select_at is None:  # a tenth of the run, after warm-up
        select_at = max(int(cfg.warmup_steps), int(cfg.total_steps) // 10)
    if isinstance(select_at, bool) or not isinstance(select_at, int) or not 0 < select_at <= cfg.total_steps:
        raise ConfigError(f"strategy.select_at must be a step in [1, total_steps={cfg.total_steps}] or null, "
                          f"got {s.select_at!r}")
    if cfg.get("dataset") is None and select_at < cfg.warmup_steps:
        raise ConfigError(f"strategy.select_at={select_at} comes before warmup_steps={cfg.warmup_steps} ends: "
                          "the critic has learned nothing to select from yet")
    return k, select_at, every, settle


@STRATEGIES.register("adaptive", root_keys=("k",))
def adaptive(cfg, n_dims: int, structure) -> AdaptiveConditioning:
    k, select_at, every, settle = check(cfg, n_dims)
    start_mask = STRATEGIES.get(cfg.strategy.start)(cfg, n_dims, structure)
    graph = structure.coupling_graph() if structure is not None and structure.has_graph else None
    return AdaptiveConditioning(start_mask, k, cfg.strategy.measure, select_at, every, graph, settle)
