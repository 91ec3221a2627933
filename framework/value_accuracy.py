"""Is the critic's value a value? Its estimate of the action taken against the return that followed.

For each greedy evaluation episode, at every step t: Q_t, the agent's ensemble-mean Q of the action
it took (`agent.q_of`: the joint Q = mean_i Q_i under critic.loss_mode=joint; each dimension's Q_i
under per_dimension, whose own mean is the joint estimate), against G_t, the discounted return that
followed with the run's gamma:

    G_t = sum_{k < T - t} gamma^k r_{t+k}  +  gamma^(T - t) * V_T

An episode that terminated has V_T = 0. An episode cut by its time limit (every dm_control and
coordination episode) has a tail the episode never saw; the critic is trained to bootstrap through
such ends, so the tail here is bootstrapped the same way: V_T is the agent's own Q of its greedy
action at the final observation. G_t is then the critic's estimate only through gamma^(T - t) V_T:
with gamma = 0.99 that weight is below 5% for all but the last 299 steps of an episode, and the
last step's error is a one-step TD error.

The columns (metrics.csv, every logger): eval_q_mean (mean Q_t), eval_return_discounted (mean G_t),
eval_q_bias (mean Q_t - G_t: positive is over-estimation), eval_q_abs_error (mean |Q_t - G_t|), each
averaged over an episode's steps and then over the episodes; and the smallest and the largest bias of
one estimate (eval_q_bias_dim_min, _max): under the per-dimension loss the dimensions' Q_i, under the
joint loss the one joint Q (so both equal eval_q_bias). An agent without a critic (`q_of` absent)
leaves them NaN.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from framework.results import VALUE_COLUMNS as COLUMNS  # metrics.csv's names for what this module computes


@dataclass
class EpisodeTrace:
    """One evaluation episode as the agent saw it: observations [T, obs_dim] (what its policy was
    given), actions [T, ...], rewards [T], the final observation, and whether the episode terminated
    (a physics end: no tail) or was truncated."""
    obs: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    final_obs: np.ndarray
    terminated: bool


def discounted_returns(rewards: np.ndarray, gamma: float, tail: float = 0.0) -> np.ndarray:
    """G_t = r_t + gamma * G_(t+1) backwards from G_T = tail: [T]."""
    returns = np.empty(len(rewards), dtype=np.float64)
    following = float(tail)
    for t in range(len(rewards) - 1, -1, -1):
        following = float(rewards[t]) + gamma * following
        returns[t] = following
    return returns


def episode_errors(q: np.ndarray, rewards: np.ndarray, gamma: float, tail: float) -> dict[str, np.ndarray]:
    """For one episode: `q` [T, D] (D estimates per step: 1 joint, or one per dimension) against
    G_t; per estimate the mean of Q - G, and for their mean over D the mean Q, G, Q - G and |Q - G|."""
    returns = discounted_returns(rewards, gamma, tail)
    joint = q.mean(-1)
    return {"q": joint.mean(), "g": returns.mean(), "bias": (joint - returns).mean(),
            "abs": np.abs(joint - returns).mean(), "per_estimate": (q - returns[:, None]).mean(0)}


def value_accuracy(agent, traces: list[EpisodeTrace], gamma: float) -> dict[str, float]:
    """The columns (COLUMNS) over the evaluation episodes `traces`."""
    if not hasattr(agent, "q_of") or not traces:
        return dict.fromkeys(COLUMNS, math.nan)
    episodes = []
    for trace in traces:
        tail = 0.0
        if not trace.terminated:  # cut by the time limit: the critic's own value of what it would do next
            final = trace.final_obs[None]
            tail = float(agent.q_of(final, agent.act(trace.final_obs, evaluate=True)[None]).mean())
        episodes.append(episode_errors(agent.q_of(trace.obs, trace.actions), trace.rewards, gamma, tail))
    per_estimate = np.mean([e["per_estimate"] for e in episodes], axis=0)
    out = {"eval_q_mean": np.mean([e["q"] for e in episodes]),
           "eval_return_discounted": np.mean([e["g"] for e in episodes]),
           "eval_q_bias": np.mean([e["bias"] for e in episodes]),
           "eval_q_abs_error": np.mean([e["abs"] for e in episodes]),
           "eval_q_bias_dim_min": per_estimate.min(), "eval_q_bias_dim_max": per_estimate.max()}
    return {k: float(v) for k, v in out.items()}
