"""`attention`: a learned conditioning set, in the style of MAAC's attention critic.

For each member k and dimension i (K members, B batch, N dimensions, D = strategy.embed):
    e_j    = relu(id_j + a_j * w_j)                     the other dimensions' (identity, action) embeddings
    q_i    = W_q relu(W_s s + id'_i)                    a query from the state and i's identity
    alpha  = softmax_{j != i}(q_i . W_k e_j / (sqrt(d_head) * temperature))   per head
    c_i    = sum_{j != i} alpha_ij W_v e_j              i's context for its critic head
a_i never enters c_i (i is masked out of its own keys), so Q_i(s, c_i) does not depend on a_i.

`strategy.embed` and `strategy.heads` are positive integers, embed a multiple of heads;
`strategy.temperature` is a positive finite number (0 would divide the logits by zero). They are
checked when the strategy is built, which `framework.config.check_buildable` does before any run.

`strategy.temperature` divides the attention logits. The paper lists "softmax tau 10" for
DAC-AC without saying where it applies; we read it as this temperature (default 10: attention
starts close to uniform over the other dimensions and sharpens as the logits grow).
"""
from __future__ import annotations

import functools
import math

import torch
import torch.nn.functional as F
from torch import nn

from framework.errors import ConfigError
from framework.nets import EnsembleLinear
from framework.registry import STRATEGIES


class AttentionContext(nn.Module):
    def __init__(self, obs_dim: int, n_dims: int, ensemble: int, embed: int, heads: int, temperature: float):
        super().__init__()
        K, N, D = ensemble, n_dims, embed
        self.heads, self.temperature, self.context_dim = heads, temperature, D
        self.register_buffer("mask", ~torch.eye(N, dtype=torch.bool))  # the C_i it may read: all but i
        self.action_id = nn.Parameter(torch.randn(K, N, D) / math.sqrt(D))
        self.action_scale = nn.Parameter(torch.randn(K, N, D))
        self.query_id = nn.Parameter(torch.randn(K, N, D) / math.sqrt(D))
        self.state = EnsembleLinear(K, obs_dim, D)
        self.query, self.key, self.value = (EnsembleLinear(K, D, D) for _ in range(3))

    def forward(self, obs: torch.Tensor, action_values: torch.Tensor) -> torch.Tensor:
        """obs [B, obs_dim], action_values [B, N] -> contexts [K, N, B, D]."""
        K, N, D = self.action_id.shape
        B, H = obs.shape[0], self.heads
        embeddings = F.relu(self.action_id.unsqueeze(1) + action_values[None, :, :, None] * self.action_scale.unsqueeze(1))
        query_in = F.relu(self.state(obs.expand(K, -1, -1)).unsqueeze(2) + self.query_id.unsqueeze(1))  # [K, B, N, D]

        def project(layer, x):
            return layer(x.reshape(K, B * N, D)).view(K, B, N, H, D // H)

        q, k, v = project(self.query, query_in), project(self.key, embeddings), project(self.value, embeddings)
        scores = torch.einsum("kbihd,kbjhd->kbhij", q, k) / (math.sqrt(D // H) * self.temperature)
        scores = scores.masked_fill(~self.mask, float("-inf"))
        # With one dimension there is nobody to attend to: its context is zero, not NaN.
        alpha = torch.nan_to_num(scores.softmax(-1), nan=0.0) if N == 1 else scores.softmax(-1)
        context = torch.einsum("kbhij,kbjhd->kbihd", alpha, v).reshape(K, B, N, D)
        return context.transpose(1, 2)


@STRATEGIES.register("attention")
def attention(cfg, n_dims: int, structure):
    """A learned context: returns the module's constructor, which the critic completes with obs_dim."""
    embed, heads, temperature = check_keys(cfg.strategy)
    return functools.partial(AttentionContext, n_dims=n_dims, ensemble=cfg.critic.ensemble,
                             embed=embed, heads=heads, temperature=temperature)


def check_keys(s) -> tuple[int, int, float]:
    """(embed, heads, temperature) from the strategy's keys, or a one-line ConfigError."""
    for key in ("embed", "heads"):
        value = s.get(key)
        if not isinstance(value, int) or isinstance(value, bool) or value <= 0:
            raise ConfigError(f"strategy.{key} must be a positive integer, got {value!r}")
    if s.embed % s.heads:
        raise ConfigError(f"strategy.embed ({s.embed}) must be a multiple of strategy.heads ({s.heads})")
    t = s.get("temperature")
    if isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t) or t <= 0:
        raise ConfigError(f"strategy.temperature must be a positive finite number, got {t!r}")
    return s.embed, s.heads, float(t)
