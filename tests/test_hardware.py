"""The machine report: the CPU's model and ISA features or the CUDA device, whether bf16 matmuls
are native, and the run directory's machine.json (one entry per start of the run)."""
import json

import pytest
import torch

from framework import hardware
from framework.bench.machine import machine_info
from framework.hardware import bf16_support, describe, machine_report

CPU = torch.device("cpu")
EPYC_AVX2 = frozenset({"fpu", "sse2", "avx", "avx2", "fma"})
SAPPHIRE_RAPIDS = EPYC_AVX2 | {"avx512f", "avx512_bf16", "amx_tile", "amx_bf16", "amx_int8"}


def test_cpuinfo_gives_the_first_cpus_model_vendor_and_flags(tmp_path):
    path = tmp_path / "cpuinfo"
    path.write_text("processor\t: 0\nvendor_id\t: AuthenticAMD\nmodel name\t: AMD EPYC 7B13\n"
                    "flags\t\t: fpu avx2 fma\n\nprocessor\t: 1\nmodel name\t: another\nflags\t\t: fpu\n")
    info = hardware._cpuinfo(str(path))
    assert (info["model name"], info["vendor_id"], info["flags"]) == ("AMD EPYC 7B13", "AuthenticAMD", "fpu avx2 fma")
    assert hardware._cpuinfo(str(tmp_path / "absent")) == {}  # not Linux: nothing, no error


@pytest.mark.parametrize("flags, native, why", [
    (SAPPHIRE_RAPIDS, True, "AMX (amx_bf16)"),
    (EPYC_AVX2 | {"avx512f", "avx512_bf16"}, True, "AVX512_BF16"),  # e.g. Zen 4, Cooper Lake
    (EPYC_AVX2 | {"avx512f"}, False, "no AMX or AVX512_BF16"),     # AVX-512 without its bf16 extension
    (EPYC_AVX2, False, "22-350x slower than fp32"),
    (None, False, "unknown"),                                        # no /proc/cpuinfo
])
def test_bf16_is_native_on_cpus_with_amx_or_avx512_bf16_only(monkeypatch, flags, native, why):
    monkeypatch.setattr(hardware, "_cpu_flags", lambda: flags)
    got, reason = bf16_support(CPU)
    assert got is native and why in reason


@pytest.mark.parametrize("capability, native", [((9, 0), True), ((8, 0), True), ((7, 5), False), ((7, 0), False)])
def test_bf16_is_native_on_cuda_from_capability_8_0(monkeypatch, capability, native):
    monkeypatch.setattr(torch.cuda, "get_device_capability", lambda device=None: capability)
    monkeypatch.setattr(torch.cuda, "get_device_name", lambda device=None: "Some GPU")
    report = machine_report(torch.device("cuda"))
    assert report["bf16_native"] is native and report["capability"] == "%d.%d" % capability
    assert report["device_name"] == "Some GPU" and "(capability %d.%d)" % capability in describe(report)


def test_the_report_lists_this_cpus_features_and_the_bench_uses_it():
    report = machine_report(CPU)
    flags = hardware._cpu_flags()
    if flags is not None:
        assert report["isa"] == [name for flag, name in hardware.ISA_FEATURES.items() if flag in flags]
        assert report["bf16_native"] is bool({"amx_bf16", "avx512_bf16"} & flags)
    assert report["torch"] == torch.__version__ and report["threads"] == torch.get_num_threads()
    line = describe(report)
    assert report["cpu_model"] in line and ("bf16 matmuls native" in line) is report["bf16_native"]
    bench = machine_info(CPU)
    assert {k: v for k, v in bench.items() if k != "device_name"} == {k: v for k, v in report.items()
                                                                     if k != "device_name"}
    assert bench["device_name"] == f"{report['cpu_model']} ({report['threads']} threads)"


def test_without_cpuinfo_the_report_falls_back_to_torchs_dispatch_level(monkeypatch):
    monkeypatch.setattr(hardware, "_cpuinfo", lambda: {})
    report = machine_report(CPU)
    assert report["isa"] == [f"torch dispatch {torch.backends.cpu.get_cpu_capability()}"]
    assert report["bf16_native"] is False and report["cpu_model"]


def test_machine_json_gets_an_entry_per_start_and_keeps_it_on_resume(tmp_path, monkeypatch):
    import framework.nets.precision as precision
    from framework.train import Trainer
    from tests.helpers import TINY_RUN, make_cfg

    def train(run_dir, *overrides, resume=False):
        return Trainer(make_cfg(*TINY_RUN, *overrides), run_dir).train(resume=resume)

    run_dir = tmp_path / "run"
    monkeypatch.setattr(precision, "bf16_support", lambda device: (True, "AMX (amx_bf16)"))
    train(run_dir, "algo=decqn", "total_steps=250", "precision=auto")
    (first,) = json.loads((run_dir / "machine.json").read_text())["starts"]
    assert (first["step"], first["precision"], first["precision_config"]) == (0, "bf16", "auto")
    assert (first["compile"], first["compile_config"]) == (False, "auto")  # 150 updates: too few to compile
    assert {"cpu_model", "isa", "bf16_native", "torch", "threads", "started"} <= set(first)
    assert first["threads"] == 1  # the run's threads=1, set before the report
    # Resumed on a machine without native bf16: auto now means fp32; config.yaml still says auto.
    monkeypatch.setattr(precision, "bf16_support", lambda device: (False, "no AMX or AVX512_BF16"))
    train(run_dir, "algo=decqn", "total_steps=375", "precision=auto", resume=True)
    starts = json.loads((run_dir / "machine.json").read_text())["starts"]
    assert starts[0] == first and (starts[1]["step"], starts[1]["precision"]) == (250, "fp32")
    assert "precision: auto" in (run_dir / "config.yaml").read_text()
    assert len((run_dir / "metrics.csv").read_text().splitlines()) == 1 + 3  # 125, 250, 375
    # A fresh run with overwrite=true starts the list again.
    train(run_dir, "algo=decqn", "total_steps=125", "overwrite=true")
    (fresh,) = json.loads((run_dir / "machine.json").read_text())["starts"]
    assert (fresh["step"], fresh["precision"], fresh["precision_config"]) == (0, "fp32", "fp32")
