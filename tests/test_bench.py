"""The benchmark harness on one tiny shape (no timing assertions): its json, its FLOP count, and
the baseline's agreement check."""
import json
import statistics

import pytest
import torch

from framework.bench import (BaselineAgent, BaselineMismatch, BenchSettings, build_agent, check_agreement, compose_cfg,
                             loop_overhead, make_batches, parse_algo, quick_settings, row_overrides, run_benchmark,
                             format_table, update_flop, write_json)

CPU = torch.device("cpu")
OBS, N, K, B, HIDDEN = 5, 2, 2, 16, 4
TINY = dict(shapes=[f"tiny={OBS}x{N}"], ensemble=K, batch=B, hidden=HIDDEN, layers=1, threads=1,
            allocator="default", gemm_n=64, repeats=2, min_time=0.0, verbose=False,
            overrides=["critic.head_hidden=3"])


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
    assert {"device", "device_name", "torch", "threads"} <= set(doc["machine"])
    assert doc["peak"]["fp32_gflops"] > 0 and doc["peak"]["gemm_n"] == 64
    assert doc["allocator"]["mode"] == "default" and doc["overhead"] == []
    assert [r["algo"] for r in doc["rows"]] == ["decqn", "revalued", "dac_ac[per_dimension]",
                                                "dac_ac[torso_heads]", "dac_ddpg"]
    for r in doc["rows"]:
        assert r["status"] == "ok", r["status"]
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
    # torso [5 -> N*3 head units], masked actions [N -> N*3], block-diagonal heads [N*3 -> N*3] per member = 4992
    torso_heads = 2 * K * B * (OBS * (N * 3) + N * (N * 3) + (N * 3) * (N * 3))
    expected = {
        "decqn": 3 * shared + shared,                                           # train + target
        "revalued": 3 * shared + shared + shared,                               # + regulariser's target pass
        "dac_ac[per_dimension]": 3 * per_dim + per_dim + actor + (actor + per_dim + 3 * actor) / 2,
        "dac_ac[torso_heads]": 3 * torso_heads + torso_heads + actor + (actor + torso_heads + 3 * actor) / 2,
        "dac_ddpg": 3 * full + full + actor + (3 * actor + 2 * full) / 2,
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
    assert out["steps"] == 20 and out["total_updates"] > 20
    parts = sum(out[f"{k}_frac"] for k in ("update", "env", "act", "sample", "other"))
    assert parts == pytest.approx(1.0) and 0 < out["inside_frac"] <= 1 and out["other_s"] >= 0


def test_a_bf16_compile_variant_row_also_times_fp32_and_checks_drift():
    settings = quick_settings(**{**TINY, "algos": ["decqn"], "dtype": "bf16", "compile": True, "drift_updates": 6})
    (row,) = run_benchmark(settings)["rows"]
    assert row["status"] == "ok", row["status"]
    assert "precision=bf16" in row["overrides"] and "compile=true" in row["overrides"]
    assert row["compile_s"] > 0  # the first cycle compiled
    fp32 = row["fp32"]  # our fp32 eager agent, timed in the same repeats
    assert fp32["updates_per_s"]["median"] > 0
    neighbours = [a / b for a, b in zip(row["updates_per_s"]["repeats"], fp32["updates_per_s"]["repeats"])]
    assert fp32["variant_over_fp32"] == pytest.approx(statistics.median(neighbours))  # paired repeats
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
        pr = row["profile"]
        assert all(v >= 0 for v in pr["phases_ms"].values())
        assert sum(pr["phases_ms"].values()) == pytest.approx(pr["wall_ms_per_update"], rel=1e-6)
        assert pr["phases_ms"]["critic_step"] > 0 and pr["phases_ms"]["targets"] > 0
    assert dac["baseline"]["profile"]["phases_ms"] == {}  # the straightforward update has no phase names
    assert "phases (ms of a" in format_table(doc)


@pytest.mark.parametrize("spec, message", [("decqn,dac_ac", "unknown algo preset 'decqn,dac_ac'"),
                                           ("dac_ac[torso_heads", "bad algo spec")])
def test_a_bad_algo_spec_is_refused_by_name(spec, message):
    with pytest.raises(ValueError, match=message):
        parse_algo(spec)
