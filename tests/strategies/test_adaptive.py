"""strategy=adaptive: influence measured by hand, the selection, revised masks, checkpoints and resume."""
import json

import numpy as np
import pytest
import torch
from torch import nn

from framework import api
from framework.critic import Critic
from framework.errors import ConfigError
from framework.resolution import Resolution, mask_inactive
from framework.train import Trainer
from strategies.adaptive import AdaptiveConditioning, Settle, interaction, ranking_margin, sensitivity
from tests.helpers import make_cfg

BIN_VALUES = torch.tensor([[-1.0, 0.0, 1.0]] * 3)  # N=3 dimensions, 3 bins
OTHERS = ~torch.eye(3, dtype=torch.bool)


class LinearCritic(nn.Module):
    """Q_i(s, a)[b] = (b + 1) * sum_j W[i, j] a_j: a_j moves Q_i's output b by (b + 1) W[i, j] per unit."""

    def __init__(self, weight):
        super().__init__()
        self.register_buffer("weight", torch.tensor(weight))
        self.register_buffer("mask", ~torch.eye(len(weight), dtype=torch.bool))  # C_i: every other dimension
        self.ensemble = 1

    def forward(self, obs, action_values):
        per_dim = action_values @ self.weight.T  # [B, N_i]
        scale = torch.tensor([1.0, 2.0, 3.0], device=obs.device)
        return (per_dim.unsqueeze(-1) * scale).unsqueeze(0)  # [1, B, N, bins]


def test_sensitivity_is_the_largest_change_of_any_output_as_a_j_alone_varies(device):
    weight = [[0.0, 2.0, -0.5], [1.0, 0.0, 0.0], [0.25, 3.0, 0.0]]
    obs, base = torch.zeros(4, 1, device=device), torch.tensor([[0, 1, 2]] * 4, device=device)
    influence = sensitivity(LinearCritic(weight).to(device), BIN_VALUES.to(device), obs, base)
    # a_j spans [-1, 1]: Q_i's output b moves by 2 * (b + 1) * |W[i, j]|, largest at b = 2 (factor 3)
    assert torch.allclose(influence.cpu(), 6.0 * torch.tensor(weight).abs())


def test_selection_keeps_the_k_most_influential_candidates_ties_by_index_distance(device):
    conditioning = AdaptiveConditioning(OTHERS.clone(), k=1, measure="sensitivity", select_at=5, reselect_every=None)
    agent = fake_agent(device)
    FakeCritic.influence = torch.tensor([[9.0, 1.0, 1.0], [2.0, 9.0, 3.0], [5.0, 5.0, 9.0]])
    record = conditioning.select(agent, {"obs": torch.zeros(2, 1), "action": torch.zeros(2, 3, dtype=torch.long)}, 5)
    # row 0: 1 and 2 tie, 1 is nearer by index; row 1: 2; row 2: 0 and 1 tie, 1 is nearer; never i itself
    assert record["sets"] == [[1], [2], [1]] and record["step"] == 5
    assert conditioning.mask.tolist() == [[False, True, False], [False, False, True], [False, True, False]]
    assert agent.critic.masks_seen[0].cpu().equal(OTHERS)  # measured over the start sets
    assert conditioning.due(5) and not conditioning.due(6) and not conditioning.due(10)


class FakeCritic:
    """Returns FakeCritic.influence from any measure, and records the masks it is given."""
    influence = None

    def __init__(self, device):
        self.mask, self.masks_seen = OTHERS.to(device, copy=True), []

    def set_mask(self, mask):
        self.masks_seen.append(mask.clone())
        self.mask = mask

    def __call__(self, obs, action_values):  # sensitivity's forward: Q_i = influence[i] . a, so spreads follow it
        return LinearCritic((FakeCritic.influence / 6.0).tolist()).to(obs.device)(obs, action_values)


def fake_agent(device):
    """What AdaptiveConditioning.select reads of an agent, a FakeCritic on `device`."""
    return type("A", (), {"critic": FakeCritic(device), "actor": None, "device": device,
                          "bin_values": BIN_VALUES.to(device)})()


@pytest.mark.parametrize("backbone", ["per_dimension", "torso_heads"])
def test_a_revised_mask_computes_what_a_critic_built_with_it_computes(backbone, device):
    narrow = torch.tensor([[False, True, False], [True, False, False], [False, True, False]])
    torch.manual_seed(0)
    built = Critic(4, 3, 3, narrow, ensemble=2, hidden=8, layers=2, layer_norm=True, backbone=backbone).to(device)
    torch.manual_seed(0)
    revised = Critic(4, 3, 3, OTHERS, ensemble=2, hidden=8, layers=2, layer_norm=True, backbone=backbone).to(device)
    revised.set_mask(narrow)
    obs, actions = torch.randn(5, 4).to(device), torch.randn(5, 3).to(device)
    assert torch.equal(revised(obs, actions), built(obs, actions))
    assert revised.state_dict().keys() == built.state_dict().keys()  # checkpoints hold the same tensors


@pytest.mark.parametrize("backbone", ["per_dimension", "torso_heads"])
def test_weight_norms_read_each_a_j_into_each_critic(backbone, device):
    critic = Critic(4, 3, 3, OTHERS, ensemble=2, hidden=8, layers=2, layer_norm=False, backbone=backbone).to(device)
    with torch.no_grad():
        if backbone == "per_dimension":  # member k*N + i, rows obs_dim + j
            weight = critic.net.net[0].shared_weight
            weight.zero_()
            weight[1 * 3 + 2, 4 + 0, 0] = 3.0  # member 1, dimension i=2 reads a_0 with norm 3 (member 0: 0)
        else:  # [K, N_j, N_i * head_hidden]
            weight = critic.head_context.shared_weight
            weight.zero_()
            weight[1, 0, 2 * critic.head_hidden] = 3.0
    norms = critic.action_weight_norms()
    expected = torch.zeros(3, 3)
    expected[2, 0] = 1.5  # the mean over the two members
    assert torch.allclose(norms.cpu(), expected)


@pytest.mark.parametrize("overrides, message", [
    (["k=0"], "k=0 leaves nothing to select"),
    (["strategy.select_at=-5"], "strategy.select_at must be a step in [1, total_steps=500] or null, got -5"),
    (["strategy.select_at=600"], "strategy.select_at must be a step in [1, total_steps=500]"),
    (["strategy.select_at=50"], "comes before warmup_steps=100 ends"),
    (["strategy.measure=gradients"], "strategy.measure must be one of sensitivity, interaction, weights, got 'gradients'"),
    (["strategy.reselect_every=0"], "strategy.reselect_every must be a positive number of steps or null, got 0"),
    (["strategy.start=knn"], "strategy.start must be one of others, full"),
    (["critic.backbone=shared"], "critic.backbone=shared cannot read a changed mask"),
    (["strategy.select_when=soon"], "strategy.select_when must be one of fixed, settled, got 'soon'"),
    (["strategy.select_when=settled", "strategy.select_at=200"], "strategy.select_at=200 is for select_when=fixed"),
    (["strategy.select_when=settled", "strategy.settle_checks=1"], "strategy.settle_checks must be an integer >= 2"),
    (["strategy.select_when=settled", "strategy.settle_margin=1.5"], "strategy.settle_margin must be a number in [0, 1)"),
    (["strategy.select_when=settled", "strategy.check_every=0"], "strategy.check_every must be a positive number"),
    (["strategy.select_when=settled", "strategy.check_every=30", "strategy.select_by=60"],
     "strategy.select_by=60 must lie in [120 (the first check, after warm-up), total_steps=500]"),
])
def test_bad_adaptive_keys_are_refused_in_one_line(overrides, message):
    with pytest.raises(ConfigError) as info:
        api.compose(["algo=dac_ac", "env=cheetah_run", "strategy=adaptive", "k=2", "total_steps=500",
                     "warmup_steps=100", *overrides])
    assert message in str(info.value) and "\n" not in str(info.value)


RUN = ["algo=dac_ac", "env=cheetah_run", "env.action_repeat=8", "strategy=adaptive", "k=2",
       "critic.backbone=torso_heads", "critic.ensemble=2", "critic.hidden=16", "actor.hidden=16", "batch_size=16",
       "warmup_steps=100", "eval_every=125", "eval_episodes=1", "checkpoint_every=125", "log_every=50",
       "strategy.select_at=200", "strategy.reselect_every=200", "progress=false", "threads=1", "seed=1"]


def train(run_dir, *overrides, resume=False):
    if resume:
        return api.resume(run_dir, list(overrides))
    return api.run(make_cfg(*RUN, *overrides), out_dir=run_dir)


@pytest.mark.parametrize("measure", ["adaptive", "adaptive_weights"])
def test_a_resumed_adaptive_run_continues_with_its_sets_and_reproduces_the_uninterrupted_run(tmp_path, measure):
    whole, part = tmp_path / "whole", tmp_path / "part"
    full = train(whole, "total_steps=500", f"strategy={measure}").metrics
    train(part, "total_steps=250", f"strategy={measure}")  # selects at 200; its checkpoint at 250 (an episode end)
    resumed = train(part, "total_steps=500", resume=True).metrics  # selects again at 400
    keep = [k for k in full[0] if k not in ("updates_per_s", "env_steps_per_s", "wall_s")]

    def learning(rows):  # nan (no actor loss yet, no normalised score online) compares equal to itself here
        return [[None if isinstance(r[k], float) and np.isnan(r[k]) else r[k] for k in keep] for r in rows]
    assert learning(resumed) == learning(full)
    selections = [json.loads(line) for line in (whole / "conditioning.jsonl").read_text().splitlines()]
    assert [s["step"] for s in selections] == [200, 400]
    assert (part / "conditioning.jsonl").read_text() == (whole / "conditioning.jsonl").read_text()
    assert all(len(row) == 2 for s in selections for row in s["sets"])
    assert np.asarray(selections[0]["influence"]).shape == (6, 6)


def test_the_checkpoint_holds_the_selected_sets(tmp_path):
    result = train(tmp_path / "run", "total_steps=250")
    trainer = Trainer(api.resume_config(result.run_dir), result.run_dir)
    trainer.load_checkpoint()
    selected = trainer.agent.conditioning.mask
    assert selected.sum(1).tolist() == [2] * 6 and not selected.equal(~torch.eye(6, dtype=torch.bool))
    assert trainer.agent.critic.mask.equal(selected) and trainer.agent.critic_target.mask.equal(selected)
    assert len(trainer.agent.conditioning.history) == 1


class InteractionCritic(nn.Module):
    """Q_i(s, a)[b] = sum_j W[i, j] a_j v_b + L[i, j] a_j with v = (-1, 0, 1): W is an interaction (a_j
    changes which b is best), L a level shift (a_j moves every output of Q_i alike)."""

    def __init__(self, interaction_weight, level_weight):
        super().__init__()
        self.register_buffer("w", torch.tensor(interaction_weight))
        self.register_buffer("l", torch.tensor(level_weight))
        self.register_buffer("mask", ~torch.eye(len(level_weight), dtype=torch.bool))
        self.ensemble = 1

    def forward(self, obs, action_values):
        v = torch.tensor([-1.0, 0.0, 1.0], device=obs.device)
        return ((action_values @ self.w.T).unsqueeze(-1) * v + (action_values @ self.l.T).unsqueeze(-1)).unsqueeze(0)


def test_interaction_scores_how_a_j_changes_the_best_a_i_and_a_level_shift_scores_zero(device):
    w = [[0.0, 1.5, 0.0], [0.0, 0.0, -0.5], [0.0, 0.0, 0.0]]
    level = [[0.0, 0.0, 4.0], [2.0, 0.0, 0.0], [1.0, 1.0, 0.0]]
    obs, base = torch.zeros(3, 1, device=device), torch.tensor([[1, 1, 1]] * 3, device=device)
    critic, bin_values = InteractionCritic(w, level).to(device), BIN_VALUES.to(device)
    # centred over b, Q_i is sum_j W[i, j] a_j v_b: a_j over [-1, 1] moves output b by 2 |W[i, j]| |v_b|, at most 2 |W|
    assert torch.allclose(interaction(critic, bin_values, obs, base).cpu(), 2.0 * torch.tensor(w).abs())
    # sensitivity ranks the level shifts first: 2 |W v_b + L| at its largest, |W| + |L| here
    assert torch.allclose(sensitivity(critic, bin_values, obs, base).cpu(),
                          2.0 * (torch.tensor(w).abs() + torch.tensor(level).abs()))
    pure_shift = InteractionCritic([[0.0] * 3] * 3, level).to(device)
    assert interaction(pure_shift, bin_values, obs, base).abs().max() < 1e-6


def test_interaction_with_two_bins_is_half_the_mixed_second_difference(device):
    table = torch.tensor([[0.3, -1.2], [2.0, 0.1]])  # Q_0[a_0 = b] at a_1 = bin c: table[c, b]

    class TwoByTwo(nn.Module):
        ensemble = 1

        def __init__(self):
            super().__init__()
            self.register_buffer("table", table.clone())
            self.register_buffer("mask", ~torch.eye(2, dtype=torch.bool))

        def forward(self, obs, action_values):
            c = (action_values[:, 1] > 0).long()  # a_1's bin
            q = torch.zeros(len(obs), 2, 2, device=obs.device)
            q[:, 0] = self.table[c] + 7.0 * c.unsqueeze(-1)  # plus a level shift in a_1
            return q.unsqueeze(0)
    bins2 = torch.tensor([[-1.0, 1.0]] * 2, device=device)
    got = interaction(TwoByTwo().to(device), bins2, torch.zeros(1, 1, device=device),
                      torch.tensor([[0, 0]], device=device))
    mixed = table[1, 1] - table[1, 0] - table[0, 1] + table[0, 0]
    assert torch.isclose(got[0, 1].cpu(), mixed.abs() / 2)


class GrowingGridCritic(nn.Module):
    """Q_i(s, a)[b] = v_b * sum_j (W[i, j] a_j + U[i, j] a_j^2), v = (-1, 0, 1), on a growing grid whose
    middle bin is not active yet (levels [2, 3] at level 2): masked as framework.critic.Critic masks."""
    ensemble = 1

    def __init__(self, w, u):
        super().__init__()
        self.register_buffer("w", torch.tensor(w))
        self.register_buffer("u", torch.tensor(u))
        self.register_buffer("active_bins", torch.tensor([True, False, True]))
        self.register_buffer("mask", ~torch.eye(len(w), dtype=torch.bool))

    def forward(self, obs, action_values):
        per_dim = action_values @ self.w.T + action_values.square() @ self.u.T  # [B, N_i]
        v = torch.tensor([-1.0, 0.0, 1.0], device=obs.device)
        return mask_inactive((per_dim.unsqueeze(-1) * v).unsqueeze(0), self.active_bins)


W_GROWING = [[0.0, 1.5, 0.0], [0.0, 0.0, -0.5], [0.25, 0.0, 0.0]]
U_GROWING = [[0.0, 0.0, 3.0], [2.0, 0.0, 0.0], [0.0, 1.0, 0.0]]


def test_influence_under_a_growing_grid_reads_the_active_bins_only(device):
    # the base actions are active bins
    obs, base = torch.zeros(3, 1, device=device), torch.tensor([[0, 2, 0]] * 3, device=device)
    critic, bin_values = GrowingGridCritic(W_GROWING, U_GROWING).to(device), BIN_VALUES.to(device)
    active = torch.tensor([True, False, True], device=device)
    # a_j over the active {-1, +1}: a_j^2 = 1 throughout, so U moves nothing; Q_i's active outputs +-(W a_j + U)
    # change by 2 |W[i, j]|, and centred over the active a_i they are the same (their mean is 0, not the mask's)
    expected = 2.0 * torch.tensor(W_GROWING).abs()
    assert torch.allclose(interaction(critic, bin_values, obs, base, active).cpu(), expected)
    assert torch.allclose(sensitivity(critic, bin_values, obs, base, active).cpu(), expected)


def test_a_selection_measures_over_the_agents_active_bins(device):
    levels = make_cfg("env.bins=3", "resolution.levels=[2,3]").resolution
    critic = GrowingGridCritic(W_GROWING, U_GROWING).to(device)
    critic.set_mask = lambda mask: None
    critic.mask = OTHERS.to(device)
    agent = type("A", (), {"critic": critic, "actor": None, "device": device, "bin_values": BIN_VALUES.to(device),
                           "resolution": Resolution(levels, 3, 1000, 0)})()  # level 0: bins 0 and 2
    conditioning = AdaptiveConditioning(OTHERS.clone(), k=1, measure="interaction", select_at=5, reselect_every=None)
    record = conditioning.select(agent, {"obs": torch.zeros(3, 1), "action": torch.tensor([[0, 2, 0]] * 3)}, 5)
    assert torch.allclose(torch.tensor(record["influence"]), 2.0 * torch.tensor(W_GROWING).abs())


def test_selection_records_precision_and_recall_against_the_graph(device):
    graph = np.array([[0, 1, 1], [1, 0, 0], [1, 0, 0]], dtype=bool)
    conditioning = AdaptiveConditioning(OTHERS.clone(), k=1, measure="sensitivity", select_at=5,
                                        reselect_every=None, graph=graph)
    agent = fake_agent(device)
    FakeCritic.influence = torch.tensor([[9.0, 1.0, 1.0], [2.0, 9.0, 3.0], [5.0, 5.0, 9.0]])
    record = conditioning.select(agent, {"obs": torch.zeros(2, 1), "action": torch.zeros(2, 3, dtype=torch.long)}, 5)
    assert record["sets"] == [[1], [2], [1]]  # hits: 0 -> 1 only
    assert record["precision_per_dim"] == [1.0, 0.0, 0.0] and record["recall_per_dim"] == [0.5, 0.0, 0.0]
    assert record["precision"] == pytest.approx(1 / 3) and record["recall"] == pytest.approx(1 / 4)


def test_settled_selects_at_the_first_check_with_the_same_sets_r_times_in_a_row(device):
    conditioning = AdaptiveConditioning(OTHERS.clone(), k=1, measure="sensitivity", select_at=60,
                                        reselect_every=None, settle=Settle(first=10, every=10, checks=3))
    agent = fake_agent(device)
    batch = {"obs": torch.zeros(2, 1), "action": torch.zeros(2, 3, dtype=torch.long)}
    a = torch.tensor([[0.0, 2.0, 1.0], [2.0, 0.0, 1.0], [2.0, 1.0, 0.0]])  # sets [[1], [0], [0]]
    b = torch.tensor([[0.0, 1.0, 2.0], [2.0, 0.0, 1.0], [2.0, 1.0, 0.0]])  # sets [[2], [0], [0]]
    assert [conditioning.due(s) for s in (5, 10, 15, 20)] == [False, True, False, True]
    outcomes = []
    for step, influence in zip((10, 20, 30, 40, 50), (a, b, b, a, a)):
        FakeCritic.influence = influence
        outcomes.append(conditioning.select(agent, batch, step))
        assert conditioning.mask.equal(OTHERS)  # nothing changes before the selection
    assert outcomes[:4] == [None] * 4  # b, b then a: never three in a row
    FakeCritic.influence = a
    record = conditioning.select(agent, batch, 60)  # a, a, a: settled
    assert record["step"] == 60 and record["sets"] == [[1], [0], [0]]
    assert [c["step"] for c in record["checks"]] == [10, 20, 30, 40, 50, 60]
    assert not conditioning.due(70) and conditioning.history[0]["step"] == 60


def test_settled_selects_at_the_latest_step_when_the_ranking_never_settles(device):
    conditioning = AdaptiveConditioning(OTHERS.clone(), k=1, measure="sensitivity", select_at=25,
                                        reselect_every=None, settle=Settle(first=10, every=10, checks=3))
    agent = fake_agent(device)
    batch = {"obs": torch.zeros(2, 1), "action": torch.zeros(2, 3, dtype=torch.long)}
    FakeCritic.influence = torch.tensor([[0.0, 2.0, 1.0], [2.0, 0.0, 1.0], [2.0, 1.0, 0.0]])
    assert conditioning.select(agent, batch, 10) is None and conditioning.select(agent, batch, 20) is None
    assert conditioning.due(25)
    assert conditioning.select(agent, batch, 25)["step"] == 25 and not conditioning.due(30)


def test_a_settled_run_resumes_to_the_uninterrupted_run(tmp_path):
    settled = ["strategy.select_when=settled", "strategy.select_at=null", "strategy.check_every=50",
               "strategy.settle_checks=2", "strategy.select_by=200", "strategy.reselect_every=null",
               "strategy.measure=interaction"]
    whole, part = tmp_path / "whole", tmp_path / "part"
    full = train(whole, "total_steps=500", *settled).metrics
    train(part, "total_steps=250", *settled)
    resumed = train(part, "total_steps=500", resume=True).metrics
    keep = [k for k in full[0] if k not in ("updates_per_s", "env_steps_per_s", "wall_s")]
    assert [[r[k] for k in keep if k != "normalised_score"] for r in resumed] == \
        [[r[k] for k in keep if k != "normalised_score"] for r in full]
    selections = [json.loads(line) for line in (whole / "conditioning.jsonl").read_text().splitlines()]
    assert len(selections) == 1 and selections[0]["measure"] == "interaction"
    assert [c["step"] for c in selections[0]["checks"]][0] == 100
    assert (part / "conditioning.jsonl").read_text() == (whole / "conditioning.jsonl").read_text()


def test_ranking_margin_is_the_smallest_relative_gap_at_k_over_dimensions():
    candidates = ~np.eye(4, dtype=bool)
    influence = np.array([[0.0, 4.0, 3.0, 1.0],   # k=1: (4 - 3) / 4 = 0.25
                          [2.0, 0.0, 1.0, 0.5],   # (2 - 1) / 2 = 0.5
                          [8.0, 2.0, 0.0, 2.0],   # (8 - 2) / 8 = 0.75
                          [1.0, 1.0, 1.0, 9.0]])  # the diagonal is no candidate: a tie, 0
    assert ranking_margin(influence, candidates, 1) == 0.0
    influence[3] = [3.0, 1.0, 1.0, 9.0]  # (3 - 1) / 3
    assert ranking_margin(influence, candidates, 1) == pytest.approx(0.25)
    assert ranking_margin(influence, candidates, 2) == pytest.approx(0.0)  # row 3 at k=2: 1 and 1 tie
    assert ranking_margin(np.zeros((4, 4)), candidates, 1) == 0.0  # nothing measured yet
    assert ranking_margin(influence, candidates, 3) == 1.0  # every candidate kept: nothing to decide


def test_a_margin_keeps_tied_and_all_zero_rankings_from_settling(device):
    agent = fake_agent(device)
    batch = {"obs": torch.zeros(2, 1), "action": torch.zeros(2, 3, dtype=torch.long)}
    untrained = torch.zeros(3, 3)  # a critic that has learned nothing: the index tie-break's sets
    decided = torch.tensor([[0.0, 2.0, 1.0], [2.0, 0.0, 1.0], [2.0, 1.0, 0.0]])  # margin (2 - 1) / 2
    selected_at = {}
    for margin in (0.0, 0.2):
        conditioning = AdaptiveConditioning(OTHERS.clone(), k=1, measure="sensitivity", select_at=100, reselect_every=None,
                                            settle=Settle(first=10, every=10, checks=3, margin=margin))
        for step, influence in zip(range(10, 70, 10), [untrained] * 3 + [decided] * 3):
            FakeCritic.influence = influence
            if conditioning.select(agent, batch, step) is not None:
                break
        checks = conditioning.history[0]["checks"]
        selected_at[margin] = (conditioning.history[0]["step"], [c["margin"] for c in checks])
    assert selected_at[0.0] == (30, [0.0, 0.0, 0.0])  # the exact-sets rule settles on the tie-break
    assert selected_at[0.2] == (60, [0.0, 0.0, 0.0, 0.5, 0.5, 0.5])  # on the decided ranking


class OwnTimesOthersCritic:
    """Q_i(s, a)[c] = a_i * sum_{j != i} W[i, j] a_j, each a_j read only where the mask holds it (zeroed
    otherwise, as the real critic masks its inputs): under `full` Q_i's outputs depend on a_j only
    through its own input a_i."""

    def __init__(self, weight, mask):
        self.weight, self.mask, self.masks_seen = torch.tensor(weight), mask.clone(), []

    def set_mask(self, mask):
        self.masks_seen.append(mask.clone())
        self.mask = mask

    def __call__(self, obs, action_values):
        mask = self.mask.to(action_values.device)
        off = self.weight.to(action_values.device) * ~torch.eye(3, dtype=torch.bool, device=action_values.device)
        others = (action_values[:, None, :] * mask * off).sum(-1, keepdim=True)  # [B, N_i, 1]: sum_j W[i, j] a_j over C_i
        own = action_values * mask.diagonal()  # a_i where C_i holds i, else 0
        return (own.unsqueeze(-1) * others).expand(-1, -1, 3).unsqueeze(0)  # [1, B, N, bins]


@pytest.mark.parametrize("measure", ["sensitivity", "interaction"])
def test_under_start_full_influence_reads_each_output_with_its_own_input(measure, device):
    weight = [[0.0, 2.0, -0.5], [1.0, 0.0, 0.0], [0.25, 3.0, 0.0]]
    full = torch.ones(3, 3, dtype=torch.bool)
    agent = type("A", (), {"critic": OwnTimesOthersCritic(weight, full), "actor": None, "device": device,
                           "bin_values": BIN_VALUES.to(device)})()
    conditioning = AdaptiveConditioning(full.clone(), k=1, measure=measure, select_at=5, reselect_every=None)
    batch = {"obs": torch.zeros(4, 1), "action": torch.tensor([[0, 1, 2]] * 4)}
    record = conditioning.select(agent, batch, 5)
    # output c read with a_i = value of c: a_j over [-1, 1] moves it by 2 |W[i, j]| |value(c)|, largest at
    # c = 0 or 2 (|value| = 1); with a_i zeroed every influence would be 0
    assert torch.allclose(torch.tensor(record["influence"]), 2.0 * torch.tensor(weight).abs())
    assert agent.critic.masks_seen[0].equal(full)  # measured on the mask the critic was trained with
    assert record["sets"] == [[1], [0], [1]]


def test_under_start_full_a_real_critic_is_measured_with_each_output_read_at_its_own_input(tmp_path):
    result = train(tmp_path / "run", "total_steps=250", "strategy.start=full", "strategy.measure=interaction")
    selection = json.loads((result.run_dir / "conditioning.jsonl").read_text().splitlines()[0])
    assert all(len(row) == 2 and i not in row for i, row in enumerate(selection["sets"]))  # never i itself
    trainer = Trainer(api.resume_config(result.run_dir), result.run_dir)
    trainer.load_checkpoint()
    agent, full = trainer.agent, torch.ones(6, 6, dtype=torch.bool)
    agent.critic.set_mask(full)
    obs = torch.randn(4, trainer.env.observation_space.shape[0])
    base = torch.randint(0, 3, (4, 6))
    got = interaction(agent.critic, agent.bin_values, obs, base)
    expected = torch.zeros(6, 6)  # by hand: a forward pass per (j, b) variant and own bin c of dimension i
    with torch.no_grad():
        for i in range(6):
            for j in range(6):
                outputs = torch.zeros(3, 4, 3)  # [b, state, c]
                for b in range(3):
                    for c in range(3):
                        action = base.clone()
                        action[:, j], action[:, i] = b, c
                        outputs[b, :, c] = agent.critic(obs, agent.action_values(action)).mean(0)[:, i, c]
                centred = outputs - outputs.mean(-1, keepdim=True)
                expected[i, j] = (centred.amax(0) - centred.amin(0)).amax(-1).mean()
    off = ~torch.eye(6, dtype=torch.bool)
    assert torch.allclose(got[off], expected[off], atol=1e-5)
