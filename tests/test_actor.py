"""The actors: the factorised one samples each dimension from its own softmax; the autoregressive one
is a distribution over joint actions whose head i reads only the dimensions before it."""
import itertools

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from framework.actor import AutoregressiveActor, FactorisedActor, build_actor, dimension_order, with_epsilon_noise
from framework.build import check_buildable
from framework.config import compose, validate
from framework.envs import make_env
from framework.errors import ConfigError


def test_samples_follow_each_dimensions_softmax(device):
    torch.manual_seed(0)
    actor = FactorisedActor(obs_dim=3, n_dims=2, bins=3, hidden=4, layers=1).to(device)
    logits = torch.tensor([[0.0, 1.0, 2.0], [3.0, -30.0, 3.0]], device=device)  # dimension 1: bin 1 all but impossible
    actor.forward = lambda obs: logits.expand(obs.shape[0], -1, -1)
    samples = actor.sample(torch.zeros(20000, 3, device=device))
    assert samples.device.type == device.type
    assert samples.shape == (20000, 2) and samples.dtype == torch.int64
    freq = torch.stack([torch.bincount(samples[:, i], minlength=3) for i in range(2)]).float() / 20000
    assert torch.allclose(freq, logits.softmax(-1), atol=0.015), freq
    assert (samples[:, 1] != 1).all()


# -- the autoregressive actor ---------------------------------------------------------------------
ORDER = [2, 0, 1]  # not the index order, so that a mask built in index order fails


def autoregressive(device, obs_dim=4, n_dims=3, bins=3, order=ORDER, coupling=1.0):
    """An autoregressive actor whose context weights are scaled by `coupling` (large: strongly
    dependent conditionals)."""
    torch.manual_seed(0)
    actor = AutoregressiveActor(obs_dim, n_dims, bins, hidden=16, layers=2, order=order).to(device)
    with torch.no_grad():
        actor.context.mul_(coupling)
    return actor


def all_joint_actions(n_dims, bins, device):
    return torch.tensor(list(itertools.product(range(bins), repeat=n_dims)), device=device)  # row-major


def joint_log_probabilities(actor, obs, actions):
    """log pi(a | s) for each state of obs [S, obs_dim] and joint action of actions [J, N]: [S, J]."""
    S, J = obs.shape[0], actions.shape[0]
    logits = actor(obs.repeat_interleave(J, 0), actions.repeat(S, 1))
    return logits.log_softmax(-1).gather(-1, actions.repeat(S, 1).unsqueeze(-1)).sum((1, 2)).view(S, J)


def test_joint_probabilities_from_teacher_forced_logits_sum_to_one(device):
    actor = autoregressive(device, coupling=5.0)
    obs = torch.randn(7, 4, device=device)
    actions = all_joint_actions(3, 3, device)  # 27
    total = joint_log_probabilities(actor, obs, actions).exp().sum(-1)
    torch.testing.assert_close(total, torch.ones(7, device=device))
    joint = actor.joint_probabilities(obs[:1])
    assert joint.shape == (3, 3, 3) and joint.sum().item() == pytest.approx(1.0, abs=1e-5)
    # and the conditionals are not independent: the joint is not the product of its marginals
    marginals = [joint.sum(tuple(d for d in range(3) if d != i)) for i in range(3)]
    product = marginals[0][:, None, None] * marginals[1][None, :, None] * marginals[2][None, None, :]
    assert (joint - product).abs().max() > 0.02


def test_head_i_reads_only_the_actions_before_it_in_the_order(device):
    actor = autoregressive(device)
    obs = torch.randn(5, 4, device=device)
    position = {i: p for p, i in enumerate(ORDER)}
    for i in range(3):
        one_hot = F.one_hot(torch.randint(0, 3, (5, 3), device=device), 3).float().requires_grad_()
        actor.logits_given(obs, one_hot)[:, i].sum().backward()
        reads = one_hot.grad.abs().sum((0, 2))  # [N_j]
        for j in range(3):
            if position[j] >= position[i]:
                assert reads[j] == 0, (i, j)  # itself and every later dimension: no gradient at all
        assert any(reads[j] > 0 for j in range(3) if position[j] < position[i]) or position[i] == 0


def test_sequential_sample_follows_the_product_of_conditionals(device):
    actor = autoregressive(device, coupling=5.0)
    obs = torch.randn(1, 4, device=device)
    torch.manual_seed(1)
    n = 40000
    samples = actor.sample(obs.expand(n, -1))
    counts = torch.bincount((samples * torch.tensor([9, 3, 1], device=device)).sum(-1), minlength=27).float()
    expected = joint_log_probabilities(actor, obs, all_joint_actions(3, 3, device))[0].exp() * n
    chi_square = ((counts - expected) ** 2 / expected.clamp_min(1e-9)).sum().item()
    assert chi_square < 55  # 26 degrees of freedom: the 0.1% tail starts at 54.1
    # the same test rejects independent per-dimension sampling from the first head's-eye marginals
    marginal_logits = actor(obs.expand(n, -1), torch.zeros(n, 3, dtype=torch.long, device=device))
    wrong = torch.distributions.Categorical(logits=marginal_logits).sample()
    wrong_counts = torch.bincount((wrong * torch.tensor([9, 3, 1], device=device)).sum(-1), minlength=27).float()
    assert ((wrong_counts - expected) ** 2 / expected.clamp_min(1e-9)).sum().item() > 200


def test_greedy_is_the_sequential_argmax(device):
    actor = autoregressive(device, coupling=5.0)
    obs = torch.randn(64, 4, device=device)
    by_hand = torch.zeros(64, 3, dtype=torch.long, device=device)
    for i in ORDER:  # head i's argmax given the earlier argmaxes (later entries still 0: unread)
        by_hand[:, i] = actor(obs, by_hand)[:, i].argmax(-1)
    assert torch.equal(actor.greedy(obs), by_hand)
    independent = actor(obs, torch.zeros_like(by_hand)).argmax(-1)  # every head given a = 0: not the same
    assert not torch.equal(independent, by_hand)


def test_logits_drawn_in_order_equal_the_teacher_forced_logits_of_the_draw(device):
    actor = autoregressive(device, coupling=5.0)
    obs = torch.randn(32, 4, device=device)
    one_hot, logits = actor.relaxed_sample(obs, lambda z: F.one_hot(z.argmax(-1), 3).float())
    torch.testing.assert_close(logits, actor(obs, one_hot.argmax(-1)))
    torch.manual_seed(3)
    picked, forced = actor.pick_with_logits(obs, "sample")
    torch.manual_seed(3)
    assert torch.equal(picked, actor.sample(obs))
    torch.testing.assert_close(forced, actor(obs, picked))
    assert forced.requires_grad and not picked.requires_grad


def test_inactive_bins_are_never_drawn_nor_given_probability(device):
    actor = autoregressive(device, bins=5, coupling=5.0)
    actor.set_active_bins(torch.tensor([True, False, True, False, True], device=device))
    obs = torch.randn(2000, 4, device=device)
    for action in (actor.sample(obs), actor.greedy(obs)):
        assert set(action.unique().tolist()) <= {0, 2, 4}
    assert actor(obs, actor.sample(obs)).softmax(-1)[..., [1, 3]].max() == 0


def test_actor_kind_and_order_keys():
    assert type(build_actor(compose(["algo=dac_ac"]).actor, 4, 3, 3)).__name__ == "FactorisedActor"
    built = build_actor(compose(["algo=dac_ac", "actor.kind=autoregressive"]).actor, 4, 3, 3)
    assert isinstance(built, AutoregressiveActor) and built.order == [0, 1, 2]
    with pytest.raises(ConfigError, match="actor.kind must be one of factorised, autoregressive, got 'joint'"):
        validate(compose(["algo=dac_ac", "actor.kind=joint"]))
    with pytest.raises(ConfigError, match="actor.order must be one of index, kinematic"):
        validate(compose(["algo=dac_ac", "actor.kind=autoregressive", "actor.order=tree"]))
    with pytest.raises(ConfigError, match="actor.order=kinematic orders an autoregressive actor's dimensions"):
        validate(compose(["algo=dac_ac", "actor.order=kinematic"]))
    with pytest.raises(ConfigError, match="actor.kind=autoregressive needs agent=template with actor.rule one of "
                                          "gumbel, imitation; got agent=template actor.rule=none"):
        validate(compose(["algo=decqn", "actor.kind=autoregressive"]))
    with pytest.raises(ConfigError, match="actor.kind=autoregressive takes no actor-side extra_losses"):
        validate(compose(["algo=dac_ac_bc", "actor.kind=autoregressive", "dataset=anything"]))
    with pytest.raises(ConfigError, match="actor.order=kinematic needs an environment with a MuJoCo kinematic tree"):
        check_buildable(compose(["algo=dac_ac", "actor.kind=autoregressive", "actor.order=kinematic",
                                 "env=coord_pairs"]))
    check_buildable(compose(["algo=dac_ac", "actor.kind=autoregressive", "actor.order=kinematic", "env=cheetah_run"]))


def test_kinematic_order_reaches_the_actor():
    env = make_env(compose(["env=walker_walk"]).env, 0)
    assert dimension_order("kinematic", env.n_dims, env.structure) == env.structure.kinematic_order()


def test_epsilon_noise_without_a_generator_says_it_needs_one():
    greedy = np.array([1, 2, 0])
    assert with_epsilon_noise(greedy, 0.0, None, 3) is greedy  # no noise: no generator needed
    with pytest.raises(ValueError, match="epsilon=0.5 needs rng, a numpy Generator"):
        with_epsilon_noise(greedy, 0.5, None, 3)
