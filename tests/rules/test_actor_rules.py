"""Imitation labels and the Gumbel actor loss on a hand-made 2-dimension, 3-bin case."""
import numpy as np
import pytest
import torch
import torch.nn.functional as F
from torch import nn

from framework.agents.template import Agent
from framework.rules.greedy import critic_greedy
from tests.helpers import BIN_VALUES, agent_for, make_cfg, pin_actor

def test_imitation_labels_are_per_dimension_argmax_of_ensemble_mean_given_sampled_others(device):
    agent = agent_for(device=device)
    pin_actor(agent, [0, 2])  # a = (-1, +1)
    obs = torch.zeros(4, 1, device=device)
    labels = agent.rule.logits_and_labels(obs)[1]
    # dim 0 sees a_1 = +1: mean over members [0, 5, 1] -> 1; dim 1 sees a_0 = -1: mean of
    # -table1 = [2, 0, -1] -> 0.
    assert labels.tolist() == [[1, 0]] * 4
    logits, loss = agent.rule.actor_logits_and_loss(obs)
    expected = -(F.log_softmax(logits[:, 0], -1)[:, 1] + F.log_softmax(logits[:, 1], -1)[:, 0]).mean() / 2
    assert loss.item() == pytest.approx(expected.item(), rel=1e-5)


@pytest.mark.parametrize("label_others", ["sample", "greedy"])
def test_imitation_labels_best_respond_to_sampled_or_argmax_others(label_others, device):
    agent = agent_for(f"actor.label_others={label_others}", device=device)
    last = agent.actor.net[-1]
    with torch.no_grad():  # dimension 1's argmax is +1, but a sample is often -1 or 0
        last.weight.zero_()
        last.bias.copy_(torch.tensor([0.0, 0.0, 0.0, 0.0, 0.0, 0.5]))
    torch.manual_seed(0)
    obs = torch.zeros(200, 1, device=device)
    labels_0 = agent.rule.logits_and_labels(obs)[1][:, 0]
    # dim 0's label is 1 where it sees a_1 = +1 (mean [0, 5, 1]), 0 otherwise (mean [9, 0, 0])
    if label_others == "greedy":
        assert (labels_0 == 1).all()
    else:
        assert 0.2 < (labels_0 == 0).float().mean() < 0.8


def test_soft_imitation_labels(device):
    agent = agent_for("actor.imitation_tau=2.0", device=device)
    pin_actor(agent, [0, 2])
    obs = torch.zeros(1, 1, device=device)
    soft = agent.rule.logits_and_labels(obs)[1]
    assert torch.allclose(soft[0, 0].cpu(), torch.tensor([0.0, 5.0, 1.0]).div(2).softmax(-1))


def test_gumbel_loss_on_a_given_soft_sample(device):
    agent = agent_for("algo=dac_ddpg", device=device)
    y = torch.tensor([[[0.2, 0.3, 0.5], [0.6, 0.4, 0.0]]], device=device)  # [B=1, N=2, bins]
    # expected bin values: v_0 = -0.2 + 0.5 = 0.3 (> 0), v_1 = -0.6
    # member 0: Q_0 = table0[0][v_1 > 0 -> 0] = [9, 0, 0]; Q_1 = [-3, 0, 1] * 0.3 = [-0.9, 0, 0.3]
    # member 1: Q_0 = [9, 0, 0];                      Q_1 = [-1, 0, 1] * 0.3 = [-0.3, 0, 0.3]
    m0 = 0.2 * 9 + (0.6 * -0.9 + 0.0 * 0.3)
    m1 = 0.2 * 9 + (0.6 * -0.3)
    loss = agent.rule.loss_from_sample(torch.zeros(1, 1, device=device), y)
    assert loss.item() == pytest.approx(-(m0 + m1) / 2)


def test_gumbel_actor_loss_moves_the_actor_and_not_the_critic(device):
    cfg = make_cfg("algo=dac_ddpg", "critic.ensemble=2", "critic.hidden=8", "actor.hidden=8")
    agent = Agent(cfg, obs_dim=3, bin_values=BIN_VALUES, conditioning=torch.ones(2, 2, dtype=torch.bool),
                  device=device)
    loss = agent.rule.actor_loss(torch.randn(16, 3, device=device))
    loss.backward()
    assert all(p.grad is None for p in agent.critic.parameters())
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in agent.actor.parameters())
    assert all(p.requires_grad for p in agent.critic.parameters())  # unfrozen again for the critic loss


@pytest.mark.parametrize("algo", ["dac_ac", "dac_ddpg"])
def test_actor_updates_every_actor_freq_critic_updates(algo, device):
    cfg = make_cfg(f"algo={algo}", "critic.ensemble=2", "critic.hidden=8", "actor.hidden=8", "actor_freq=3",
                   "actor.lr=0.01")
    mask = ~torch.eye(2, dtype=torch.bool) if algo == "dac_ac" else torch.ones(2, 2, dtype=torch.bool)
    agent = Agent(cfg, obs_dim=3, bin_values=BIN_VALUES, conditioning=mask, device=device)
    torch.manual_seed(0)
    batch = {"obs": torch.randn(8, 3), "action": torch.randint(0, 3, (8, 2)), "reward": torch.randn(8),
             "discount": torch.full((8,), 0.9), "next_obs": torch.randn(8, 3)}
    changed = []
    for _ in range(6):
        before = [p.clone() for p in agent.actor.parameters()]
        d = agent.update(batch)
        moved = any(not torch.equal(b, p) for b, p in zip(before, agent.actor.parameters()))
        changed.append(moved)
        assert ("actor_loss" in d) == moved
    assert changed == [False, False, True, False, False, True]


class CoordinationCritic(nn.Module):
    """Q_0(s, a_1) = [0, 0, a_1] (follow dimension 1), Q_1 = [0, 0, 1] (always +1), one member."""

    def __init__(self):
        super().__init__()
        self.ensemble, self.needs_actions = 1, True
        self.register_buffer("mask", torch.tensor([[False, True], [False, False]]))  # C_0 = {1}, C_1 = {}

    def forward(self, obs, action_values):
        B, device = obs.shape[0], obs.device
        q0 = torch.zeros(B, 3, device=device).index_put(
            (torch.arange(B, device=device), torch.full((B,), 2, device=device)), action_values[:, 1])
        q1 = torch.tensor([0.0, 0.0, 1.0], device=device).expand(B, 3)
        return torch.stack([q0, q1], dim=1).unsqueeze(0)

    def at_actions(self, obs, action_values):  # framework.critic.Critic's contract: [K, B, J, N, bins]
        B, J, N = action_values.shape
        return self(obs.repeat_interleave(J, 0), action_values.reshape(B * J, N)).view(1, B, J, N, 3)


@pytest.mark.parametrize("rounds, expected", [(0, [0, 2]), (2, [2, 2])])
def test_greedy_rule_with_conditioning_finds_the_joint_action_by_best_responses(rounds, expected, device):
    cfg = make_cfg("algo=decqn", "strategy=others", "critic.ensemble=1", "critic.hidden=8",
                   f"actor.best_response_rounds={rounds}", "actor.greedy=best_responses")
    agent = Agent(cfg, obs_dim=1, bin_values=BIN_VALUES, conditioning=~torch.eye(2, dtype=torch.bool),
                  device=device)
    agent.critic = agent.critic_target = CoordinationCritic().to(device)
    # With the others at zero, dimension 0 is indifferent (picks bin 0) and dimension 1 picks +1;
    # one best response later dimension 0 follows it to +1.
    obs = torch.zeros(1, 1, device=device)
    assert agent.rule.greedy_actions(obs).tolist() == [expected]
    assert agent.rule.next_action_values(obs).tolist() == [[BIN_VALUES[0, expected[0]], 1.0]]


@pytest.mark.parametrize("rounds", [0, 2])
def test_under_the_joint_loss_the_greedy_maximises_the_sum_whatever_the_best_response_rounds(rounds, device):
    # actor.greedy=auto with DecQN's joint loss: argmax of (Q_0(a_1)[a_0] + Q_1[a_1]) / 2 = (2, 2), value 1
    cfg = make_cfg("algo=decqn", "strategy=others", "critic.ensemble=1", "critic.hidden=8",
                   f"actor.best_response_rounds={rounds}")
    agent = Agent(cfg, obs_dim=1, bin_values=BIN_VALUES, conditioning=~torch.eye(2, dtype=torch.bool),
                  device=device)
    agent.critic = agent.critic_target = CoordinationCritic().to(device)
    assert agent.rule.greedy_actions(torch.zeros(1, 1, device=device)).tolist() == [[2, 2]]


class OwnValueCritic(nn.Module):
    """C_i holds i (`full`): Q_i(s, v)[b] = A[i, b] + S[i, b] * v_i, one member; records its inputs."""

    def __init__(self):
        super().__init__()
        self.A = nn.Parameter(torch.tensor([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]))
        self.S = nn.Parameter(torch.tensor([[0.5, -1.0, 2.0], [-3.0, 1.0, 0.25]]))
        self.ensemble, self.needs_actions, self.seen = 1, True, []
        self.register_buffer("mask", torch.ones(2, 2, dtype=torch.bool))

    def forward(self, obs, action_values):
        self.seen.append(action_values.detach().clone())
        return (self.A + self.S * action_values.unsqueeze(-1)).unsqueeze(0)  # [1, B, N, bins]


def full_agent(*overrides, algo="dac_ddpg", device=torch.device("cpu")):
    cfg = make_cfg(f"algo={algo}", "strategy=full", "critic.ensemble=1", "critic.hidden=8", "actor.hidden=8", *overrides)
    agent = Agent(cfg, obs_dim=1, bin_values=BIN_VALUES, conditioning=torch.ones(2, 2, dtype=torch.bool),
                  device=device)
    agent.critic = OwnValueCritic().to(device)
    return agent


@pytest.mark.parametrize("own_output", ["all", "sampled"])
def test_gumbel_own_output_reads_every_output_or_only_the_sampled_one(own_output, device):
    agent = full_agent(f"actor.gumbel_own_output={own_output}", device=device)
    # v = (0.3, -0.6); argmax (2, 0)
    y = torch.tensor([[[0.2, 0.3, 0.5], [0.6, 0.4, 0.0]]], device=device, requires_grad=True)
    loss = agent.rule.loss_from_sample(torch.zeros(1, 1, device=device), y)
    loss.backward()
    v = torch.tensor([0.3, -0.6])
    A, S = agent.critic.A.detach().cpu(), agent.critic.S.detach().cpu()
    q = A + S * v[:, None]  # [N, bins]
    bins = torch.tensor([-1.0, 0.0, 1.0])
    sample = y.detach().cpu()[0]
    if own_output == "all":  # -sum_b y_b Q[b]: the weights and the input both carry gradient
        expected = -(sample * q).sum()
        grad = -(q + (sample * S).sum(-1, keepdim=True) * bins)
    else:  # -Q_0[2] - Q_1[0], gradient only through v_i = sum_b y_ib bin_b
        expected = -(q[0, 2] + q[1, 0])
        grad = -torch.stack([S[0, 2] * bins, S[1, 0] * bins])
    assert loss.item() == pytest.approx(expected.item())
    assert torch.allclose(y.grad[0].cpu(), grad)


@pytest.mark.parametrize("hard", [False, True])
def test_gumbel_hard_feeds_the_critic_bin_values_and_still_trains_the_actor(hard, device):
    agent = full_agent(f"actor.gumbel_hard={str(hard).lower()}", device=device)
    torch.manual_seed(0)
    loss = agent.rule.actor_loss(torch.randn(32, 1, device=device))
    loss.backward()
    on_grid = torch.isin(agent.critic.seen[-1].cpu(), torch.tensor([-1.0, 0.0, 1.0])).all().item()
    assert on_grid == hard
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in agent.actor.parameters())


def test_gumbel_q_scale_mean_abs_divides_the_critics_term_by_its_detached_magnitude(device):
    """Two samples with values V_b = sum_i sum_b y Q: raw -mean(V); mean_abs -mean(V) / mean|V|, whose
    gradient is the raw one over mean|V| (the divisor carries none)."""
    y = torch.tensor([[[0.2, 0.3, 0.5], [0.6, 0.4, 0.0]], [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]])
    v = (y * torch.tensor([-1.0, 0.0, 1.0])).sum(-1)  # [B, N]
    A, S = OwnValueCritic().A.detach(), OwnValueCritic().S.detach()
    values = (y * (A + S * v.unsqueeze(-1))).sum((-1, -2))  # [B]
    losses, grads = {}, {}
    for scale in ("raw", "mean_abs"):
        sample = y.to(device, copy=True).requires_grad_(True)
        agent = full_agent(f"actor.gumbel_q_scale={scale}", device=device)
        loss = agent.rule.loss_from_sample(torch.zeros(2, 1, device=device), sample)
        loss.backward()
        losses[scale], grads[scale] = loss.item(), sample.grad.cpu()
    assert losses["raw"] == pytest.approx(-values.mean().item())
    assert losses["mean_abs"] == pytest.approx(-values.mean().item() / values.abs().mean().item())
    assert torch.allclose(grads["mean_abs"], grads["raw"] / values.abs().mean())


def test_critic_greedy_with_the_own_action_in_c_i_scores_each_bin_with_itself_as_input(device):
    """Q_i(s, v)[b] = A[i, b] + S[i, b] v_i. Consistent: dimension 0 scores 1 - 0.5, 2, 3 + 2 -> bin 2;
    dimension 1 scores 4 + 3, 5, 6 + 0.25 -> bin 0. Reading the outputs of the current input instead
    (the plain best response) gives (2, 2) from the start (2, 2) and keeps it."""
    agent = full_agent("actor.best_response_rounds=1", device=device)
    assert agent.act_critic_greedy(np.zeros(1, np.float32)).tolist() == [2, 0]


def test_imitation_labels_with_the_own_action_in_c_i_score_each_bin_with_itself_as_input(device):
    """The actor's argmax is (1, 1), the input v = (0, 0): reading that input's outputs gives labels
    argmax A = (2, 2); dimension 0's consistent scores are 1 - 0.5, 2, 3 + 2 -> 2 and dimension 1's
    4 + 3, 5, 6 + 0.25 -> 0."""
    agent = full_agent("actor.label_others=greedy", algo="dac_ac", device=device)
    pin_actor(agent, [1, 1])
    obs = torch.zeros(3, 1, device=device)
    assert agent.rule.logits_and_labels(obs)[1].tolist() == [[2, 0]] * 3


def test_own_consistent_utilities_equal_one_forward_pass_per_dimension_and_bin(device):
    from framework.rules.greedy import own_consistent_utilities

    torch.manual_seed(0)
    agent = Agent(make_cfg("algo=dac_ddpg", "critic.ensemble=2", "critic.hidden=8", "actor.hidden=8"), obs_dim=3,
                  bin_values=np.tile(np.array([-1.0, 0.0, 1.0], np.float32), (4, 1)),
                  conditioning=torch.ones(4, 4, dtype=torch.bool), device=device)
    obs, action = torch.randn(5, 3).to(device), torch.randint(0, 3, (5, 4)).to(device)
    with torch.no_grad():
        got = own_consistent_utilities(agent.critic, agent.bin_values, obs, action)
        for i in range(4):
            for b in range(3):
                a = action.clone()
                a[:, i] = b
                expected = agent.critic(obs, agent.action_values(a)).mean(0)[:, i, b]
                assert torch.allclose(got[:, i, b], expected, atol=1e-6)


# -- an autoregressive actor (actor.kind=autoregressive) ----------------------------------------------
def test_autoregressive_imitation_is_the_ce_of_each_head_given_the_drawn_earlier_actions(device):
    agent = agent_for("actor.kind=autoregressive", device=device)
    actor, obs = agent.actor, torch.randn(256, 1, device=device)
    torch.manual_seed(5)
    logits, loss = agent.rule.actor_logits_and_loss(obs)
    torch.manual_seed(5)
    drawn = actor.sample(obs)  # the same draw, in order
    torch.testing.assert_close(logits, actor(obs, drawn))  # head 1 given the drawn a_0
    assert len(drawn[:, 1].unique()) == 3 and len(drawn[:, 0].unique()) == 3
    # the labels as the factorised actor's: dim 0 best-responds to a_1 (+1: mean [0, 5, 1] -> 1, else
    # [9, 0, 0] -> 0), dim 1 to a_0 (mean table1 [-2, 0, 1] times v_0: -1 -> 0, 0 -> 0 (ties), +1 -> 2)
    labels = torch.stack([torch.where(drawn[:, 1] == 2, 1, 0), torch.where(drawn[:, 0] == 2, 2, 0)], 1)
    assert torch.equal(agent.rule.steered_bins, labels)
    assert loss.item() == pytest.approx(F.cross_entropy(logits.flatten(0, 1), labels.flatten()).item(), rel=1e-6)
    # head i learns from its own labels only: d loss / d bias_i = mean_b (pi_i - one_hot(label_i)) / N
    loss.backward()
    for i in range(2):
        by_hand = (logits[:, i].softmax(-1) - F.one_hot(labels[:, i], 3)).mean(0) / 2
        torch.testing.assert_close(actor.head_bias.grad[i], by_hand.detach())


def test_autoregressive_imitation_of_the_joint_greedy_action_teacher_forces_it(device):
    agent = agent_for("actor.kind=autoregressive", "actor.labels=joint_greedy", device=device)
    obs = torch.randn(8, 1, device=device)
    logits, loss = agent.rule.actor_logits_and_loss(obs)
    joint = critic_greedy(agent, obs)
    torch.testing.assert_close(logits, agent.actor(obs, joint))  # every head given a*_<i
    log_pi = logits.log_softmax(-1).gather(-1, joint.unsqueeze(-1)).sum((1, 2))  # log pi(a* | s)
    assert loss.item() == pytest.approx(-(log_pi / 2).mean().item(), rel=1e-6)


class SecondDimensionCritic(nn.Module):
    """Q_0 = 0 and Q_1 = [1, 2, 3] whatever the state and actions (two members): the Gumbel loss reads
    dimension 1's sample alone."""

    def __init__(self):
        super().__init__()
        self.q1 = nn.Parameter(torch.tensor([1.0, 2.0, 3.0]))
        self.ensemble, self.needs_actions = 2, True
        self.register_buffer("mask", torch.ones(2, 2, dtype=torch.bool))

    def forward(self, obs, action_values):
        q = torch.stack([torch.zeros_like(self.q1), self.q1])  # [N, bins]
        return q.expand(2, obs.shape[0], 2, 3)


@pytest.mark.parametrize("hard", [False, True])
def test_autoregressive_gumbel_reaches_an_earlier_head_through_a_later_heads_input(hard, device):
    agent = agent_for("algo=dac_ddpg", "actor.kind=autoregressive", f"actor.gumbel_hard={str(hard).lower()}",
                      device=device)
    agent.critic = SecondDimensionCritic().to(device)
    actor, obs = agent.actor, torch.randn(64, 1, device=device)
    torch.manual_seed(2)
    logits, loss = agent.rule.actor_logits_and_loss(obs)
    torch.manual_seed(2)
    sample, _ = actor.relaxed_sample(obs, agent.rule.relax)
    assert loss.item() == pytest.approx(-(sample[:, 1] @ torch.tensor([1.0, 2.0, 3.0], device=device)).mean().item())
    if hard:  # straight-through: one-hot forward, so the chain's logits are the teacher-forced ones of the draw
        torch.testing.assert_close(logits, actor(obs, sample.argmax(-1)))
    loss.backward()
    assert actor.head_bias.grad[0].abs().sum() > 0 and actor.head_weight.grad[0].abs().sum() > 0
    assert all(p.grad is None for p in agent.critic.parameters())
    # without the chain (no context weights) head 0 gets nothing: the loss reads dimension 1 alone
    actor.zero_grad()
    with torch.no_grad():
        actor.context.zero_()
    agent.rule.actor_logits_and_loss(obs)[1].backward()
    assert actor.head_bias.grad[0].abs().sum() == 0
