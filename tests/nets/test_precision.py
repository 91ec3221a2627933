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


# -- precision=auto and the refusal of bf16 where it is not native ---------------------------------
NOT_NATIVE = (False, "no AMX or AVX512_BF16: bf16 matmuls run 22-350x slower than fp32")


def validated(*overrides):
    from framework.config import compose, validate

    cfg = compose(["device=cpu", *overrides])
    validate(cfg)
    return cfg


@pytest.fixture
def bf16_native(monkeypatch):
    """Pretend the hardware report says bf16 is native (True) or not (False)."""
    import framework.nets.precision as precision

    def pretend(native: bool):
        monkeypatch.setattr(precision, "bf16_support", lambda device: (True, "AMX (amx_bf16)") if native else NOT_NATIVE)

    return pretend


@pytest.mark.parametrize("native, choice", [(True, "bf16"), (False, "fp32")])
def test_auto_picks_bf16_only_where_native_and_fp32_for_td3(bf16_native, native, choice):
    from framework.nets.precision import run_precision

    bf16_native(native)
    cpu = torch.device("cpu")
    assert run_precision(validated("precision=auto"), cpu) == choice
    assert run_precision(validated("algo=td3", "precision=auto"), cpu) == "fp32"  # TD3 and SAC: fp32 only
    assert run_precision(validated("precision=fp32"), cpu) == "fp32"
    agent, _ = agent_and_batches("algo=decqn", "precision=auto")
    with agent.autocast():  # the update's passes run as auto chose
        product = torch.ones(4, 4) @ torch.ones(4, 4)
    assert product.dtype == (torch.bfloat16 if choice == "bf16" else torch.float32)


def test_bf16_where_not_native_is_refused_unless_forced(bf16_native):
    from framework.errors import ConfigError

    bf16_native(False)
    with pytest.raises(ConfigError) as refused:
        validated("precision=bf16")
    message = str(refused.value)
    assert message.startswith("precision=bf16 on ") and "(cpu)" in message and "\n" not in message
    assert "22-350x slower" in message  # the penalty
    assert "use precision=fp32" in message and "precision=bf16 precision_force=true" in message  # the ways out
    assert validated("precision=bf16", "precision_force=true").precision == "bf16"
    validated("precision=auto")
    with pytest.raises(ConfigError, match="precision_force must be true or false, got 'yes'"):
        validated("precision_force=yes")
    with pytest.raises(ConfigError, match="precision must be one of fp32, bf16, auto, got 'fp16'"):
        validated("precision=fp16")
    with pytest.raises(ConfigError, match="runs fp32 eager"):  # TD3 is refused bf16 even when forced
        validated("algo=td3", "precision=bf16", "precision_force=true")
    bf16_native(True)
    validated("precision=bf16")


def test_the_command_line_refuses_bf16_where_not_native_with_one_line_and_exit_2(tmp_path):
    import subprocess
    import sys

    from tests.helpers import ROOT

    # A fresh process whose CPU reads as an AVX2-only one (the refusal comes before any work).
    script = ("import framework.hardware as h; h._cpu_flags = lambda: frozenset({'avx2', 'fma'}); "
              "from framework.cli import main; main()")
    out = tmp_path / "run"
    result = subprocess.run([sys.executable, "-c", script, "precision=bf16", "device=cpu", f"out_dir={out}"],
                            cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert result.returncode == 2, result.stderr
    assert result.stderr.count("\n") == 1 and result.stderr.startswith("error: precision=bf16 on ")
    assert "22-350x slower than fp32" in result.stderr and "precision_force=true" in result.stderr
    assert not out.exists()  # nothing written


# -- compile=auto: on for runs long enough to repay compiling ---------------------------------------
def test_compile_auto_is_on_for_long_runs_only_where_a_compiler_is_found(monkeypatch):
    import framework.nets.precision as precision
    from framework.nets.precision import AUTO_COMPILE_MIN_UPDATES, planned_updates, run_compile

    cpu = torch.device("cpu")
    monkeypatch.setattr(precision, "compiler_found", lambda device: True)
    long_run = validated("total_steps=1000000", "warmup_steps=5000")
    assert planned_updates(long_run) == 995_000 and run_compile(long_run, cpu)
    # (total - warm-up) * updates_per_step: 25k steps at 0.5 per step fall short of 20k updates by 2.5k.
    short = validated("total_steps=40000", "warmup_steps=5000", "updates_per_step=0.5")
    assert planned_updates(short) == 17_500 < AUTO_COMPILE_MIN_UPDATES and not run_compile(short, cpu)
    assert not run_compile(validated("total_steps=600", "warmup_steps=300"), cpu)  # a smoke run: eager
    assert not run_compile(validated("algo=td3", "total_steps=1000000"), cpu)  # TD3 and SAC: eager always
    assert run_compile(validated("compile=true", "total_steps=600"), cpu)  # true and false as given
    assert not run_compile(validated("compile=false", "total_steps=1000000"), cpu)
    monkeypatch.setattr(precision, "compiler_found", lambda device: False)
    assert not run_compile(long_run, cpu)  # no compiler: eager, not a failed build


def test_compile_auto_is_decided_by_the_training_run_and_the_key_refuses_other_words(tmp_path, monkeypatch):
    import framework.nets.precision as precision
    from framework.errors import ConfigError
    from framework.train import Trainer
    from tests.helpers import TINY_RUN

    def compiled(agent):
        return agent.critic._compiled_call_impl is not None and agent.critic_target._compiled_call_impl is not None

    monkeypatch.setattr(precision, "compiler_found", lambda device: True)
    agent, _ = agent_and_batches("algo=decqn")  # an agent outside a run: compile=auto (the default) is eager
    assert agent.cfg.compile == "auto" and not compiled(agent)
    assert compiled(agent_and_batches("algo=decqn", "compile=true")[0])
    # A run builds its agent and compiles it where auto says so (compiling itself waits for the first call).
    assert compiled(Trainer(make_cfg(*TINY_RUN, "algo=decqn", "total_steps=1000000"), tmp_path / "long").agent)
    assert not compiled(Trainer(make_cfg(*TINY_RUN, "algo=decqn", "total_steps=2000"), tmp_path / "short").agent)
    with pytest.raises(ConfigError, match="compile must be true, false or auto, got 'maybe'"):
        validated("compile=maybe")
    with pytest.raises(ConfigError, match="runs fp32 eager"):
        validated("algo=sac", "compile=true")
    validated("algo=sac")  # compile=auto: eager for it, not refused


def test_compiled_autoregressive_actor_trains_as_the_eager_one():
    """compile=true compiles the actor's forward (the teacher-forced pass); its sequential sample and
    argmax run eager, on the same parameters."""
    eager, batches = agent_and_batches("algo=dac_ac", "actor.kind=autoregressive")
    compiled, _ = agent_and_batches("algo=dac_ac", "actor.kind=autoregressive", "compile=true")
    ref, var = run(eager, batches, 4), run(compiled, batches, 4)
    for a, b in zip(ref, var):
        assert b["critic_loss"] == pytest.approx(a["critic_loss"], rel=1e-4)
        if "actor_loss" in a:
            assert b["actor_loss"] == pytest.approx(a["actor_loss"], rel=1e-4)
    assert compiled.state_dict()["actor"].keys() == eager.state_dict()["actor"].keys()
