"""Offline rows of the benchmark: each timed beside its online preset with the same networks (no timing
assertions)."""
from omegaconf import OmegaConf

from framework.bench import compose_cfg, format_table, parse_algo, quick_settings, row_overrides, run_benchmark
from framework.bench.offline import NETWORK_KEYS, pair_spec
from tests.helpers import CPU
from tests.helpers import TINY_BENCH as TINY

OWN_NETWORKS = {**TINY, "hidden": None, "layers": None}  # the presets' own sizes (decqn_cql: 2x512, no LN)


def test_an_offline_row_pairs_with_its_online_preset_on_the_offline_networks():
    settings = quick_settings(**OWN_NETWORKS, algos=["decqn_cql"])
    cfg = compose_cfg(row_overrides(settings, parse_algo("decqn_cql"), CPU))
    pair = pair_spec(parse_algo("decqn_cql"), cfg)
    assert pair.preset == "decqn" and pair_spec(parse_algo("decqn"), cfg) is None
    paired = compose_cfg(row_overrides(settings, pair, CPU))
    assert paired.algo == "decqn" and not paired.extra_losses
    for key in NETWORK_KEYS:
        assert OmegaConf.select(paired, key) == OmegaConf.select(cfg, key), key
    assert (paired.critic.hidden, paired.critic.layers, paired.critic.layer_norm) == (512, 2, False)
    assert compose_cfg(row_overrides(quick_settings(**TINY), parse_algo("decqn"), CPU)).critic.hidden == 4


def test_offline_rows_run_with_the_ratio_to_their_online_preset():
    doc = run_benchmark(quick_settings(**TINY, algos=["bc", "decqn_iql", "dac_ac_bc"], baseline=False))
    rows = {r["algo"]: r for r in doc["rows"]}
    assert {a: r["pair"]["algo"] for a, r in rows.items()} == {"bc": "dac_ac", "decqn_iql": "decqn",
                                                               "dac_ac_bc": "dac_ac"}
    for r in rows.values():
        assert r["status"] == "ok" and 0 < r["pair"]["time_ratio_min"] <= r["pair"]["time_ratio_max"]
    assert rows["bc"]["backbone"] == "-" and rows["bc"]["flop_breakdown"] == {"actor_update": rows["bc"]["gflop_per_update"]}
    assert "x pair" in format_table(doc) and "decqn beside it" in format_table(doc)
