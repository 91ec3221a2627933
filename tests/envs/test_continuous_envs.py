"""The continuous-action variant of FactorisedEnv: Box [-1, 1]^N rescaled to the env's bounds."""
import gymnasium
import numpy as np
import pytest
from gymnasium import spaces
from omegaconf import OmegaConf

from framework.envs import FactorisedEnv, make_env
from framework.errors import ConfigError


class _RecordingEnv(gymnasium.Env):
    """Box action low=[-2, 0], high=[2, 1]; remembers every action it is given."""

    observation_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float64)
    action_space = spaces.Box(np.array([-2.0, 0.0], np.float32), np.array([2.0, 1.0], np.float32))

    def __init__(self):
        self.actions = []

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return self.np_random.uniform(-1, 1, 3), {}

    def step(self, action):
        self.actions.append(np.array(action, copy=True))
        return np.zeros(3), 1.0, False, False, {}


if "TestContinuousRecording-v0" not in gymnasium.envs.registration.registry:
    gymnasium.register(id="TestContinuousRecording-v0", entry_point=_RecordingEnv, max_episode_steps=5)

RECORDING = OmegaConf.create({"suite": "gym", "id": "TestContinuousRecording-v0"})
CARTPOLE = OmegaConf.create({"suite": "dmc", "domain": "cartpole", "task": "swingup", "action_repeat": 8})


def test_box_actions_rescale_affinely_to_the_bounds():
    env = make_env(RECORDING, seed=0, action_space="continuous")
    assert isinstance(env, FactorisedEnv) and env.continuous
    assert env.action_space == spaces.Box(-1.0, 1.0, (2,), np.float32)
    env.reset()
    for a in ([-1, -1], [1, 1], [0, 0.5], [0.25, -0.5]):
        env.step(np.array(a, np.float32))
    got = np.array(env.env.unwrapped.actions)
    np.testing.assert_allclose(got, [[-2, 0], [2, 1], [0, 0.75], [0.5, 0.25]], rtol=0, atol=1e-7)
    assert got.dtype == np.float32
    assert "continuous" in repr(env) and "bins" not in repr(env)


@pytest.mark.parametrize("bad, error", [([1.5, 0.0], ValueError), ([0.0, np.nan], ValueError),
                                        ([0.0, 0.0, 0.0], ValueError), (np.array(["a", "b"]), TypeError)])
def test_bad_continuous_actions_rejected(bad, error):
    env = make_env(RECORDING, seed=0, action_space="continuous")
    env.reset()
    with pytest.raises(error):
        env.step(np.asarray(bad))


def test_same_observations_seeding_and_episode_ends_as_the_discrete_variant():
    discrete = make_env(CARTPOLE, seed=3)
    continuous = make_env(CARTPOLE, seed=3, action_space="continuous")
    assert (continuous.obs_dim, continuous.n_dims, continuous.max_episode_steps) == (
        discrete.obs_dim, discrete.n_dims, discrete.max_episode_steps)
    assert continuous.structure == discrete.structure
    for seed in (None, 11):
        o1, _ = discrete.reset(seed=seed)
        o2, _ = continuous.reset(seed=seed)
        np.testing.assert_array_equal(o1, o2)
        done, steps = False, 0
        while not done:  # bin 2 is +1, bin 0 is -1
            b = 2 if steps % 3 else 0
            r1 = discrete.step(np.array([b]))
            r2 = continuous.step(np.array([1.0 if b == 2 else -1.0], np.float32))
            np.testing.assert_array_equal(r1[0], r2[0])
            assert r1[1:4] == r2[1:4]
            done, steps = r1[2] or r1[3], steps + 1
        assert r2[3] and not r2[2] and steps == discrete.max_episode_steps  # time limit: truncation


def test_random_action_comes_from_the_given_rng_only():
    discrete = make_env(CARTPOLE, seed=0)
    continuous = make_env(RECORDING, seed=0, action_space="continuous")
    # discrete: exactly the loop's former warm-up draw
    np.testing.assert_array_equal(discrete.random_action(np.random.default_rng(1)),
                                  np.random.default_rng(1).integers(0, discrete.bins, discrete.n_dims))
    continuous.reset()
    before = continuous.np_random.bit_generator.state
    draws = np.stack([continuous.random_action(np.random.default_rng(i)) for i in range(200)])
    assert continuous.np_random.bit_generator.state == before
    assert draws.dtype == np.float32 and draws.shape == (200, 2)
    assert draws.min() >= -1 and draws.max() <= 1 and draws.min() < -0.9 and draws.max() > 0.9
    np.testing.assert_array_equal(continuous.random_action(np.random.default_rng(5)),
                                  continuous.random_action(np.random.default_rng(5)))


def test_unknown_action_space_is_a_config_error():
    with pytest.raises(ConfigError, match="action_space"):
        make_env(CARTPOLE, seed=0, action_space="box")
