"""The dataset source: replay filled once, batches without a per-transition loop, checkpoint names the data."""
import numpy as np
import pytest

from framework.datasets import store
from framework.datasets.source import DatasetSource
from framework.errors import ConfigError
from tests.helpers import make_cfg
from tests.helpers import ENV_KEYS, collect


@pytest.fixture
def written(tmp_path):
    from framework.envs import make_env

    env = make_env(make_cfg(*ENV_KEYS).env, 0)
    episode_obs, episodes, _ = collect(env, 2, np.random.default_rng(1))
    store.write("cartpole_swingup-expert-v0", tmp_path, episode_obs, episodes, obs_dim=env.obs_dim,
                action_low=env.action_low, action_high=env.action_high, ref_min_score=10.0, ref_max_score=110.0,
                framework_meta={"level": "expert"}, description="t")
    return tmp_path, env, episodes, episode_obs


def source_for(root, env, *overrides):
    cfg = make_cfg("algo=bc", *ENV_KEYS, "dataset=cartpole_swingup-expert-v0", f"offline.data_path={root}",
                   "n_step=1", *overrides)
    return DatasetSource(cfg, env, agent=None)


def test_batches_come_from_the_dataset_normalised_and_reproducible(written):
    root, env, episodes, _ = written
    a, b = source_for(root, env), source_for(root, env)
    assert len(a.buffer) == len(episodes) == 250 and a.advance(0) and a.can_update(0)
    batch = a.sample(64)
    np.testing.assert_array_equal(batch["obs"].numpy(), b.sample(64)["obs"].numpy())  # seeded
    mean, std = episodes.obs.mean(0), episodes.obs.std(0) + 1e-3
    rows = [(np.abs(((episodes.obs - mean) / std) - o).max(1).min()) for o in batch["obs"].numpy()]
    assert max(rows) < 1e-5  # every sampled state is a normalised dataset state
    np.testing.assert_allclose(a.eval_obs(episodes.obs[3]), (episodes.obs[3] - mean) / std, rtol=1e-5)
    raw = source_for(root, env, "offline.normalise_states=false")
    obs = episodes.obs[3].copy()
    assert raw.eval_obs(obs) is obs


def test_normalised_score_uses_the_datasets_reference_returns(written):
    root, env, *_ = written
    assert source_for(root, env).eval_columns(np.array([50.0, 70.0])) == {"normalised_score": 50.0}


def test_checkpoint_records_the_dataset_not_its_arrays_and_resume_refuses_a_changed_one(written):
    root, env, episodes, episode_obs = written
    src = source_for(root, env)
    src.sample(8)
    state = src.state_dict()
    assert set(state) == {"dataset", "rng"} and state["dataset"]["checksum"] == src.dataset.checksum
    fresh = source_for(root, env)
    fresh.load_state_dict(state)
    np.testing.assert_array_equal(fresh.sample(8)["obs"].numpy(), src.sample(8)["obs"].numpy())
    changed = store.Episodes(episodes.obs, episodes.next_obs, episodes.action, episodes.reward * 2,
                             episodes.terminated, episodes.truncated, episodes.lengths)
    store.write("cartpole_swingup-expert-v0", root, episode_obs, changed, obs_dim=env.obs_dim,
                action_low=env.action_low, action_high=env.action_high, ref_min_score=10.0, ref_max_score=110.0,
                framework_meta={"level": "expert"}, description="t", overwrite=True)
    with pytest.raises(ConfigError, match="changed since the checkpoint was written"):
        source_for(root, env).load_state_dict(state)
