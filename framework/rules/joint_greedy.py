"""The joint greedy action of a critic whose dimensions condition on each other, under the joint loss.

    a* = argmax_a Q(s, a),   Q(s, a) = (1/N) sum_i Qbar_i(s, a_{C_i})[a_i]   (Qbar: the ensemble mean)

is a maximisation over a factor graph: factor i spans the dimensions {i} and C_i (the mask's row i),
as in coordination-graph methods (DCG: Boehmer, Kurin & Whiteson 2020). Three methods:
- `enumerate`: every joint action, bins^N of them a state (exact);
- `max_sum`: each factor tabulated by evaluating the critic at every configuration of a_{C_i}, then
  max-plus message passing (synchronous, messages shifted by their max, a fixed iteration count)
  keeping the best joint action seen ("anytime", the start included); by default as many
  iterations as the forest is deep (exact), 8 on a graph with loops (DCG's). Factors over the same set
  of dimensions are summed into one, so a mutual pair (j in C_i and i in C_j) is one factor and
  the k=1 graphs of knn and kinematic are forests, where enough iterations make it exact when the
  maximiser is unique (with tied optima each dimension's argmax of its belief may take its bin from a
  different optimum: the anytime best then keeps the start, at worst). The tables need the critic
  at bins^colours configurations a state: dimensions that share some C_i get different colours, and
  one row per configuration of the colours sets every factor's context at once (|C_i| = 1
  everywhere: `bins` rows);
- `ascent`: coordinate ascent on Q from the independent argmax (each dimension's argmax with the
  others' actions at zero, where best responses start): every round scores all single-dimension
  changes in one pass, then moves every dimension to its best change where that joint action is at
  least as good as the best single change, else makes that single change; Q never decreases.
The start of `max_sum` and `ascent` is that independent argmax. Inactive bins of a growing grid
never win: the critic's outputs are masked there, and messages are shifted by their max, which
keeps the active entries exact beside the masked constant.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass

import torch

from framework.errors import ConfigError

# Critic rows a pass evaluates at most (enumeration over a batch is split into passes of this size).
ROWS_PER_PASS = 16384


@dataclass(frozen=True)
class FactorGroup:
    """The factors of one arity r: scope [G, r] (dimensions, ascending), and for each factor and each
    configuration c of its scope (lexicographic, the first dimension most significant) the critic row
    that holds it and which dimension's output at which bin is its value."""
    scope: torch.Tensor       # [G, r]
    rows: torch.Tensor        # [F, C]: the tabulation row of each original factor's configuration
    dims: torch.Tensor        # [F]: the dimension i whose Q_i each original factor reads
    bins: torch.Tensor        # [F, C]: a_i in that configuration
    merged: torch.Tensor      # [F]: which of the G merged factors each original factor adds into


@dataclass(frozen=True)
class FactorGraph:
    """The factor graph of a mask: the tabulation rows [R, N] and the factors grouped by arity."""
    rows: torch.Tensor
    groups: tuple[FactorGroup, ...]
    forest: bool              # acyclic after merging: max-sum is exact with enough iterations
    depth: int                # factors on the longest shortest path from a dimension: the iterations that suffice
                              # on a forest (after t synchronous iterations a belief has heard factors t hops away)


def colours(mask: torch.Tensor) -> list[int]:
    """Greedy colouring (index order) of the dimensions, two of them apart wherever some C_i holds both."""
    n = mask.shape[0]
    conflicts = [set() for _ in range(n)]
    for row in mask.tolist():
        members = [j for j, on in enumerate(row) if on]
        for j in members:
            conflicts[j].update(m for m in members if m != j)
    colour: list[int] = []
    for j in range(n):
        taken = {colour[m] for m in conflicts[j] if m < j}
        colour.append(next(c for c in itertools.count() if c not in taken))
    return colour


def table_rows(mask: torch.Tensor, bins: int) -> int:
    """Critic rows a state needs to tabulate every factor of `mask` (bins^colours)."""
    return bins ** (max(colours(mask)) + 1)


def _is_forest(scopes: list[tuple[int, ...]], n_dims: int) -> bool:
    """The bipartite graph of dimensions and factors has no cycle (union-find over its edges)."""
    parent = list(range(n_dims + len(scopes)))

    def root(x: int) -> int:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x
    for f, scope in enumerate(scopes):
        for v in scope:
            a, b = root(n_dims + f), root(v)
            if a == b:
                return False
            parent[a] = b
    return True


def _depth(scopes: list[tuple[int, ...]], n_dims: int) -> int:
    """max over dimensions v of the number of factors on the shortest path from v to its farthest factor."""
    factors_of = [[f for f, s in enumerate(scopes) if v in s] for v in range(n_dims)]
    depth = 1
    for start in range(n_dims):
        seen, frontier, hops = {start}, [start], 0
        reached = set()
        while frontier:
            hops += 1
            factors = {f for v in frontier for f in factors_of[v]} - reached
            if not factors:
                break
            reached |= factors
            depth = max(depth, hops)
            frontier = [v for f in factors for v in scopes[f] if v not in seen]
            seen.update(frontier)
    return depth


def factor_graph(mask: torch.Tensor, bins: int) -> FactorGraph:
    """The factor graph of `mask` with `bins` bins a dimension: factor i over {i} and C_i, factors
    over the same dimensions merged, tabulation rows from a colouring of the dimensions."""
    mask = mask.detach().cpu().bool()
    n = mask.shape[0]
    colour = colours(mask)
    n_colours = max(colour) + 1
    rows = torch.tensor(list(itertools.product(range(bins), repeat=n_colours)), dtype=torch.long)  # [R, colours]
    row_of = {tuple(r): i for i, r in enumerate(rows.tolist())}
    scopes = [tuple(sorted({i} | set(mask[i].nonzero().flatten().tolist()))) for i in range(n)]
    merged_scopes = sorted(set(scopes), key=lambda s: (len(s), s))
    by_arity: dict[int, list[int]] = {}
    for i, scope in enumerate(scopes):
        by_arity.setdefault(len(scope), []).append(i)
    groups = []
    for r, factors in sorted(by_arity.items()):
        group_scopes = [s for s in merged_scopes if len(s) == r]
        f_rows, f_bins = [], []
        for i in factors:
            context = [j for j in scopes[i] if mask[i, j]]
            config_rows, config_bins = [], []
            for config in itertools.product(range(bins), repeat=r):
                value = dict(zip(scopes[i], config))
                digits = [0] * n_colours
                for j in context:
                    digits[colour[j]] = value[j]
                config_rows.append(row_of[tuple(digits)])
                config_bins.append(value[i])
            f_rows.append(config_rows)
            f_bins.append(config_bins)
        groups.append(FactorGroup(
            scope=torch.tensor(group_scopes, dtype=torch.long), rows=torch.tensor(f_rows, dtype=torch.long),
            dims=torch.tensor(factors, dtype=torch.long), bins=torch.tensor(f_bins, dtype=torch.long),
            merged=torch.tensor([group_scopes.index(scopes[i]) for i in factors], dtype=torch.long)))
    dim_rows = rows[:, torch.tensor(colour)]  # [R, N]: each dimension's bin in each row
    return FactorGraph(dim_rows, tuple(groups), _is_forest(merged_scopes, n), _depth(merged_scopes, n))


def mean_utilities(agent, critic, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    """obs [B, obs_dim], actions [B, J, N] -> Qbar_i(s, a_{C_i}) [B, J, N, bins] (Critic.at_actions),
    in passes of at most ROWS_PER_PASS rows."""
    per_pass = max(1, ROWS_PER_PASS // actions.shape[1])
    parts = [critic.at_actions(o, agent.action_values(a.flatten(0, 1)).view(a.shape)).mean(0)
             for o, a in zip(obs.split(per_pass), actions.split(per_pass))]
    return torch.cat(parts) if len(parts) > 1 else parts[0]


def joint_values(agent, critic, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    """obs [B, obs_dim], actions [B, J, N] -> Q(s, a) [B, J] = mean_i Qbar_i(s, a_{C_i})[a_i]."""
    q = mean_utilities(agent, critic, obs, actions)  # [B, J, N, bins]
    return q.gather(-1, actions.unsqueeze(-1)).squeeze(-1).mean(-1)


def independent_argmax(agent, critic, obs: torch.Tensor) -> torch.Tensor:
    """[B, N]: each dimension's argmax with the others' actions at zero (the methods' start)."""
    return critic(obs, obs.new_zeros(obs.shape[0], agent.n_dims)).mean(0).argmax(-1)


def enumerate_greedy(agent, critic, obs: torch.Tensor) -> torch.Tensor:
    """[B, N]: the argmax of Q over all bins^N joint actions (the first, lexicographically, on ties)."""
    joint = torch.cartesian_prod(*[torch.arange(agent.bins, device=obs.device)] * agent.n_dims)
    joint = joint.view(-1, agent.n_dims)  # [J, N] (cartesian_prod of one range is 1-d)
    values = joint_values(agent, critic, obs, joint.expand(obs.shape[0], -1, -1))
    return joint[values.argmax(-1)]


def factor_tables(agent, critic, obs: torch.Tensor, graph: FactorGraph) -> list[torch.Tensor]:
    """Per arity group, the merged factors' tables [B, G, bins^r] (sums of Qbar_i at each configuration)."""
    q = mean_utilities(agent, critic, obs, graph.rows.expand(obs.shape[0], -1, -1))  # [B, R, N, bins]
    B = obs.shape[0]
    tables = []
    for g in graph.groups:
        values = q[:, g.rows, g.dims.unsqueeze(-1), g.bins]  # [B, F, C]
        tables.append(values.new_zeros(B, len(g.scope), values.shape[-1]).index_add_(1, g.merged, values))
    return tables


def table_value(graph: FactorGraph, tables: list[torch.Tensor], action: torch.Tensor, bins: int) -> torch.Tensor:
    """[B]: Q(s, a) from the tables, at `action` [B, N]."""
    total = 0.0
    for g, table in zip(graph.groups, tables):
        r = g.scope.shape[1]
        place = bins ** torch.arange(r - 1, -1, -1, device=action.device)  # lexicographic configuration index
        config = (action[:, g.scope] * place).sum(-1)  # [B, G]
        total = total + table.gather(-1, config.unsqueeze(-1)).squeeze(-1).sum(-1)
    return total / action.shape[1]


def max_sum_greedy(agent, critic, obs: torch.Tensor, graph: FactorGraph, iterations: int) -> torch.Tensor:
    """[B, N]: the best joint action max-plus message passing on `graph` visits (the start included)."""
    tables = factor_tables(agent, critic, obs, graph)
    B, N, bins = obs.shape[0], agent.n_dims, agent.bins
    best = independent_argmax(agent, critic, obs)
    best_value = table_value(graph, tables, best, bins)
    to_factor = [t.new_zeros(B, *g.scope.shape, bins) for g, t in zip(graph.groups, tables)]  # [B, G, r, bins]
    for _ in range(iterations):
        belief = obs.new_zeros(B, N, bins)
        to_variable = []
        for g, table, incoming in zip(graph.groups, tables, to_factor):
            G, r = g.scope.shape
            total = table.view(B, G, *[bins] * r)
            for slot in range(r):  # + each dimension's message, along its own axis
                shape = [B, G] + [1] * r
                shape[2 + slot] = bins
                total = total + incoming[:, :, slot].reshape(shape)
            out = torch.stack([total.movedim(2 + slot, -1).reshape(B, G, -1, bins).max(2).values - incoming[:, :, slot]
                               for slot in range(r)], 2)  # [B, G, r, bins]: max over the factor's other dimensions
            belief.index_add_(1, g.scope.flatten(), out.reshape(B, G * r, bins))
            to_variable.append(out)
        to_factor = []
        for g, out in zip(graph.groups, to_variable):
            message = belief[:, g.scope] - out  # what the dimension's other factors say
            to_factor.append(message - message.max(-1, keepdim=True).values)
        candidate = belief.argmax(-1)
        value = table_value(graph, tables, candidate, bins)
        better = value > best_value
        best = torch.where(better.unsqueeze(-1), candidate, best)
        best_value = torch.where(better, value, best_value)
    return best


def ascent_greedy(agent, critic, obs: torch.Tensor, rounds: int) -> torch.Tensor:
    """[B, N]: coordinate ascent on Q from the independent argmax, `rounds` rounds."""
    B, N, bins = obs.shape[0], agent.n_dims, agent.bins
    action = independent_argmax(agent, critic, obs)
    dims = torch.arange(N, device=obs.device)
    for _ in range(rounds):
        changes = action[:, None, None, :].repeat(1, N, bins, 1)  # [B, v, x, N]: a with a_v = x
        changes[:, dims, :, dims] = torch.arange(bins, device=obs.device).expand(N, B, bins)
        values = joint_values(agent, critic, obs, changes.view(B, N * bins, N)).view(B, N, bins)
        proposal = values.argmax(-1)  # every dimension at its best change
        single_value, single = values.view(B, -1).max(-1)
        single_action = changes.view(B, N * bins, N)[torch.arange(B, device=obs.device), single]
        proposal_value = joint_values(agent, critic, obs, proposal.unsqueeze(1)).squeeze(1)
        action = torch.where((proposal_value >= single_value).unsqueeze(-1), proposal, single_action)
    return action


JOINT_METHODS = ("enumerate", "max_sum", "ascent")
LOOPY_ITERATIONS = 8  # max_sum's iterations on a graph with loops, unless set: DCG's


@dataclass(frozen=True)
class JointGreedyLimits:
    enumerate_limit: int   # joint actions a state `enumerate` may score
    table_limit: int       # critic rows a state `max_sum` may evaluate to tabulate the factors
    iterations: int | None  # max_sum's message-passing iterations; None: the forest's depth, else 8 (DCG's)
    rounds: int            # ascent's rounds


def plan(mask: torch.Tensor, bins: int, method: str, limits: JointGreedyLimits) -> tuple[str, FactorGraph | None]:
    """The method a mask gets, and its factor graph where the tables fit. `auto` takes max_sum where
    the graph is a forest whose tables fit, else enumerate where bins^N fits, else max_sum where the
    tables fit, else ascent; a named method its shapes cannot afford is a ConfigError naming the size."""
    n = mask.shape[0]
    joint, rows = bins ** n, table_rows(mask, bins)
    if method == "enumerate" and joint > limits.enumerate_limit:
        raise ConfigError(f"actor.greedy=enumerate scores bins^N = {bins}^{n} = {joint} joint actions a state, "
                          f"over actor.enumerate_limit={limits.enumerate_limit}; raise it or use max_sum or ascent")
    if method == "max_sum" and rows > limits.table_limit:
        raise ConfigError(f"actor.greedy=max_sum tabulates its factors with {rows} critic rows a state, over "
                          f"actor.table_limit={limits.table_limit}; raise it or use enumerate or ascent")
    graph = factor_graph(mask, bins) if rows <= limits.table_limit else None
    if method == "auto":
        method = ("max_sum" if graph is not None and graph.forest else "enumerate" if joint <= limits.enumerate_limit
                  else "max_sum" if graph is not None else "ascent")
    if graph is not None:
        device = mask.device
        graph = FactorGraph(graph.rows.to(device), tuple(
            FactorGroup(*(t.to(device) for t in (g.scope, g.rows, g.dims, g.bins, g.merged))) for g in graph.groups),
            graph.forest, graph.depth)
    return method, graph


def joint_greedy(agent, critic, obs: torch.Tensor, method: str, graph: FactorGraph | None,
                 limits: JointGreedyLimits) -> torch.Tensor:
    """[B, N] the joint greedy action of `critic` at `obs` by `method` (one of JOINT_METHODS)."""
    if method == "enumerate":
        return enumerate_greedy(agent, critic, obs)
    if method == "max_sum":
        iterations = limits.iterations or (graph.depth if graph.forest else LOOPY_ITERATIONS)
        return max_sum_greedy(agent, critic, obs, graph, iterations)
    return ascent_greedy(agent, critic, obs, limits.rounds)
