"""The benchmark harness on one tiny shape (no timing assertions): its json, its FLOP count, and
the baseline's agreement check."""
import json

import pytest
import torch

from framework.bench import (BaselineAgent, BaselineMismatch, BenchSettings, build_agent, check_agreement, compose_cfg,
                             loop_overhead, make_batches, parse_algo, quick_settings, row_overrides, run_benchmark,
                             format_table, update_flop, write_json)
from framework.bench.timing import Timed, peak_matmul_gflops
from framework.hardware import describe
from tests.helpers import B, CPU, HIDDEN, K, N, OBS
from tests.helpers import TINY_BENCH as TINY



def tiny_agent(algo: str):
    settings = BenchSettings(**{k: v for k, v in TINY.items() if k != "shapes"})
    cfg = compose_cfg(row_overrides(settings, parse_algo(algo), CPU))
    return build_agent(cfg, OBS, N, 3, CPU, seed=0), cfg


@pytest.fixture(scope="module")
def doc(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench") / "bench.json"
    write_json(run_benchmark(quick_settings(**TINY)), out)
    return json.loads(out.read_text())


def test_quick_run_writes_every_documented_field(doc):
    assert doc["schema"] == 1
    assert {"device", "device_name", "cpu_model", "isa", "bf16_native", "bf16_why", "torch", "threads"} <= set(doc["machine"])
    assert doc["peak"]["fp32_gflops"] > 0 and doc["peak"]["gemm_n"] == 64 and doc["peak"]["fp32_n"] == 64
    assert format_table(doc).startswith(f"machine: {describe(doc['machine'])}\n")
    assert doc["allocator"]["mode"] == "default" and doc["overhead"] == []
    assert [r["algo"] for r in doc["rows"]] == ["decqn", "revalued", "dac_ac[per_dimension]",
                                                "dac_ac[torso_heads]", "dac_ddpg"]
    for r in doc["rows"]:
        assert r["status"] == "ok", r["status"]
        assert 0 < r["first_update_s"] < 60  # under the default bound
        assert (r["shape"], r["obs_dim"], r["n_dims"], r["ensemble"], r["batch"]) == ("tiny", OBS, N, K, B)
        u = r["updates_per_s"]
        assert u["min"] <= u["median"] <= u["max"] and len(u["repeats"]) == 2 and u["page_faults_per_update"] >= 0
        assert r["gflop_per_update"] > 0 and r["gflops"] > 0 and r["peak_fraction"] > 0
        assert r["s_per_10k_updates"] == pytest.approx(1e4 / u["median"])
        assert {"peak_mib", "static_mib", "dynamic_mib", "method"} <= set(r["memory"])
        assert r["memory"]["static_mib"] > 0
        base = r["baseline"]
        assert base["status"] == "ok" and base["agreement"]["max_rel_diff"] <= 1e-4
        assert base["updates_per_s"]["median"] > 0 and r["speedup"] > 0
        assert "critic_loss" in base["agreement"]["losses"]
    backbones = {r["algo"]: r["backbone"] for r in doc["rows"]}
    assert backbones["dac_ac[torso_heads]"] == "torso_heads" and backbones["dac_ddpg"] == "shared"
    assert "actor_loss" in doc["rows"][2]["baseline"]["agreement"]["losses"]


def test_compute_tables_render_from_the_json(doc):
    from paper_figures.tables_compute import render_markdown

    text = render_markdown(doc, {"Cheetah-Run": "tiny", "Humanoid": "absent"})
    assert "Table 2: Cheetah-Run" in text and "Table 3: Humanoid" in text
    assert doc["machine"]["device_name"] in text
    assert "| TD3 | 48.8 | — |" in text and "| DAC-AC | 133.8 | — |" in text


def test_flop_count_matches_hand_computation():
    # 2 * members * batch * in * out per linear layer; one hidden layer of 4, bins 3.
    shared = 2 * K * B * (OBS * 4 + 4 * (N * 3))            # DecQN: [5 -> 4 -> 6] per member = 2816
    actor = 2 * B * (OBS * 4 + 4 * (N * 3))                  # actor [5 -> 4 -> 6] = 1408
    per_dim = 2 * (K * N) * B * ((OBS + N) * 4 + 4 * 3)      # [7 -> 4 -> 3] per (member, dim) = 5120
    full = 2 * K * B * ((OBS + N) * 4 + 4 * (N * 3))         # DAC-DDPG shared on [s, a] = 3328
    value = 2 * B * (OBS * 512 + 512 * 512 + 512 * 1)        # IQL's V(s), iql.hidden x iql.layers
    # autoregressive actor: torso [5 -> N*16 head units], masked one-hot context [N*3 -> N*16], N heads [16 -> 3]
    autoregressive = 2 * B * (OBS * (N * 16) + (N * 3) * (N * 16) + N * 16 * 3)
    # torso [5 -> N*3 head units], masked actions [N -> N*3], block-diagonal heads [N*3 -> N*3] per member = 4992
    torso_heads = 2 * K * B * (OBS * (N * 3) + N * (N * 3) + (N * 3) * (N * 3))
    expected = {
        "decqn": 3 * shared + shared,                                           # train + target
        "revalued": 3 * shared + shared + shared,                               # + regulariser's target pass
        "dac_ac[per_dimension]": 3 * per_dim + per_dim + actor + (actor + per_dim + 3 * actor) / 2,
        "dac_ac[torso_heads]": 3 * torso_heads + torso_heads + actor + (actor + torso_heads + 3 * actor) / 2,
        "dac_ddpg": 3 * full + full + actor + (3 * actor + 2 * full) / 2,
        "dac_ac[per_dimension,actor.kind=autoregressive]": 3 * per_dim + per_dim + autoregressive
        + (autoregressive + per_dim + 3 * autoregressive) / 2,
        "dac_ddpg[actor.kind=autoregressive]": 3 * full + full + autoregressive + (3 * autoregressive + 2 * full) / 2,
        # every C_i holds i: the labels score each (i, b) with a_i = b, N x bins critic rows in one pass
        "dac_ac[strategy=full]": 3 * full + full + actor + (actor + N * 3 * full + 3 * actor) / 2,
        "decqn_cql": 3 * shared + shared,                                       # the penalty reads the critic's Q
        # V(s) keeps its own 2x512 ([5 -> 512 -> 512 -> 1]): V(s_n) for the targets, the target critics at
        # (s, a_D) for Qhat, V(s) forward and backward, pi_BC forward and backward every update.
        "decqn_iql": 3 * shared + value + shared + 3 * value + 3 * actor,
    }
    assert expected["decqn"] == 11264 and expected["dac_ac[per_dimension]"] == 27264
    for algo, flop in expected.items():
        agent, _ = tiny_agent(algo)
        assert update_flop(agent, B)["total"] == pytest.approx(flop), algo


@pytest.mark.parametrize("algo", ["revalued", "dac_ac[per_dimension]", "dac_ac[torso_heads]", "dac_ddpg"])
def test_baseline_agrees_and_the_check_catches_perturbed_weights(algo):
    agent, cfg = tiny_agent(algo)
    batches = make_batches(2, B, OBS, N, 3, 0.97, CPU, seed=1)
    assert check_agreement(agent, BaselineAgent.from_agent(agent), batches)["max_rel_diff"] <= 1e-4

    agent, cfg = tiny_agent(algo)
    baseline = BaselineAgent.from_agent(agent)
    with torch.no_grad():  # random noise: a constant shift of a layer would vanish in the LayerNorm after it
        first = next(baseline.critic.parameters())
        first.add_(0.5 * torch.randn(first.shape, generator=torch.Generator().manual_seed(0)))
    with pytest.raises(BaselineMismatch):
        check_agreement(agent, baseline, batches)


def test_loop_overhead_splits_a_real_run():
    settings = BenchSettings(**{**TINY, "shapes": [], "overhead_steps": 20, "overhead_warmup": B,
                                "overrides": ["env.action_repeat=8"]})
    out = loop_overhead(settings, "cartpole_swingup", "decqn", CPU)
    # Warm-up: max(B, B + 8) = 24 random steps and 10 more; updates run from step 24 (the buffer holds
    # 22 >= B transitions there), so 11 warm-up updates, then one per measured step.
    assert out["steps"] == 20 and out["total_updates"] == 11 + 20
    for key in ("update", "env", "act", "sample"):
        assert out[f"{key}_s"] > 0, key  # every wrapped call was timed
    assert out["other_s"] >= 0  # the timed calls do not overlap: together they fit in the wall time
    assert out["inside_frac"] == out["update_frac"] + out["env_frac"] and 0 < out["inside_frac"] < 1


class FakeClock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def test_call_timer_sums_each_wrapped_call_and_leaves_evaluations_out(monkeypatch):
    from framework.bench import overhead

    clock = FakeClock()
    monkeypatch.setattr(overhead.time, "perf_counter", clock)

    class Loop:
        final = False

        def step(self):
            clock.now += 2.0

        def act(self):
            clock.now += 0.5

        def evaluate(self):
            self.step()  # env steps inside an evaluation are not the loop's
            clock.now += 5.0

    loop, timer = Loop(), overhead._CallTimer()
    timer.wrap(loop, "step", "env_s")
    timer.wrap(loop, "act", "act_s")
    timer.wrap_excluded(loop, "evaluate", lambda: loop.final)
    for _ in range(3):
        loop.act()
        loop.step()
    loop.evaluate()  # between: 7 s left out of the wall time
    loop.act()
    loop.final = True
    loop.evaluate()  # the final evaluation ends the measured wall time
    assert timer.seconds == {"env_s": 6.0, "act_s": 2.0}
    assert timer.first == 0.0 and timer.between_s == 7.0 and timer.last_eval_start == 15.0


def test_paired_ratio_is_the_median_of_neighbouring_repeats():
    from framework.bench.timing import paired_ratio

    a, b = Timed(None, [], CPU, 1), Timed(None, [], CPU, 1)
    a.rates, b.rates = [2.0, 4.0, 9.0], [1.0, 1.0, 3.0]  # neighbours: 2, 4, 3 (medians alone: 4 / 1)
    assert paired_ratio(a, b) == {"median": 3.0, "min": 2.0, "max": 4.0}


def test_a_bf16_compile_variant_row_also_times_fp32_and_checks_drift():
    settings = quick_settings(**{**TINY, "algos": ["decqn"], "dtype": "bf16", "compile": True, "drift_updates": 6})
    (row,) = run_benchmark(settings)["rows"]
    assert row["status"] == "ok", row["status"]
    assert "precision=bf16" in row["overrides"] and "compile=true" in row["overrides"]
    assert row["compile_s"] > 0  # the first cycle compiled
    fp32 = row["fp32"]  # our fp32 eager agent, timed in the same repeats (paired_ratio is tested above)
    assert fp32["updates_per_s"]["median"] > 0 and len(fp32["updates_per_s"]["repeats"]) == 2
    assert fp32["variant_over_fp32"] > 0
    assert row["baseline"]["agreement"]["max_rel_diff"] <= 1e-4  # checked in fp32 against the fp32 agent
    drift = row["drift"]
    assert drift["updates"] == 6 and 0 < drift["max_rel"] < 0.05  # bf16 rounding: not zero, but small


def test_pair_times_the_reference_beside_every_other_row():
    doc = run_benchmark(quick_settings(**TINY, algos=["decqn", "dac_ac[torso_heads]"],
                                       pair="decqn", baseline=False))
    rows = {r["algo"]: r for r in doc["rows"]}
    assert rows["decqn"]["pair"] is None  # the reference itself
    pair = rows["dac_ac[torso_heads]"]["pair"]
    assert pair["algo"] == "decqn" and len(pair["updates_per_s"]["repeats"]) == 2
    assert 0 < pair["time_ratio_min"] <= pair["time_ratio"] <= pair["time_ratio_max"]
    assert "x pair" in format_table(doc)


def test_profile_splits_the_update_into_the_templates_phases():
    doc = run_benchmark(quick_settings(**TINY, algos=["decqn", "dac_ac[torso_heads]"], profile=True))
    decqn, dac = doc["rows"]
    assert list(decqn["profile"]["phases_ms"]) == ["targets", "critic_loss", "critic_step", "polyak", "other"]
    # DAC-AC's cycle (actor_freq=2 updates) holds one actor update: half an actor phase per update.
    assert list(dac["profile"]["phases_ms"]) == ["targets", "critic_loss", "critic_step", "actor", "polyak", "other"]
    for row in (decqn, dac):
        assert all(row["profile"]["phases_ms"][p] > 0 for p in ("targets", "critic_loss", "critic_step"))
    assert dac["baseline"]["profile"]["phases_ms"] == {}  # the straightforward update has no phase names
    assert "phases (ms of a" in format_table(doc)


def test_profile_phases_are_per_update_and_other_is_the_rest():
    import time

    from torch.profiler import record_function

    from framework.bench.profiling import profile_cycle

    def update(batch):  # 10 ms of targets, 20 ms of critic step, 5 ms outside any phase
        with record_function("targets"):
            time.sleep(0.010)
        with record_function("critic_step"):
            time.sleep(0.020)
        time.sleep(0.005)

    phases = profile_cycle(Timed(update, [None], CPU, cycle=2), cycles=2)["phases_ms"]
    assert list(phases) == ["targets", "critic_step", "other"]
    # Sleeps last at least as long as asked, and on a busy machine a little longer.
    assert 10 <= phases["targets"] < 15 and 20 <= phases["critic_step"] < 25 and 4.5 <= phases["other"] < 15


BAD_OPTIONS = [
    (["--shapes", "X=0x0"], "bad shape 'X=0x0'"),
    (["--shapes", "tiny=5y2"], "bad shape 'tiny=5y2'"),
    (["--shapes", "=5x2"], "bad shape '=5x2'"),
    (["--shapes", "nope"], "unknown shape 'nope'"),
    (["--repeats", "0"], "--repeats: invalid integer >= 1 value: '0'"),
    (["--bins", "1"], "--bins: invalid integer >= 2 value: '1'"),
    (["--min-time", "-1"], "--min-time: invalid number >= 0 value: '-1'"),
    (["--set", "critc.lr=1"], "did you mean 'critic.lr'"),
    (["--algos", "dac_ac[critic.lr=-1]"], "critic.lr must be a number"),
]


@pytest.mark.parametrize("args, message", BAD_OPTIONS)
def test_bad_bench_options_stop_with_one_line_before_timing(args, message, tmp_path, capsys):
    from framework.bench.cli import main

    out = tmp_path / "bench.json"
    try:
        code = main([*args, "--out", str(out)])
    except SystemExit as e:  # the option parser's refusals
        code = e.code
    err = capsys.readouterr().err
    assert code == 2 and not out.exists(), err
    assert err.count("\n") == 1 and err.startswith("error: ") and message in err


@pytest.mark.slow
@pytest.mark.parametrize("args, message", [BAD_OPTIONS[0], BAD_OPTIONS[4]])  # a check of ours, the parser's
def test_a_bad_option_exits_the_process_with_code_2_and_one_line(args, message, tmp_path):
    import subprocess
    import sys

    from tests.helpers import ROOT

    out = tmp_path / "bench.json"
    result = subprocess.run([sys.executable, "-m", "framework.bench", *args, "--out", str(out)], cwd=ROOT,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2 and not out.exists(), result.stderr
    assert result.stderr.count("\n") == 1 and result.stderr.startswith("error: ") and message in result.stderr


@pytest.mark.parametrize("spec, message", [("decqn,dac_ac", "unknown algo preset 'decqn,dac_ac'"),
                                           ("dac_ac[torso_heads", "bad algo spec")])
def test_a_bad_algo_spec_is_refused_by_name(spec, message):
    with pytest.raises(ValueError, match=message):
        parse_algo(spec)


def test_a_row_whose_first_update_passes_the_bound_is_stopped_reported_and_skipped(monkeypatch, tmp_path):
    import time

    from framework.bench import main
    from framework.agents.template import Agent

    update = Agent.update

    def slow_for_torso_heads(self, batch):  # a slow path for one config only
        if self.critic.backbone == "torso_heads":
            time.sleep(5.0)
        return update(self, batch)

    monkeypatch.setattr(Agent, "update", slow_for_torso_heads)
    out = tmp_path / "bench.json"
    argv = ["--algos", "decqn", "dac_ac[torso_heads]", "--shapes", f"tiny={OBS}x{N}", "--ensemble", str(K),
            "--batch", str(B), "--hidden", str(HIDDEN), "--layers", "1", "--threads", "1", "--allocator", "default",
            "--gemm-n", "64", "--repeats", "2", "--min-time", "0", "--no-overhead", "--no-baseline", "--quiet",
            "--max-update-s", "0.5", "--out", str(out)]
    t0 = time.perf_counter()
    assert main(argv) == 0  # a skipped row is a measurement, not a failure
    assert time.perf_counter() - t0 < 30  # the 5 s update was stopped, not waited for
    decqn, slow = json.loads(out.read_text())["rows"]
    assert decqn["status"] == "ok" and decqn["updates_per_s"]["median"] > 0
    assert slow["status"].startswith("too slow: its first update was stopped after ")
    assert slow["status"].endswith("(--max-update-s 0.5); skipped") and "updates_per_s" not in slow
    assert 0.5 <= slow["first_update_s"] < 5.0
    assert f"{slow['algo']}" in format_table(json.loads(out.read_text()))


def test_off_the_main_thread_an_update_over_the_bound_is_measured_to_its_end():
    import threading
    import time

    from framework.bench.rows import first_update

    timed = Timed(lambda batch: time.sleep(0.3), [None], CPU, cycle=1)
    result = []
    thread = threading.Thread(target=lambda: result.append(first_update(timed, 0.1)))
    thread.start()
    thread.join()
    (seconds, stopped), = result
    assert not stopped and seconds >= 0.3  # no signal there: the caller compares with the bound


def test_the_peak_gemm_grows_only_while_the_next_size_fits_its_time_budget():
    rate, n = peak_matmul_gflops(1024, torch.float32, CPU, repeats=2, budget_s=0.0)
    assert n == 256 and rate > 0  # nothing fits: the starting size
    assert peak_matmul_gflops(512, torch.float32, CPU, repeats=2, budget_s=60.0)[1] == 512  # up to the largest
    assert peak_matmul_gflops(64, torch.float32, CPU, repeats=2)[1] == 64  # a largest size below the start


def test_bf16_rows_measure_bf16_whether_native_or_not():
    settings = BenchSettings(**{**{k: v for k, v in TINY.items() if k != "shapes"}, "dtype": "bf16"})
    overrides = row_overrides(settings, parse_algo("decqn"), CPU)
    assert "precision=bf16" in overrides and "precision_force=true" in overrides
    assert "precision_force=true" not in row_overrides(settings, parse_algo("decqn"), CPU, fp32_eager=True)
