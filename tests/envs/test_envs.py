"""Tests for framework.envs: discretisation, observations, seeding, episode ends, structure, errors."""
from __future__ import annotations

import itertools
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium import spaces
from omegaconf import OmegaConf

import framework.envs as envs
from framework.envs import EnvStructure, FactorisedEnv, make_env
from framework.errors import ConfigError

CONF_DIR = Path(envs.__file__).resolve().parent.parent / "conf" / "env"


def cfg(**kw):
    return OmegaConf.create(kw)


def dmc(domain, task, **kw):
    return cfg(suite="dmc", domain=domain, task=task, **kw)


# -- tiny custom gymnasium envs ---------------------------------------------------------------


class _RecordingBoxEnv(gymnasium.Env):
    """Box action low=[-2, 0], high=[2, 1]; remembers every action it is given."""

    observation_space = spaces.Box(-1.0, 1.0, shape=(2, 2), dtype=np.float64)
    action_space = spaces.Box(np.array([-2.0, 0.0], np.float32), np.array([2.0, 1.0], np.float32))

    def __init__(self):
        self.actions = []
        self.t = 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros((2, 2)), {}

    def step(self, action):
        self.actions.append(np.array(action, copy=True))
        self.t += 1
        return np.full((2, 2), float(self.t)), 1.0, False, False, {}


class _UnboundedEnv(_RecordingBoxEnv):
    action_space = spaces.Box(-np.inf, np.inf, shape=(2,), dtype=np.float32)


class _TerminatesAtThreeEnv(_RecordingBoxEnv):
    def step(self, action):
        obs, r, _, _, info = super().step(action)
        return obs, r, self.t >= 3, False, info


def _register(env_id, entry_point, **kw):
    if env_id not in gymnasium.envs.registration.registry:
        gymnasium.register(id=env_id, entry_point=entry_point, **kw)


_register("TestRecordingBox-v0", _RecordingBoxEnv, max_episode_steps=7)
_register("TestUnboundedBox-v0", _UnboundedEnv)
_register("TestTerminatesAtThree-v0", _TerminatesAtThreeEnv, max_episode_steps=3)


# -- discretisation -----------------------------------------------------------------------------


def test_bang_off_bang_bins():
    env = make_env(dmc("cartpole", "swingup"), seed=0)
    assert isinstance(env, FactorisedEnv) and isinstance(env, gymnasium.Env)
    assert env.bins == 3 and env.n_dims == 1
    assert env.bin_values.dtype == np.float32 and env.bin_values.shape == (1, 3)
    np.testing.assert_array_equal(env.bin_values, [[-1.0, 0.0, 1.0]])
    assert env.action_space == spaces.MultiDiscrete([3])


def test_asymmetric_bounds_pass_exact_values():
    env = make_env(cfg(suite="gym", id="TestRecordingBox-v0", bins=5), seed=0)
    np.testing.assert_array_equal(env.bin_values, [[-2, -1, 0, 1, 2], [0, 0.25, 0.5, 0.75, 1]])
    assert env.action_space == spaces.MultiDiscrete([5, 5])
    assert env.max_episode_steps == 7
    inner = env.env.unwrapped
    combos = list(itertools.product(range(5), range(5)))
    done = True
    for i, j in combos:
        if done:
            env.reset()
        _, _, term, trunc, _ = env.step(np.array([i, j]))
        done = term or trunc
        np.testing.assert_array_equal(inner.actions[-1], [-2 + i, 0.25 * j])
    assert len(inner.actions) == len(combos)
    # the dtype handed to the env is the env's own (float32 here)
    assert inner.actions[-1].dtype == np.float32


def test_bad_actions_rejected():
    env = make_env(cfg(suite="gym", id="TestRecordingBox-v0", bins=5), seed=0)
    env.reset()
    for bad in ([5, 0], [-1, 0], [0, 0, 0]):
        with pytest.raises(ValueError):
            env.step(np.array(bad))
    with pytest.raises(TypeError):
        env.step(np.array([0.0, 1.0]))


def test_non_mujoco_gym_structure_is_generic():
    env = make_env(cfg(suite="gym", id="TestRecordingBox-v0"), seed=0)
    assert env.structure == EnvStructure(actuator_names=("a0", "a1"), actuator_bodies=None, body_parents=None)
    with pytest.raises(ConfigError, match="MuJoCo"):
        env.structure.tree_distance("a", "b")
    obs, _ = env.reset()  # (2, 2) float64 observation is flattened to float32 (4,)
    assert obs.dtype == np.float32 and obs.shape == (4,) and env.obs_dim == 4


# -- observations -------------------------------------------------------------------------------


@pytest.mark.parametrize("domain,task,obs_dim,n_dims", [("cheetah", "run", 17, 6), ("cartpole", "swingup", 5, 1)])
def test_dmc_observations(domain, task, obs_dim, n_dims):
    env = make_env(dmc(domain, task), seed=1)
    assert env.obs_dim == obs_dim and env.n_dims == n_dims
    assert env.observation_space.shape == (obs_dim,) and env.observation_space.dtype == np.float32
    obs, _ = env.reset()
    assert obs.dtype == np.float32 and obs.shape == (obs_dim,)
    obs2, *_ = env.step(np.zeros(n_dims, dtype=np.int64))
    assert obs2.dtype == np.float32 and obs2.shape == (obs_dim,)
    assert obs2 is not obs and not np.shares_memory(obs, obs2)


def test_dmc_flattening_order():
    env = make_env(dmc("cheetah", "run"), seed=2)
    obs, _ = env.reset()
    obs, *_ = env.step(np.array([2, 0, 1, 2, 0, 1]))
    d = env.physics.data
    # cheetah's observation dict is position (qpos without rootx), then velocity (qvel)
    expected = np.concatenate([d.qpos[1:], d.qvel]).astype(np.float32)
    np.testing.assert_array_equal(obs, expected)


# -- seeding ------------------------------------------------------------------------------------


def _rollout(env, seed, actions):
    obs, _ = env.reset(seed=seed)
    out_obs, out_rew = [obs], []
    for a in actions:
        obs, r, term, trunc, _ = env.step(a)
        out_obs.append(obs)
        out_rew.append(r)
        if term or trunc:
            break
    return np.stack(out_obs), np.array(out_rew)


@pytest.mark.parametrize("env_cfg", [dmc("cartpole", "swingup"), cfg(suite="gym", id="Pendulum-v1")])
def test_seeding(env_cfg):
    env = make_env(env_cfg, seed=0)
    actions = np.random.default_rng(0).integers(0, env.bins, size=(30, env.n_dims))
    obs_a, rew_a = _rollout(env, 5, actions)
    _rollout(env, 6, actions[::-1])  # disturb the env in between
    obs_b, rew_b = _rollout(env, 5, actions)
    np.testing.assert_array_equal(obs_a, obs_b)
    np.testing.assert_array_equal(rew_a, rew_b)
    # a fresh env seeded by make_env gives the same first episode as reset(seed=...)
    fresh = make_env(env_cfg, seed=5)
    first, _ = fresh.reset()
    np.testing.assert_array_equal(first, obs_a[0])
    # different seeds give different starts
    obs_c, _ = _rollout(env, 7, actions)
    assert not np.array_equal(obs_a[0], obs_c[0])
    # reset() without a seed continues the env's own RNG
    unseeded_1, _ = env.reset()
    unseeded_2, _ = env.reset()
    assert not np.array_equal(unseeded_1, unseeded_2)
    assert not np.array_equal(unseeded_1, obs_c[0])


# -- episode ends -------------------------------------------------------------------------------


def test_dmc_time_limit_is_truncation():
    env = make_env(dmc("pendulum", "swingup", action_repeat=1000), seed=0)
    assert env.max_episode_steps == 1
    env.reset()
    _, _, term, trunc, info = env.step([1])
    assert trunc is True and term is False and info["env_steps"] == 1000
    with pytest.raises(RuntimeError):
        env.step([1])


def test_dmc_action_repeat_stops_at_episode_end():
    env = make_env(dmc("pendulum", "swingup", action_repeat=3), seed=0)
    assert env.max_episode_steps == 334  # ceil(1000 / 3)
    env.reset()
    for t in range(1, 335):
        _, _, term, trunc, info = env.step([2])
        assert not term
        assert trunc == (t == 334)
        assert info["env_steps"] == (1 if t == 334 else 3)


def test_action_repeat_sums_rewards():
    actions = np.random.default_rng(3).integers(0, 3, size=(40, 6))
    one = make_env(dmc("cheetah", "run"), seed=0)
    two = make_env(dmc("cheetah", "run", action_repeat=2), seed=0)
    obs1, rew1 = _rollout(one, 11, np.repeat(actions, 2, axis=0))
    obs2, rew2 = _rollout(two, 11, actions)
    assert rew1.std() > 0
    np.testing.assert_allclose(rew2, rew1[0::2] + rew1[1::2], rtol=1e-12)
    np.testing.assert_array_equal(obs2, obs1[0::2])


def test_dmc_zero_discount_is_termination():
    env = make_env(dmc("cartpole", "balance"), seed=0)
    env.reset()
    env.step([1])
    env.env.task.get_termination = lambda physics: 0.0
    _, _, term, trunc, _ = env.step([1])
    assert term is True and trunc is False


def test_gym_action_repeat_and_time_limit():
    env = make_env(cfg(suite="gym", id="TestRecordingBox-v0", action_repeat=3), seed=0)
    assert env.max_episode_steps == 3  # ceil(7 / 3)
    env.reset()
    results = [env.step(np.array([1, 1]))[1:] for _ in range(3)]
    assert [r[0] for r in results] == [3.0, 3.0, 1.0]  # rewards summed, last step cut short
    assert [(r[1], r[2]) for r in results] == [(False, False), (False, False), (False, True)]
    assert [r[3]["env_steps"] for r in results] == [3, 3, 1]
    assert len(env.env.unwrapped.actions) == 7


def test_gym_termination_at_time_limit_is_termination():
    env = make_env(cfg(suite="gym", id="TestTerminatesAtThree-v0"), seed=0)
    env.reset()
    ends = [env.step(np.array([0, 0]))[2:4] for _ in range(3)]
    assert ends == [(False, False), (False, False), (True, False)]


def test_hopper_falling_terminates():
    env = make_env(cfg(suite="gym", id="Hopper-v5"), seed=0)
    assert env.max_episode_steps == 1000
    env.reset()
    for t in range(200):
        _, _, term, trunc, _ = env.step(np.zeros(3, dtype=np.int64))  # full negative torque
        if term or trunc:
            break
    assert term is True and trunc is False and t < 100


# -- structure ----------------------------------------------------------------------------------


def test_cheetah_structure():
    s = make_env(dmc("cheetah", "run"), seed=0).structure
    names = ("bthigh", "bshin", "bfoot", "fthigh", "fshin", "ffoot")
    assert s.actuator_names == names
    assert s.actuator_bodies == names
    assert s.body_parents == {
        "world": None,
        "torso": "world",
        "bthigh": "torso",
        "bshin": "bthigh",
        "bfoot": "bshin",
        "fthigh": "torso",
        "fshin": "fthigh",
        "ffoot": "fshin",
    }
    # bthigh - torso - fthigh
    assert s.tree_distance("bthigh", "fthigh") == 2
    # bfoot - bshin - bthigh - torso - fthigh - fshin - ffoot
    assert s.tree_distance("bfoot", "ffoot") == 6
    assert s.tree_distance("ffoot", "world") == 4
    assert s.tree_distance("bshin", "bfoot") == 1
    assert s.tree_distance("fshin", "fshin") == 0
    assert s.tree_distance("bshin", "fthigh") == 3
    m = s.actuator_tree_distances()
    assert m.shape == (6, 6) and m[0, 3] == 2 and m[2, 5] == 6 and m[1, 4] == 4 and (np.diag(m) == 0).all()
    with pytest.raises(KeyError):
        s.tree_distance("bthigh", "nose")


def kinematic_ancestors_come_first(structure, order):
    position = {i: p for p, i in enumerate(order)}
    bodies, pairs = structure.actuator_bodies, 0
    for i, body in enumerate(bodies):
        for j, other in enumerate(bodies):
            if other != body and other in structure._ancestors(body):  # j drives an ancestor of i's body
                assert position[j] < position[i], (structure.actuator_names[j], structure.actuator_names[i])
                pairs += 1
    return pairs


def test_kinematic_order_puts_parents_before_children():
    cheetah = make_env(dmc("cheetah", "run"), seed=0).structure
    order = cheetah.kinematic_order()
    assert sorted(order) == list(range(6))
    assert kinematic_ancestors_come_first(cheetah, order) == 6  # thigh < shin < foot on both legs
    with pytest.raises(AssertionError):  # the check bites: children before parents
        kinematic_ancestors_come_first(cheetah, order[::-1])
    # actuators listed child first: the order is the depth-first walk, torso's legs in body order
    listed = EnvStructure(actuator_names=("foot", "thigh", "arm"), actuator_bodies=("foot", "thigh", "arm"),
                          body_parents={"world": None, "torso": "world", "thigh": "torso", "foot": "thigh",
                                        "arm": "torso"})
    assert listed.kinematic_order() == [1, 0, 2]
    with pytest.raises(ConfigError, match="no body tree"):
        EnvStructure(actuator_names=("a0", "a1")).kinematic_order()


def test_tendon_actuator_body_is_proximal_joint_body():
    s = make_env(dmc("quadruped", "walk"), seed=0).structure
    # tendon lift_front_left couples pitch_front_left (body hip_front_left) and ankle_front_left
    i = s.actuator_names.index("lift_front_left")
    assert s.actuator_bodies[i] == "hip_front_left"
    assert len(s.actuator_bodies) == 12 and all(b in s.body_parents for b in s.actuator_bodies)


def test_hopper_gym_structure():
    s = make_env(cfg(suite="gym", id="Hopper-v5"), seed=0).structure
    assert s.actuator_names == ("thigh_joint", "leg_joint", "foot_joint")  # unnamed actuators
    assert s.actuator_bodies == ("thigh", "leg", "foot")
    assert s.body_parents["thigh"] == "torso" and s.body_parents["world"] is None
    assert s.tree_distance("foot", "torso") == 3


# -- bad input ----------------------------------------------------------------------------------

BAD_INPUTS = [
    (dmc("cheetah", "run", bins=1), "env.bins", "env.bins must be an integer >= 2, got 1"),
    (dmc("cheetah", "run", bins=2.5), "env.bins", None),
    (dmc("cheetah", "run", bins=True), "env.bins", None),
    (cfg(suite="gym", id="Pendulum-v1", bins=0), "env.bins", None),
    (dmc("cheetah", "run", action_repeat=0), "env.action_repeat", "env.action_repeat must be an integer >= 1"),
    (cfg(suite="gym", id="Pendulum-v1", action_repeat=-2), "env.action_repeat", None),
    (cfg(suite="mujoco"), "env.suite", None),
    (cfg(bins=3), "env.suite", None),
    (dmc("cheetahh", "run"), "env.domain", "(did you mean cheetah?)"),
    (dmc("cheetah", "walk"), "env.task", "allowed: run"),
    (cfg(suite="dmc", domain="cheetah"), "env.task", None),
    (dmc("cheetah", "run", id="Hopper-v5"), "env.id", None),
    (cfg(suite="gym", id="Foo-v9"), "env.id", "env.id 'Foo-v9' is not a registered gymnasium id"),
    (cfg(suite="gym", id="Hoper-v5"), "env.id", "close matches: Hopper-v5"),
    (cfg(suite="gym", id=None), "env.id", "env.id is required with env=gym, e.g. env=gym env.id=Pendulum-v1"),
    (cfg(suite="gym"), "env.id", "env.id is required with env=gym"),
    (cfg(suite="gym", id="nosuchmodule_xyz:Env-v0"), "env.id", "cannot import module"),
    (cfg(suite="gym", id="Pendulum-v1", domain="cheetah"), "env.domain", None),
    (
        cfg(suite="gym", id="CartPole-v1"),
        "env.id",
        "env.id 'CartPole-v1' has action space Discrete(2); only Box action spaces can be discretised",
    ),
    (cfg(suite="gym", id="TestUnboundedBox-v0"), "env.id", "unbounded action space"),
]


@pytest.mark.parametrize("env_cfg,key,text", BAD_INPUTS)
def test_bad_input_one_line_config_error(env_cfg, key, text):
    with pytest.raises(ConfigError) as err:
        make_env(env_cfg, seed=0)
    msg = str(err.value)
    assert "\n" not in msg and key in msg, msg
    if text is not None:
        assert text in msg, msg


def test_cheap_checks_come_before_building(monkeypatch):
    from framework.envs import dmc as dmc_module

    def boom(*a, **k):
        raise AssertionError("env was built before the config was checked")

    monkeypatch.setattr(dmc_module.DMCEnv, "__init__", boom)
    monkeypatch.setattr(gymnasium, "make", boom)
    for bad in (dmc("cheetah", "run", bins=1), dmc("cheetah", "run", action_repeat=0), dmc("nope", "run")):
        with pytest.raises(ConfigError):
            make_env(bad, seed=0)
    for bad in (cfg(suite="gym", id="Foo-v9"), cfg(suite="gym"), cfg(suite="gym", id="Hopper-v5", bins=1)):
        with pytest.raises(ConfigError):
            make_env(bad, seed=0)


def test_plain_mapping_config():
    env = make_env({"suite": "dmc", "domain": "cartpole", "task": "balance", "bins": 4}, seed=0)
    np.testing.assert_allclose(env.bin_values, [[-1, -1 / 3, 1 / 3, 1]], rtol=1e-6)


# -- config files -------------------------------------------------------------------------------

DMC_CONFS = [
    "finger_spin", "fish_swim", "cheetah_run", "walker_walk", "walker_run", "quadruped_walk",
    "quadruped_run", "humanoid_stand", "humanoid_walk", "humanoid_run", "dog_walk", "dog_trot",
    "dog_run", "cartpole_swingup", "cartpole_balance", "reacher_easy", "hopper_hop",
    "pendulum_swingup", "acrobot_swingup", "ball_in_cup_catch",
]  # fmt: skip


def test_config_files():
    from framework.envs.dmc import _check_domain_task

    found = {p.stem for p in CONF_DIR.glob("*.yaml")}
    assert found == set(DMC_CONFS) | {"gym"} | {f"coord_{s}" for s in ("pairs", "chain", "hub", "blocks")} | {
        f"game_{g}" for g in ("climbing", "penalty", "xor")}  # test_coord.py, test_games.py
    for name in DMC_CONFS:
        c = OmegaConf.load(CONF_DIR / f"{name}.yaml")
        assert set(c) == {"suite", "domain", "task", "bins", "action_repeat", "action_cost"}, name
        assert c.suite == "dmc" and c.bins == 3 and c.action_repeat == 1 and c.action_cost == 0
        assert f"{c.domain}_{c.task}" == name
        assert _check_domain_task(c) == (c.domain, c.task)
    g = OmegaConf.load(CONF_DIR / "gym.yaml")
    assert set(g) == {"suite", "id", "bins", "action_repeat", "action_cost"} and g.suite == "gym" and g.id is None
    with pytest.raises(ConfigError, match="env.id is required"):
        make_env(g, seed=0)
    env = make_env(OmegaConf.merge(g, {"id": "Pendulum-v1"}), seed=0)
    assert env.n_dims == 1 and env.obs_dim == 3
    np.testing.assert_array_equal(env.bin_values, [[-2, 0, 2]])
