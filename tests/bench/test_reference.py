"""The reference update (the published REValueD code's structure) and the bench's --reference column."""
import torch
import torch.nn.functional as F

from framework.bench.reference import ReferenceAgent
from framework.bench.run import run_benchmark
from framework.bench.settings import quick_settings
from tests.helpers import TINY_BENCH

OBS, N, BINS, K, B, H = 5, 3, 3, 4, 8, 16


def batch(seed=0):
    g = torch.Generator().manual_seed(seed)
    return {"obs": torch.randn(B, OBS, generator=g), "action": torch.randint(0, BINS, (B, N), generator=g),
            "reward": torch.randn(B, generator=g), "discount": torch.full((B,), 0.97),
            "next_obs": torch.randn(B, OBS, generator=g)}


def test_the_critic_is_one_residual_block_one_layer_norm_and_per_dimension_heads_per_member():
    agent = ReferenceAgent(OBS, N, BINS, ensemble=K, hidden=H, lr=1e-4, tau=1e-3, grad_clip=40.0)
    c, obs = agent.critic, batch()["obs"]
    q = c(obs)
    assert q.shape == (B, K, N, BINS)
    k, i = 2, 1  # member k, dimension i, by hand: input layer (no activation), x + relu(fc2(relu(fc1 x))), LN, head i
    x = obs @ c.w_in[k] + c.b_in[k]
    x = F.layer_norm(x + torch.relu(torch.relu(x @ c.w1[k] + c.b1[k]) @ c.w2[k] + c.b2[k]), (H,),
                     c.norm.weight, c.norm.bias)
    torch.testing.assert_close(q[:, k, i], x @ c.w_heads[k, i] + c.b_heads[k, i])


def test_the_loss_is_huber_on_the_mean_utility_against_the_mean_target_and_the_regulariser_adds_to_it():
    plain = ReferenceAgent(OBS, N, BINS, ensemble=K, hidden=H, lr=1e-3, tau=0.5, grad_clip=40.0)
    regularised = ReferenceAgent(OBS, N, BINS, ensemble=K, hidden=H, lr=1e-3, tau=0.5, grad_clip=40.0,
                                 regulariser_beta=0.5)
    b = batch()
    with torch.no_grad():  # y = r + discount * mean_i max_b mean_k Qbar(s', b); Q(s, a) = mean_i Q_i(s, a_i)
        y = b["reward"] + b["discount"] * plain.critic_target(b["next_obs"]).mean(1).max(-1).values.mean(-1)
        q = plain.critic(b["obs"]).gather(-1, b["action"][:, None, :, None].expand(B, K, N, 1)).squeeze(-1).mean(-1)
        expected = F.huber_loss(q, y[:, None].expand(B, K)).item()
    first_plain, first_reg = plain.update(b)["loss"], regularised.update(b)["loss"]
    assert abs(first_plain - expected) < 1e-6
    assert first_reg == first_plain  # both start with target = critic: the regulariser is 0
    second_plain, second_reg = plain.update(batch(1))["loss"], regularised.update(batch(1))["loss"]
    assert second_reg > second_plain  # after a step the critic and its target differ: a positive term


def test_the_bench_times_the_reference_beside_decqn_and_revalued_rows_only():
    settings = quick_settings(**{**TINY_BENCH, "algos": ["decqn", "revalued", "dac_ac[torso_heads]"],
                                 "reference": True, "baseline": False})
    rows = {r["algo"]: r for r in run_benchmark(settings)["rows"]}
    assert set(rows["decqn"]["reference"]) == {"published"}
    assert set(rows["revalued"]["reference"]) == {"published", "regularised"}
    assert rows["dac_ac[torso_heads]"]["reference"] is None  # a coordinated critic with an actor: no counterpart
    ref = rows["revalued"]["reference"]["published"]
    assert ref["ratio_min"] <= ref["ratio"] <= ref["ratio_max"] and ref["updates_per_s"]["median"] > 0
