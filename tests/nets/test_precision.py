"""precision=bf16 and compile=true change how the update runs, not what it computes."""
import numpy as np
import pytest
import torch

from framework.agents.template import Agent
from tests.helpers import make_cfg

OBS_DIM, N, BINS, B = 6, 3, 3, 32
SMALL = ("critic.ensemble=2", "critic.hidden=64", "actor.hidden=32", "critic.layers=2", "actor.layers=2",
         "batch_size=32")


def agent_and_batches(*overrides, seed=0):
    cfg = make_cfg(*SMALL, *overrides)
    torch.manual_seed(seed)
    mask = ~torch.eye(N, dtype=torch.bool) if cfg.strategy.name == "others" else torch.zeros(N, N, dtype=torch.bool)
    agent = Agent(cfg, OBS_DIM, np.tile(np.linspace(-1, 1, BINS, dtype=np.float32), (N, 1)), mask,
                  torch.device("cpu"))
    g = torch.Generator().manual_seed(1)
    batches = [{"obs": torch.randn(B, OBS_DIM, generator=g), "action": torch.randint(0, BINS, (B, N), generator=g),
                "reward": torch.randn(B, generator=g), "discount": torch.full((B,), 0.97),
                "next_obs": torch.randn(B, OBS_DIM, generator=g)} for _ in range(4)]
    return agent, batches


def run(agent, batches, n):
    logs = []
    for u in range(n):
        torch.manual_seed(100 + u)  # the same actor samples for both agents
        logs.append(agent.update(batches[u % len(batches)]))
    return logs


@pytest.mark.parametrize("algo", ["decqn", "dac_ac"])
def test_bf16_runs_matmuls_in_bf16_and_keeps_losses_close(algo):
    eager, batches = agent_and_batches(f"algo={algo}")
    bf16, _ = agent_and_batches(f"algo={algo}", "precision=bf16")
    obs = batches[0]["obs"]
    with bf16.autocast():
        q = bf16.critic(obs, bf16.action_values(batches[0]["action"]) if bf16.critic.needs_actions else None)
        logits = bf16.actor(obs) if bf16.actor is not None else torch.zeros(1)
    assert q.dtype == torch.float32 and logits.dtype == torch.float32  # outputs back in fp32
    q32 = eager.critic(obs, eager.action_values(batches[0]["action"]) if eager.critic.needs_actions else None)
    assert 0 < (q - q32).abs().max() < 0.05 * q32.abs().max()  # bf16 rounding: different, but close
    ref, var = run(eager, batches, 6), run(bf16, batches, 6)
    for a, b in zip(ref, var):
        assert b["critic_loss"] == pytest.approx(a["critic_loss"], rel=0.02)
        if "actor_loss" in a:
            assert b["actor_loss"] == pytest.approx(a["actor_loss"], rel=0.02)
    assert all(p.dtype == torch.float32 for p in bf16.critic.parameters())  # fp32 master weights
    assert bf16.critic_opt.state[next(bf16.critic.parameters())]["exp_avg"].dtype == torch.float32


def test_compiled_update_equals_eager_and_keeps_state_dict_keys():
    eager, batches = agent_and_batches("algo=decqn")
    compiled, _ = agent_and_batches("algo=decqn", "compile=true")
    ref, var = run(eager, batches, 3), run(compiled, batches, 3)
    for a, b in zip(ref, var):
        assert b["critic_loss"] == pytest.approx(a["critic_loss"], rel=1e-4)
    # Checkpoints move between compiled and eager runs: same keys, and the same weights after the same updates.
    state = compiled.state_dict()
    assert state["critic"].keys() == eager.state_dict()["critic"].keys()
    for name, value in eager.critic.state_dict().items():
        torch.testing.assert_close(state["critic"][name], value, rtol=1e-4, atol=1e-6)
