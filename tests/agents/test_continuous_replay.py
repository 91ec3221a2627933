"""ReplayBuffer with float actions (continuous agents)."""
import numpy as np
import pytest
import torch

from framework.replay import ReplayBuffer


def test_float_actions_stored_sampled_and_checkpointed():
    buf = ReplayBuffer(10, 2, 3, n_step=1, gamma=0.9, action_dtype=np.float32)
    actions = [np.array([0.25, -0.5, 1.0], np.float32) * (i + 1) / 4 for i in range(4)]
    for i, a in enumerate(actions):
        buf.add(np.full(2, i, np.float32), a, 1.0, np.full(2, i + 1, np.float32), False, i == 3)
    batch = buf.sample(8, np.random.default_rng(0))
    assert batch["action"].dtype == torch.float32
    for obs, action in zip(batch["obs"], batch["action"]):
        np.testing.assert_array_equal(action.numpy(), actions[int(obs[0])])
    twin = ReplayBuffer(10, 2, 3, n_step=1, gamma=0.9, action_dtype=np.float32)
    twin.load_state_dict(buf.state_dict())
    np.testing.assert_array_equal(twin.action[:4], np.stack(actions))
    discrete = ReplayBuffer(10, 2, 3, n_step=1, gamma=0.9)
    with pytest.raises(ValueError, match="action dtype"):
        discrete.load_state_dict(buf.state_dict())


def test_n_step_with_float_actions():
    buf = ReplayBuffer(10, 1, 1, n_step=3, gamma=0.5, action_dtype=np.float32)
    for t in range(3):
        buf.add(np.array([t], np.float32), np.array([0.1 * t], np.float32), 1.0, np.array([t + 1], np.float32),
                False, False)
    assert len(buf) == 1 and buf.reward[0] == pytest.approx(1.75) and buf.discount[0] == pytest.approx(0.125)
    assert buf.action[0, 0] == np.float32(0.0)
