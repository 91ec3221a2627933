"""Growing action resolution (framework/resolution.py): nested grids, the active-bin mask seen by every
consumer of the critics' and the actor's outputs, the schedules, and the level as resumable state.

The consumer tests poison the networks: every inactive bin's raw output is raised by POISON, so a
consumer that read an inactive bin would pick it, give it probability, or return a value near POISON."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import torch
import torch.nn.functional as F
from omegaconf import OmegaConf

from framework.actor import with_epsilon_noise
from framework.agents.template import Agent, actor_diagnostics
from framework.build import check_buildable
from framework.config import validate
from framework.envs import make_env
from framework.errors import ConfigError
from framework.losses.bc import cross_entropy_to_actions
from framework.losses.cql import cql_penalty
from framework.interfaces import UpdateContext
from framework.resolution import MASKED, Resolution, level_indices, mask_inactive, uniform_bins
from framework.rules.greedy import critic_greedy
from framework.rules.iql import extract_actions
from framework.train import Trainer
from tests.helpers import TINY_RUN, assert_one_line_error, learning_columns, make_cfg, run_cli

CPU = torch.device("cpu")
OBS_DIM, N, FINEST = 3, 2, 9
LEVELS = "resolution.levels=[2,3,5,9]"
POISON = 100.0
ACTIVE0 = {0, 8}  # level 0 of [2, 3, 5, 9]: {-1, +1}


def bin_table(bins: int = FINEST) -> np.ndarray:
    return np.tile(np.linspace(-1, 1, bins, dtype=np.float32), (N, 1))


def growing_agent(*overrides: str, strategy: torch.Tensor | None = None, device: torch.device = CPU) -> Agent:
    """An agent on a 9-bin grid at level 0 of [2, 3, 5, 9], its inactive bins' raw outputs poisoned."""
    torch.manual_seed(0)
    cfg = make_cfg("env.bins=9", LEVELS, "critic.ensemble=2", "critic.hidden=16", "actor.hidden=16",
                   "batch_size=8", *overrides)
    mask = torch.zeros(N, N, dtype=torch.bool) if strategy is None else strategy
    agent = Agent(cfg, OBS_DIM, bin_table(), mask, device)
    poison(agent)
    return agent


def poison(agent: Agent) -> None:
    inactive = ~agent.resolution.active_bins().to(agent.device)
    for critic in (agent.critic, agent.critic_target):
        raw = critic._all_bins
        critic._all_bins = lambda obs, values=None, raw=raw: raw(obs, values) + POISON * inactive
    if agent.actor is not None:
        with torch.no_grad():
            agent.actor.net[-1].bias.view(N, FINEST)[:, inactive] += POISON


def obs_batch(b: int = 64, device: torch.device = CPU) -> torch.Tensor:
    return torch.randn(b, OBS_DIM, generator=torch.Generator().manual_seed(1)).to(device)


def active_batch(agent: Agent, b: int = 8) -> dict[str, torch.Tensor]:
    rng = np.random.default_rng(0)
    active = agent.resolution.active_indices()
    return {"obs": torch.randn(b, OBS_DIM), "action": torch.as_tensor(active[rng.integers(0, len(active), (b, N))]),
            "reward": torch.randn(b), "discount": torch.full((b,), 0.97), "next_obs": torch.randn(b, OBS_DIM)}


def bins_of(actions) -> set[int]:
    if isinstance(actions, torch.Tensor):
        actions = actions.cpu()
    return set(np.asarray(actions).flatten().tolist())


# -- nested grids and the bad input ------------------------------------------------------------
def test_each_level_is_a_subset_of_the_next_and_its_values_are_its_own_linspace():
    levels = [2, 3, 5, 9]
    grid = np.linspace(-1, 1, 9)
    assert [level_indices(levels, 9, j).tolist() for j in range(4)] == [[0, 8], [0, 4, 8], [0, 2, 4, 6, 8],
                                                                      list(range(9))]
    for j, bins in enumerate(levels):
        np.testing.assert_allclose(grid[level_indices(levels, 9, j)], np.linspace(-1, 1, bins), atol=1e-12)
        if j:
            assert set(level_indices(levels, 9, j - 1)) <= set(level_indices(levels, 9, j))


@pytest.mark.parametrize("overrides, fragment", [
    (["resolution.levels=[3,2]", "env.bins=2"], "increasing"),
    (["resolution.levels=[3,4]", "env.bins=4"], "nested"),
    (["resolution.levels=[1,3]"], "start at 2"),
    (["resolution.levels=[2,3,5,9]"], "must end at env.bins=3"),
    (["resolution.levels=[2,3,5,9]", "env.bins=null"], "must end at env.bins=3"),  # null: the env's default 3
    (["resolution.levels=[2,3,5,9]", "env.bins=9", "resolution.grow_at=[100,200]"], "one step per growth"),
    (["resolution.levels=[2,3,5,9]", "env.bins=9", "resolution.grow_at=[300,200,400]"], "increasing order"),
    (["resolution.levels=[2,3]", "resolution.schedule=sometimes"], "resolution.schedule"),
    (["resolution.levels=[2,3]", "resolution.schedule=adaptive", "resolution.grow_at=[5]"], "linear schedule"),
    (["env.action_cost=-0.1"], "env.action_cost"),
    (["algo=td3", "resolution.levels=[2,3]"], "continuous"),
    (["algo=sac", "resolution.levels=[2,3]"], "continuous"),
])
def test_bad_resolution_input_is_one_line_naming_the_key(overrides, fragment):
    with pytest.raises(ConfigError, match=fragment):
        cfg = make_cfg(*overrides)
        validate(cfg)
        check_buildable(cfg)  # the env's own keys, checked when a config is composed


def test_bad_resolution_input_exits_2_before_any_work(tmp_path):
    result = run_cli("resolution.levels=[3,4]", "env.bins=4", f"out_dir={tmp_path / 'run'}")
    assert_one_line_error(result, "resolution.levels", "nested")
    assert not (tmp_path / "run").exists()


def test_a_growth_step_past_total_steps_is_allowed_and_comes_once_a_resume_extends_the_run_past_it():
    cfg = make_cfg("resolution.levels=[2,3]", "total_steps=100", "resolution.grow_at=[500]")
    validate(cfg)  # no ConfigError
    res = Resolution(cfg.resolution, 3, cfg.total_steps, cfg.warmup_steps)
    assert grown_steps(res, range(1, 101)) == [] and res.bins == 2  # this run ends at its first level
    assert grown_steps(res, range(101, 1001)) == [500] and res.bins == 3  # extended to 1000 steps


def test_a_dataset_run_takes_no_growth():
    cfg = make_cfg("algo=decqn_cql", "dataset=some-dataset-v0", "resolution.levels=[2,3]")
    with pytest.raises(ConfigError, match="offline"):
        validate(cfg)


# -- the mask where outputs are formed, and every consumer ----------------------------------------
def test_outputs_mask_inactive_bins_and_a_fixed_grid_adds_nothing(device):
    agent = growing_agent("algo=decqn", device=device)
    obs = obs_batch(device=device)
    q = agent.critic(obs)
    assert (q[..., [1, 2, 3, 4, 5, 6, 7]] == MASKED).all() and (q[..., [0, 8]] > MASKED).all()
    logits = torch.randn(4, 3)
    assert mask_inactive(logits, None) is logits
    fixed = Agent(make_cfg("algo=decqn", "critic.ensemble=2"), OBS_DIM, bin_table(3), torch.zeros(N, N, dtype=bool),
                  device)
    assert fixed.resolution is None and fixed.critic.active_bins is None
    assert torch.equal(fixed.critic(obs), fixed.critic._all_bins(obs))


@pytest.mark.parametrize("algo", ["decqn", "dac_ac", "dac_ddpg"])
def test_greedy_action_never_picks_an_inactive_bin(algo, device):
    strategy = None if algo == "decqn" else (~torch.eye(N, dtype=torch.bool) if algo == "dac_ac"
                                             else torch.ones(N, N, dtype=torch.bool))
    agent = growing_agent(f"algo={algo}", strategy=strategy, device=device)
    picked = [agent.act(o.numpy(), evaluate=True) for o in obs_batch(32)]
    assert bins_of(picked) <= ACTIVE0
    # the critic's own greedy action: best responses (dac_ac) and own-consistent utilities (dac_ddpg's full)
    assert bins_of(critic_greedy(agent, obs_batch(32, device))) <= ACTIVE0


def test_epsilon_greedy_explores_every_active_bin_and_no_other(device):
    agent = growing_agent("algo=decqn", device=device)
    rng = np.random.default_rng(0)
    explored = [agent.act(o.numpy(), epsilon=1.0, rng=rng) for o in obs_batch(64)]
    assert bins_of(explored) == ACTIVE0
    # a fixed grid's noise: a replaced dimension takes rng.integers(0, bins), drawn after the coin flips
    greedy = np.zeros(6, np.int64)
    rng = np.random.default_rng(5)
    explore = rng.random(6) < 0.7
    expected = np.where(explore, rng.integers(0, 9, 6), greedy)
    assert np.array_equal(with_epsilon_noise(greedy, 0.7, np.random.default_rng(5), 9), expected)


def test_uniform_bins_draws_active_bins_only_and_a_fixed_grids_numbers_where_all_are_active():
    level1 = schedule()
    level1.grow(1)  # [0, 4, 8]
    drawn = uniform_bins(np.random.default_rng(0), 600, 9, level1)
    assert bins_of(drawn) == {0, 4, 8}
    # the same numbers as the index rng.integers(0, 3) picks among the active bins
    assert np.array_equal(drawn, np.array([0, 4, 8])[np.random.default_rng(0).integers(0, 3, 600)])
    # at the finest level every bin is active: the draws of a fixed grid, rng.integers(0, bins)
    finest = schedule()
    for step in (1, 2, 3):
        finest.grow(step)
    assert np.array_equal(uniform_bins(np.random.default_rng(3), 50, 9, finest),
                          np.random.default_rng(3).integers(0, 9, 50))
    assert np.array_equal(uniform_bins(np.random.default_rng(3), 50, 9), np.random.default_rng(3).integers(0, 9, 50))


def test_warm_up_actions_are_the_agents_active_bins_and_the_env_draws_its_own_grid(tmp_path):
    trainer = Trainer(make_cfg(*TINY_RUN, "algo=decqn", "env.bins=5", "resolution.levels=[3,5]",
                               "resolution.grow_at=[1000]", "warmup_steps=100", "total_steps=100"), tmp_path)
    trainer.train()
    buffer = trainer.source.buffer
    assert len(buffer) > 90 and bins_of(buffer.action[:len(buffer)]) == {0, 2, 4}  # level 0 of [3, 5]: never 1, 3
    env = make_env(OmegaConf.create({"suite": "dmc", "domain": "cheetah", "task": "run", "bins": 9}), 0)
    assert np.array_equal(env.random_action(np.random.default_rng(3)), np.random.default_rng(3).integers(0, 9, 6))


def test_decqn_joint_target_maxes_over_active_bins_only(device):
    agent = growing_agent("algo=decqn", device=device)
    next_obs = obs_batch(device=device)
    raw = agent.critic_target._all_bins(next_obs).mean(0)  # poisoned: inactive bins ~ +100
    expected = raw[..., [0, 8]].max(-1).values
    assert torch.allclose(agent.rule.next_values(next_obs), expected)
    assert (agent.rule.next_values(next_obs) < POISON / 2).all()


@pytest.mark.parametrize("algo", ["dac_ac", "dac_ddpg"])
def test_per_dimension_targets_never_bootstrap_from_an_inactive_bin(algo, device):
    strategy = ~torch.eye(N, dtype=torch.bool) if algo == "dac_ac" else torch.ones(N, N, dtype=torch.bool)
    for own in ("max", "picked"):
        agent = growing_agent(f"algo={algo}", f"actor.own_next_value={own}", strategy=strategy, device=device)
        assert (agent.rule.next_values(obs_batch(device=device)).abs() < POISON / 2).all()


def test_dac_ac_labels_and_soft_labels_never_name_an_inactive_bin(device):
    agent = growing_agent("algo=dac_ac", strategy=~torch.eye(N, dtype=torch.bool), device=device)
    obs = obs_batch(device=device)
    assert bins_of(agent.rule.logits_and_labels(obs)[1]) <= ACTIVE0
    _, loss = agent.rule.actor_logits_and_loss(obs)
    assert torch.isfinite(loss) and bins_of(agent.rule.steered_bins) <= ACTIVE0
    soft = growing_agent("algo=dac_ac", "actor.imitation_tau=0.5", strategy=~torch.eye(N, dtype=torch.bool),
                         device=device)
    labels = soft.rule.logits_and_labels(obs)[1]
    assert (labels[..., [1, 2, 3, 4, 5, 6, 7]] == 0).all() and torch.allclose(labels.sum(-1).cpu(), torch.ones(64, N))
    _, soft_loss = soft.rule.actor_logits_and_loss(obs)
    soft_loss.backward()
    assert torch.isfinite(soft_loss) and all(torch.isfinite(p.grad).all() for p in soft.actor.parameters())


def test_actor_gives_inactive_bins_exactly_zero_probability_and_never_samples_them(device):
    agent = growing_agent("algo=dac_ac", strategy=~torch.eye(N, dtype=torch.bool), device=device)
    logits = agent.actor(obs_batch(device=device))
    assert (logits.softmax(-1)[..., [1, 2, 3, 4, 5, 6, 7]] == 0).all()
    torch.manual_seed(0)
    assert bins_of(agent.actor.sample(obs_batch(512, device))) == ACTIVE0
    assert bins_of(agent.actor.greedy(obs_batch(device=device))) <= ACTIVE0
    assert bins_of(agent.actor.sample_from_logits(logits / 0.3)) <= ACTIVE0  # actor.behaviour_temperature
    # the entropy diagnostic is that of the active bins' distribution
    active_only = logits[..., [0, 8]]
    expected = torch.special.entr(active_only.softmax(-1)).sum(-1).mean()
    assert torch.allclose(actor_diagnostics(logits, None)["actor_entropy"], expected)


@pytest.mark.parametrize("hard", ["false", "true"])
def test_gumbel_softmax_sample_is_zero_at_inactive_bins_and_its_loss_ignores_them(hard, device):
    agent = growing_agent("algo=dac_ddpg", f"actor.gumbel_hard={hard}", strategy=torch.ones(N, N, dtype=torch.bool),
                          device=device)
    obs = obs_batch(device=device)
    logits = agent.actor(obs)
    sample = F.gumbel_softmax(logits, tau=1.0, hard=hard == "true")
    assert (sample[..., [1, 2, 3, 4, 5, 6, 7]] == 0).all()
    loss = agent.rule.actor_loss(obs, logits)
    loss.backward()
    assert torch.isfinite(loss) and loss.abs() < POISON / 2  # a weight of 0 on a masked value adds 0, not NaN
    assert all(torch.isfinite(p.grad).all() for p in agent.actor.parameters())
    assert bins_of(agent.rule.steered_bins) <= ACTIVE0


@pytest.mark.parametrize("algo", ["decqn", "revalued", "dac_ac", "dac_ddpg"])
def test_an_update_on_active_actions_reads_no_inactive_bin(algo, device):
    strategy = {"dac_ac": ~torch.eye(N, dtype=torch.bool), "dac_ddpg": torch.ones(N, N, dtype=torch.bool)}.get(algo)
    agent = growing_agent(f"algo={algo}", "actor_freq=1", strategy=strategy, device=device)
    out = agent.update(active_batch(agent))
    assert all(np.isfinite(v) for v in out.values())
    assert out["critic_loss"] < POISON / 2 and abs(out["q_mean"]) < POISON / 2
    if algo == "revalued":
        assert 0 <= out["revalued_loss"] < 1.0  # target and online Q at the batch's (active) bins


def test_a_loss_term_averages_over_the_active_bins_through_its_context(device):
    agent = growing_agent("algo=decqn", device=device)
    obs = obs_batch(8, device)
    q = agent.critic(obs)
    ctx = UpdateContext({"obs": obs}, None, q, None, None, active_bins=agent.active_bins)
    raw = agent.critic._all_bins(obs)  # poisoned: inactive bins ~ +100
    assert torch.equal(ctx.active(q), raw[..., [0, 8]])
    assert ctx.active(q).square().mean() < POISON  # q.square().mean() itself would be ~ 7/9 * 1e18
    fixed = UpdateContext({"obs": obs}, None, q, None, None)
    assert fixed.active(q) is q  # a fixed grid: every bin, nothing added


def test_cql_logsumexp_is_over_active_bins_only(device):
    agent = growing_agent("algo=decqn", device=device)
    obs, action = obs_batch(8, device), active_batch(agent)["action"].to(device)
    q, raw = agent.critic(obs), agent.critic._all_bins(obs)
    mean = raw.mean(0)[..., [0, 8]]
    taken = (action == 8).long()  # the batch's bins as indices into the active pair
    expected = (torch.logsumexp(mean, -1) - mean.gather(-1, taken.unsqueeze(-1)).squeeze(-1)).mean()
    assert torch.allclose(cql_penalty(q, action), expected)


def test_iql_extraction_and_bc_see_active_bins_only(device):
    agent = growing_agent("algo=dac_ac", strategy=torch.zeros(N, N, dtype=torch.bool), device=device)
    obs, action = obs_batch(8, device), active_batch(agent)["action"].to(device)
    assert bins_of(extract_actions(agent.critic(obs).mean(0), agent.actor(obs), 1.0)) <= ACTIVE0
    logits = agent.actor(obs)
    expected = F.cross_entropy(logits[..., [0, 8]].flatten(0, 1), (action == 8).long().flatten())
    assert torch.allclose(cross_entropy_to_actions(logits, action), expected)


def test_a_newly_active_bin_starts_from_the_networks_output_there(device):
    agent = growing_agent("algo=dac_ac", strategy=~torch.eye(N, dtype=torch.bool), device=device)
    obs = obs_batch(8, device)
    values = torch.zeros(8, N, device=device)
    before = agent.critic._all_bins(obs, values)
    agent.grow_resolution(100)
    after = agent.critic(obs, values)
    assert agent.resolution.bins == 3 and agent.resolution.changes[-1] == {"step": 100, "bins": 3}
    assert torch.equal(after[..., 4], before[..., 4]) and (after[..., [1, 2, 3, 5, 6, 7]] == MASKED).all()
    assert torch.equal(agent.actor(obs)[..., 4], agent.actor.net(obs).view(8, N, FINEST)[..., 4])
    assert bins_of(agent.act(obs[0].cpu().numpy(), epsilon=1.0, rng=np.random.default_rng(0))) <= {0, 4, 8}


# -- schedules ----------------------------------------------------------------------------------
def schedule(*overrides, total=1000, warmup=100):
    return Resolution(make_cfg("env.bins=9", LEVELS, *overrides).resolution, FINEST, total, warmup)


def grown_steps(res: Resolution, steps) -> list[int]:
    """Play the linear schedule over `steps` as the learner loop does (a due growth made at once);
    the steps it grew at."""
    grown = []
    for step in steps:
        if res.due_at_step(step):
            res.grow(step)
            grown.append(step)
    return grown


def test_linear_schedule_spreads_levels_evenly_or_follows_grow_at():
    even = schedule()
    assert even.grow_at == [250, 500, 750]
    assert grown_steps(even, range(1, 1001)) == [250, 500, 750] and even.bins == 9
    assert even.changes == [{"step": 0, "bins": 2}, {"step": 250, "bins": 3}, {"step": 500, "bins": 5},
                            {"step": 750, "bins": 9}]
    given = schedule("resolution.grow_at=[10,20,5000]")
    assert grown_steps(given, range(1, 1001)) == [10, 20] and given.bins == 5


def test_adaptive_schedule_grows_when_the_last_evaluations_do_not_beat_the_levels_best():
    s = schedule("resolution.schedule=adaptive", "resolution.patience=2", "resolution.min_improvement=0.1")
    assert s.grow_at is None

    def evaluated(step, eval_return):
        s.record_evaluation(step, eval_return)
        return s.plateaued()
    assert not evaluated(100, 999.0) and s.level_returns == []  # warm-up: not counted
    # returns 10, 20, 21, 21.5: earlier best 10 then 20; 21.5 < 20 + 0.1 * 20 = 22 -> grow at the 4th
    assert [evaluated(step, r) for step, r in [(200, 10), (300, 20), (400, 21), (500, 21.5)]] == [
        False, False, False, True]
    assert s.plateaued() and s.level_returns == [10, 20, 21, 21.5]  # judging records nothing
    s.grow(500)
    # negative returns: the threshold is relative to max(1, |best|)
    assert [evaluated(step, r) for step, r in [(600, -50), (700, -40), (800, -46)]] == [False, False, False]
    assert evaluated(900, -46.0)  # earlier best -40; the last two (-46, -46) stay below -40 + 4


def test_schedule_state_round_trips_and_refuses_other_levels():
    s = schedule("resolution.schedule=adaptive")
    for step, r in [(200, 1.0), (300, 2.0)]:
        s.record_evaluation(step, r)
    s.grow(300)
    t = schedule("resolution.schedule=adaptive")
    t.load_state_dict(s.state_dict())
    assert t.state_dict() == s.state_dict() and t.bins == 3
    other = Resolution(make_cfg("env.bins=9", "resolution.levels=[3,9]").resolution, FINEST, 1000, 100)
    with pytest.raises(ValueError, match="resolution.levels"):
        other.load_state_dict(s.state_dict())


def test_the_finest_level_must_be_the_networks_grid():
    levels = make_cfg("env.bins=9", "resolution.levels=[2,3,5]").resolution
    with pytest.raises(ConfigError, match=r"resolution.levels must end at env.bins=9 .* got \[2, 3, 5\]"):
        Resolution(levels, 9, 1000, 100)
    assert Resolution(levels, 5, 1000, 100).levels == [2, 3, 5]


# -- the level in a run's outputs, and resumed exactly --------------------------------------------
GROWING = [*TINY_RUN, "algo=dac_ac", "env.bins=5", "resolution.levels=[2,3,5]", "resolution.grow_at=[200,300]",
           "env.action_cost=0.1"]


def train(run_dir, *overrides, resume=False):
    return Trainer(make_cfg(*GROWING, *overrides), run_dir).train(resume=resume)


@pytest.fixture(scope="module")
def grown_run(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("grown")
    train(run_dir, "total_steps=500")
    return run_dir


def test_level_is_logged_in_metrics_and_train_log(grown_run):
    frame = pd.read_csv(grown_run / "metrics.csv")
    assert frame["step"].tolist() == [125, 250, 375, 500]
    assert frame["bins_active"].tolist() == [2, 3, 5, 5]
    assert frame["eval_action_abs"].between(0, 1).all() and frame["eval_action_change"].between(0, 2).all()
    log = pd.read_json(grown_run / "train.jsonl", lines=True)
    assert log.set_index("step")["bins_active"].loc[[150, 250, 350]].tolist() == [2, 3, 5]


def test_resume_extended_past_a_growth_step_equals_the_uninterrupted_run(tmp_path, grown_run):
    part = tmp_path / "part"
    train(part, "total_steps=250")  # grown to 3 bins at 200; the growth at 300 lies past this run's end
    assert pd.read_csv(part / "metrics.csv")["bins_active"].tolist() == [2, 3]
    train(part, "total_steps=500", resume=True)
    pd.testing.assert_frame_equal(learning_columns(part), learning_columns(grown_run))


def test_a_resume_that_changes_the_levels_is_refused(grown_run):
    assert_one_line_error(run_cli(f"resume={grown_run}", "resolution.levels=[2,5]", "total_steps=600"),
                          "resume", "resolution.levels")
