"""The online source: warm-up and exploration draws, episode seeds, and what a mid-episode checkpoint resumes to."""
import numpy as np

from framework.envs import make_env
from framework.sources import TRAIN_EPISODES, OnlineSource, episode_seed, epsilon_at
from tests.helpers import make_cfg
from tests.helpers import TINY_RUN as TINY


class ZeroAgent:
    def act(self, obs, epsilon, rng):
        return np.zeros(1, np.int64)


def source_for(cfg):
    env = make_env(cfg.env, episode_seed(cfg.seed, TRAIN_EPISODES, 0))
    return OnlineSource(cfg, env, ZeroAgent())


def test_episodes_take_their_own_seeds_and_a_mid_episode_checkpoint_resumes_with_the_next():
    cfg = make_cfg(*TINY, "warmup_steps=1000")
    source = source_for(cfg)
    for step in range(130):  # one 125-step episode and 5 steps of the next
        source.advance(step)
    # n_step=3: the last 2 transitions wait for their window; the 3 before them are stored.
    assert source.episodes == 1 and source.obs is not None and len(source.buffer._pending) == 2
    assert len(source.buffer) == 128
    first_obs_of_episode_1, _ = source_for(cfg).env.reset(seed=episode_seed(cfg.seed, TRAIN_EPISODES, 1))
    np.testing.assert_array_equal(source.buffer.obs[125], first_obs_of_episode_1)

    resumed = source_for(cfg)
    resumed.load_state_dict(source.state_dict())
    # The cut episode is over: its last transitions are stored, and the next episode is episode 2.
    assert resumed.obs is None and not resumed.buffer._pending and len(resumed.buffer) == 130
    assert resumed.episodes == 2
    resumed.advance(130)
    episode_2_start, _ = source_for(cfg).env.reset(seed=episode_seed(cfg.seed, TRAIN_EPISODES, 2))
    np.testing.assert_array_equal(resumed.buffer._pending[0][0], episode_2_start)


def test_updates_wait_for_warm_up_and_a_full_batch():
    cfg = make_cfg(*TINY, "warmup_steps=10", "batch_size=32")
    source = source_for(cfg)
    ready = []
    for step in range(40):
        source.advance(step)
        ready.append(source.can_update(step + 1))
    # n_step=3: after s steps the buffer holds s-2 transitions, so 32 only after 34 steps.
    assert ready.index(True) == 33 and all(ready[33:])
    assert (source.buffer.action[10:30] == 0).all()  # after warm-up the agent acts


def test_epsilon_decays_to_its_floor():
    cfg = make_cfg("explore.epsilon_start=1.0", "explore.epsilon_decay=0.5", "explore.epsilon_min=0.1")
    assert [epsilon_at(cfg, s) for s in (0, 1, 2, 3, 4)] == [1.0, 0.5, 0.25, 0.125, 0.1]
