"""Matmul FLOP per update, counted from the layer shapes (the counting rule in
framework/bench/README.md)."""
from __future__ import annotations

from torch import nn

from framework.actor import AutoregressiveActor
from framework.nets import EnsembleBlockHeads, EnsembleInputLinear, EnsembleLinear


def linear_shapes(module: nn.Module) -> list[tuple[int, int, int]]:
    """(members, in, out) of every matmul layer inside `module`, as its GEMM runs: an
    EnsembleInputLinear counts its whole input, masked action features included, and
    EnsembleBlockHeads its whole block-diagonal weight, the zero blocks included, and an
    autoregressive actor its masked context matmul (whole) and its N heads (its sequential sample
    does the same matmul work: each step one row block of the context)."""
    shapes = []
    for m in module.modules():
        if isinstance(m, AutoregressiveActor):
            shapes += [(1, m.n_dims * m.bins, m.n_dims * m.width), (m.n_dims, m.width, m.bins)]
        elif isinstance(m, EnsembleBlockHeads):
            members, heads, width, out = m.weight.shape
            shapes.append((members, heads * width, heads * out))
        elif isinstance(m, EnsembleInputLinear):
            shapes.append((m.members, m.in_features, m.out_features))
        elif isinstance(m, EnsembleLinear):
            shapes.append(tuple(m.weight.shape))
        elif isinstance(m, nn.Linear):
            shapes.append((1, m.in_features, m.out_features))
    return shapes


def forward_flop(module: nn.Module | None, rows: int) -> int:
    """Matmul FLOP of one forward pass of `module` on `rows` rows: sum of 2*M*rows*in*out."""
    if module is None:
        return 0
    return sum(2 * m * rows * i * o for m, i, o in linear_shapes(module))


def passes_given_actions(agent) -> int:
    """Critic passes of `utilities_given`: one plain pass unless every C_i holds i, and N x bins more
    (one batch) where some C_i does."""
    if not agent.critic.needs_actions:
        return 1
    own = agent.critic.mask.diagonal()
    return int(not own.all()) + (agent.n_dims * agent.bins if own.any() else 0)


def update_flop(agent, batch: int) -> dict:
    """Matmul FLOP of one update, averaged over an actor cycle (the rule in framework/bench/README.md)."""
    cfg = agent.cfg
    if getattr(agent, "critic", None) is None:  # BC: the actor's forward and backward passes only
        A = forward_flop(agent.actor, batch)
        return {"critic_forward": 0, "actor_forward": A, "parts": {"actor_update": 3 * A}, "total": 3 * A,
                "uncounted": list(cfg.extra_losses)}
    C = forward_flop(agent.critic, batch)
    A = forward_flop(agent.actor, batch)
    V = forward_flop(agent.term_modules.get("iql"), batch)  # IQL's V(s); 0 without it
    needs_actions = agent.critic.needs_actions
    rule = cfg.actor.rule
    # IQL bootstraps from V(s_n) instead of the target critics at s_n.
    parts = {"critic_train": 3 * C, "target_next": V if rule == "iql" else C}
    given = passes_given_actions(agent) * C  # the utilities given the others' actions (greedy.py)
    if rule == "none" and needs_actions:
        parts["best_response"] = C + int(getattr(agent.rule, "rounds", 0)) * given
    if agent.actor is not None and needs_actions:
        parts["next_actions"] = A
    uncounted = []
    for name in cfg.extra_losses:
        if name == "revalued":
            parts["revalued_target"] = C
        elif name == "iql":
            parts["iql_target_taken"] = C  # the target critics at (s, a_D) for Qhat
            parts["iql_value"] = 3 * V     # V(s): forward and backward
        elif name not in ("cql", "bc"):    # CQL reads the critic's Q, BC the actor's logits: no matmul of their own
            uncounted.append(name)
    if agent.actor is not None:
        f = 1.0 / cfg.actor_freq
        if rule == "imitation":
            parts["actor_update"] = f * (A + given + 3 * A)
        elif rule == "gumbel":
            parts["actor_update"] = f * (3 * A + 2 * C)
        elif rule == "iql":  # pi_BC: forward and backward for its cross-entropy
            parts["actor_update"] = f * 3 * A
        else:
            uncounted.append(f"actor rule {rule}")
    total = sum(parts.values())
    return {"critic_forward": C, "actor_forward": A, "parts": parts, "total": total, "uncounted": uncounted}
