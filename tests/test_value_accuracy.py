"""The critic's estimate against the discounted return that followed, on made-up episodes."""
import math

import numpy as np
import pytest

from framework.value_accuracy import COLUMNS, EpisodeTrace, discounted_returns, value_accuracy


class TableAgent:
    """q_of looks each observation's id (obs[0]) up in a table of made-up values: [B, D]."""

    def __init__(self, table: dict[int, list[float]]):
        self.table = table

    def q_of(self, obs, action):
        return np.array([self.table[int(o[0])] for o in obs])

    def act(self, obs, evaluate=False):
        assert evaluate
        return np.zeros(2, dtype=np.int64)


def trace(ids, rewards, final_id, terminated):
    return EpisodeTrace(np.array([[i] for i in ids], dtype=np.float32), np.zeros((len(ids), 2), dtype=np.int64),
                        np.array(rewards, dtype=np.float64), np.array([final_id], dtype=np.float32), terminated)


def test_discounted_returns_by_hand():
    # gamma 0.5, rewards 1, 0, 2 and a tail of 4: G2 = 2 + 0.5 * 4 = 4, G1 = 0 + 0.5 * 4 = 2, G0 = 1 + 0.5 * 2 = 2
    assert discounted_returns(np.array([1.0, 0.0, 2.0]), 0.5, tail=4.0).tolist() == [2.0, 2.0, 4.0]
    assert discounted_returns(np.array([1.0, 0.0, 2.0]), 0.5).tolist() == [1.5, 1.0, 2.0]


def test_bias_by_hand_terminated_and_truncated_episodes():
    # Episode A terminates: rewards 1, 0, 2 give G = 1.5, 1, 2; Q = 2, 1, 1: Q - G = 0.5, 0, -1,
    # bias -1/6, |error| 0.5. Episode B is truncated after rewards 1, 1; the critic's value at the final
    # observation (id 9) is 4, so G1 = 1 + 0.5 * 4 = 3 and G0 = 1 + 0.5 * 3 = 2.5; Q = 3, 3: Q - G = 0.5, 0.
    agent = TableAgent({0: [2.0], 1: [1.0], 2: [1.0], 3: [3.0], 4: [3.0], 9: [4.0]})
    out = value_accuracy(agent, [trace([0, 1, 2], [1, 0, 2], 5, True), trace([3, 4], [1, 1], 9, False)], 0.5)
    assert set(out) == set(COLUMNS)
    assert out["eval_q_bias"] == pytest.approx((-1 / 6 + 0.25) / 2)
    assert out["eval_q_abs_error"] == pytest.approx((0.5 + 0.25) / 2)
    assert out["eval_q_mean"] == pytest.approx((4 / 3 + 3) / 2)
    assert out["eval_return_discounted"] == pytest.approx((1.5 + 2.75) / 2)
    assert out["eval_q_bias_dim_min"] == out["eval_q_bias_dim_max"] == out["eval_q_bias"]  # one joint estimate


def test_per_dimension_estimates_each_and_their_mean():
    # One terminated episode, rewards 1, 1 with gamma 0.5: G = 1.5, 1. Dimension 0 says 2, 1 (bias 0.25),
    # dimension 1 says 1, 0 (bias -0.75); their mean 1.5, 0.5 has bias -0.25 and |error| 0.25.
    agent = TableAgent({0: [2.0, 1.0], 1: [1.0, 0.0]})
    out = value_accuracy(agent, [trace([0, 1], [1, 1], 0, True)], 0.5)
    assert out["eval_q_bias_dim_min"] == pytest.approx(-0.75) and out["eval_q_bias_dim_max"] == pytest.approx(0.25)
    assert out["eval_q_bias"] == pytest.approx(-0.25) and out["eval_q_abs_error"] == pytest.approx(0.25)


def test_an_agent_without_a_critic_leaves_the_columns_empty():
    out = value_accuracy(object(), [trace([0], [1], 0, True)], 0.99)
    assert set(out) == set(COLUMNS) and all(math.isnan(v) for v in out.values())
