"""The fidelity diagnostics: the actor's entropy and its agreement with the bins its rule steers it to,
and the evaluation greedy on the critic alone."""
import math

import numpy as np
import pytest
import torch

from framework.envs import make_env
from framework.agents.template import actor_diagnostics
from framework.build import build_agent
from framework.train import evaluate, greedy_policy
from tests.helpers import make_cfg
from tests.helpers import agent_for, pin_actor


def test_entropy_and_agreement_on_a_hand_made_case(device):
    # dimension 0: uniform over 3 bins (entropy log 3), argmax 0; dimension 1: probabilities (1/2, 1/2, 0).
    logits = torch.tensor([[[0.0, 0.0, 0.0], [0.0, 0.0, -math.inf]]], device=device)
    out = actor_diagnostics(logits, steered_bins=torch.tensor([[0, 2]], device=device))
    assert out["actor_entropy"].item() == pytest.approx((math.log(3) + math.log(2)) / 2)
    assert out["actor_agreement"].item() == 0.5  # dimension 0 agrees, dimension 1 (argmax 0, steered 2) does not
    assert set(actor_diagnostics(logits, None)) == {"actor_entropy"}


def test_imitation_steers_to_its_labels(device):
    agent = agent_for(device=device)
    pin_actor(agent, [0, 2])
    obs = torch.zeros(4, 1, device=device)
    agent.rule.actor_logits_and_loss(obs)
    assert agent.rule.steered_bins.tolist() == [[1, 0]] * 4  # the labels of test_actor_rules' hand-made case
    soft = agent_for("actor.imitation_tau=0.5", device=device)
    pin_actor(soft, [0, 2])
    soft.rule.actor_logits_and_loss(obs)
    assert soft.rule.steered_bins.tolist() == [[1, 0]] * 4  # soft labels: their argmax


def test_gumbel_steers_to_the_critics_best_response_to_its_sample(device):
    agent = agent_for("algo=dac_ddpg", "actor.gumbel_temperature=0.01", device=device)
    pin_actor(agent, [0, 2])  # the soft sample is (almost exactly) a = (-1, +1)
    agent.rule.actor_loss(torch.zeros(4, 1, device=device))
    assert agent.rule.steered_bins.tolist() == [[1, 0]] * 4


def test_update_logs_the_actor_diagnostics_only_at_actor_updates(device):
    cfg = make_cfg("algo=dac_ac", "env=cartpole_swingup", "critic.ensemble=2", "critic.hidden=16", "actor.hidden=16",
                   "batch_size=8", "actor_freq=2")
    env = make_env(cfg.env, 0)
    agent = build_agent(cfg, env, device)
    batch = {"obs": torch.randn(8, env.obs_dim), "action": torch.randint(0, 3, (8, 1)), "reward": torch.randn(8),
             "discount": torch.full((8,), 0.99), "next_obs": torch.randn(8, env.obs_dim)}
    first, second = agent.update(batch), agent.update(batch)
    assert "actor_agreement" not in first and 0.0 <= second["actor_agreement"] <= 1.0
    assert 0.0 <= second["actor_entropy"] <= math.log(3) + 1e-6


def test_critic_greedy_evaluation_acts_as_the_none_rule_on_the_same_critic(device):
    overrides = ["env=walker_walk", "env.action_repeat=8", "critic.ensemble=2", "critic.hidden=16", "actor.hidden=16",
                 "eval_episodes=2", "seed=3"]
    cfg = make_cfg("algo=dac_ac", *overrides)
    greedy_cfg = make_cfg("algo=dac_ac", "actor.rule=none", *overrides)
    env = make_env(cfg.env, 0)
    torch.manual_seed(0)
    agent = build_agent(cfg, env, device)
    greedy_agent = build_agent(greedy_cfg, env, device)
    greedy_agent.critic.load_state_dict(agent.critic.state_dict())
    critic_greedy = evaluate(agent.act_critic_greedy, env, cfg, eval_index=1)
    np.testing.assert_array_equal(critic_greedy, evaluate(greedy_policy(greedy_agent), env, cfg, eval_index=1))
    # ... and it is not the actor's own greedy return (a random actor and a random critic disagree)
    assert not np.array_equal(critic_greedy, evaluate(greedy_policy(agent), env, cfg, eval_index=1))


@pytest.mark.parametrize("behaviour", ["sample", "greedy"])
def test_behaviour_explores_around_a_sample_or_the_argmax(behaviour, device):
    agent = agent_for(f"actor.behaviour={behaviour}", device=device)
    last = agent.actor.net[-1]
    with torch.no_grad():  # probabilities (0.2, 0.6, 0.2) in each dimension: argmax 1
        last.weight.zero_()
        last.bias.copy_(torch.log(torch.tensor([0.2, 0.6, 0.2])).repeat(2))
    torch.manual_seed(0)
    picks = agent.rule.behaviour_actions(torch.zeros(8, 1, device=device))
    argmax_only = picks.tolist() == [[1, 1]] * 8
    assert argmax_only == (behaviour == "greedy")  # 16 samples all at the argmax: p = 0.6^16 < 3e-4


@pytest.mark.parametrize("temperature, argmax_share", [(1.0, 0.6), (0.25, 0.6 ** 4 / (2 * 0.2 ** 4 + 0.6 ** 4)),
                                                       (100.0, 0.6 ** 0.01 / (2 * 0.2 ** 0.01 + 0.6 ** 0.01))])
def test_behaviour_temperature_samples_from_the_tempered_actor(temperature, argmax_share, device):
    agent = agent_for(f"actor.behaviour_temperature={temperature}", device=device)
    last = agent.actor.net[-1]
    with torch.no_grad():  # probabilities (0.2, 0.6, 0.2): tempered, p_b ~ p_b^(1/T)
        last.weight.zero_()
        last.bias.copy_(torch.log(torch.tensor([0.2, 0.6, 0.2])).repeat(2))
    torch.manual_seed(0)
    picks = agent.rule.behaviour_actions(torch.zeros(20000, 1, device=device))
    assert (picks == 1).float().mean().item() == pytest.approx(argmax_share, abs=0.01)


def test_next_actions_for_the_targets_are_a_sample_or_the_argmax(device):
    agent = agent_for("actor.next_actions=greedy", device=device)
    pin_actor(agent, [0, 2])
    values = agent.rule.next_action_values(torch.zeros(3, 1, device=device))
    assert values.tolist() == [[-1.0, 1.0]] * 3


def test_actor_choices_are_checked():
    from framework.config import validate
    from framework.errors import ConfigError

    with pytest.raises(ConfigError, match="actor.behaviour must be one of sample, greedy, critic, got 'argmax'"):
        validate(make_cfg("actor.behaviour=argmax"))
    with pytest.raises(ConfigError, match="actor.next_actions must be one of sample, greedy, got 'critic'"):
        validate(make_cfg("actor.next_actions=critic"))  # only the behaviour can follow the critic
    with pytest.raises(ConfigError, match="actor.target_greedy=online picks the critic's next action a\\* for "
                                          "actor.rule=none; actor.rule=imitation takes its actor's"):
        validate(make_cfg("algo=dac_ac", "actor.target_greedy=online"))  # DAC-AC bootstraps from a' ~ pi
    validate(make_cfg("algo=dcg", "actor.target_greedy=online"))  # DCG's double Q


class OwnActionCritic(torch.nn.Module):
    """C_i = every dimension, i included (`full`): both members output 1 at the bin whose value each
    dimension's own input holds and 100 (never trained there) at the other bins."""
    ensemble, needs_actions = 2, True

    def __init__(self):
        super().__init__()
        self.register_buffer("mask", torch.ones(2, 2, dtype=torch.bool))

    def forward(self, obs, action_values):
        own_bin = (action_values.round().long() + 1)  # values -1, 0, +1 -> bins 0, 1, 2: [B, N]
        q = torch.full((obs.shape[0], 2, 3), 100.0, device=obs.device).scatter(-1, own_bin.unsqueeze(-1), 1.0)
        return q.expand(2, -1, -1, -1)


@pytest.mark.parametrize("own_next_value, expected", [("max", 100.0), ("picked", 1.0)])
def test_own_next_value_reads_the_max_or_the_entry_at_the_picked_own_action(own_next_value, expected, device):
    agent = agent_for("algo=dac_ddpg", "actor.next_actions=greedy", f"actor.own_next_value={own_next_value}",
                      device=device)
    pin_actor(agent, [0, 2])
    agent.critic = agent.critic_target = OwnActionCritic().to(device)
    assert agent.rule.next_values(torch.zeros(3, 1, device=device)).tolist() == [[expected, expected]] * 3


class OwnRisingCritic(OwnActionCritic):
    """OwnActionCritic with the output at the own input's bin b equal to b + 1: scored own-consistently
    (bin b with a_i = b), every dimension's best response is bin 2, worth 3."""

    def forward(self, obs, action_values):
        own_bin = (action_values.round().long() + 1)  # [B, N]
        q = torch.full((obs.shape[0], 2, 3), 100.0, device=obs.device).scatter(-1, own_bin.unsqueeze(-1),
                                                                                 (own_bin + 1.0).unsqueeze(-1))
        return q.expand(2, -1, -1, -1)


@pytest.mark.parametrize("own_next_value, expected", [("max", 100.0), ("picked", 3.0)])
def test_the_greedy_rules_own_next_value_reads_the_max_or_the_best_responses_own_entry(own_next_value, expected,
                                                                                        device):
    from framework.agents.template import Agent
    from tests.helpers import BIN_VALUES

    cfg = make_cfg("algo=decqn", "strategy=full", "critic.loss_mode=per_dimension", "critic.ensemble=2",
                   "critic.hidden=8", f"actor.own_next_value={own_next_value}")
    agent = Agent(cfg, obs_dim=1, bin_values=BIN_VALUES, conditioning=torch.ones(2, 2, dtype=torch.bool),
                  device=device)
    agent.critic = agent.critic_target = OwnRisingCritic().to(device)
    next_obs = torch.zeros(3, 1, device=device)
    assert agent.rule.greedy_actions(next_obs).tolist() == [[2, 2]] * 3
    assert agent.rule.next_values(next_obs).tolist() == [[expected, expected]] * 3
