from __future__ import annotations

import json
import os

import numpy as np
import pytest
import torch
from _synthetic import TINY_NET

from radar_diffusion_ros.cli import main
from radar_diffusion_ros.commands import benchmark as command
from radar_diffusion_ros.config import Config, ModelConfig
from radar_diffusion_ros.core.networks import build_network
from radar_diffusion_ros.errors import ModelError
from radar_diffusion_ros.lab.benchmark import eager_network_from_script, stats
from radar_diffusion_ros.runtime.export import export_model, load_model


@pytest.mark.parametrize("kind", ["diffusion", "radarhd"])
def test_eager_rebuild_reproduces_a_frozen_file(tmp_path, kind):
    cfg = Config.from_dict({"model": {**TINY_NET, "kind": kind, "attention": True}})
    net = build_network(cfg.model).eval()
    torch.manual_seed(0)
    for p in net.parameters():  # the head starts at zero: random weights everywhere
        torch.nn.init.normal_(p, std=0.2)
    loaded = load_model(export_model(net, cfg, tmp_path / "m.ts"))
    assert not loaded.module.state_dict()  # frozen: weights are graph constants only
    eager = eager_network_from_script(loaded.module, cfg.model)
    g = torch.Generator().manual_seed(1)
    x, mu = torch.rand(2, 1, 40, 24, generator=g), torch.rand(2, 1, 40, 24, generator=g)
    args = (mu,) if kind == "radarhd" else (x, mu, torch.tensor([5, 90]))
    with torch.no_grad():
        ref = net(*args)
        torch.testing.assert_close(eager(*args), ref, atol=1e-6, rtol=1e-5)
    assert ref.abs().mean() > 1e-3  # not trivially zero
    wrong = ModelConfig(**{**TINY_NET, "nf": 4, "attention": True})
    with pytest.raises(ModelError, match="cannot rebuild"):
        eager_network_from_script(loaded.module, wrong)


def test_agreement_counts_flipped_pixels_and_height_errors():
    ref = np.zeros((4, 4), np.float32)
    ref[0, :] = 100 / 255  # 4 occupied pixels
    out = ref.copy()
    out[0, 0] = 0.0  # one pixel lost
    out[0, 1] = 104 / 255  # one height off by 4 grey levels
    a = stats.agreement(ref, out, threshold=3.0)
    assert a["occupancy_mismatch"] == pytest.approx(1 / 4)
    assert a["max_abs_diff"] == pytest.approx(100, abs=1e-3)
    assert a["mean_abs_diff"] == pytest.approx(104 / 4, abs=1e-3)
    assert stats.agreement(ref, ref, 3.0)["occupancy_mismatch"] == 0.0
    tol = stats.Tolerance(occupancy_mismatch=0.3, mean_abs_diff=30)
    assert tol.accepts(a) and not stats.Tolerance().accepts(a)


def _row(variant, ms, correct, default=False):
    return {
        "threads": 1,
        "steps": 1,
        "variant": variant,
        "correct": correct,
        "enhancer_default": default,
        "stages": {"end_to_end": {"median_ms": ms}},
    }


def test_fastest_is_never_an_incorrect_variant():
    rows = [
        _row("fp32-eager", 400.0, True),
        _row("torchscript-bf16", 250.0, True, default=True),
        _row("torchscript-bf16-cl", 100.0, False),
        _row("torchscript", 380.0, True),
    ]
    (best,) = stats.fastest_correct(rows)
    assert best["fastest_correct"] == "torchscript-bf16"
    assert best["speedup_vs_fp32_eager"] == pytest.approx(1.6)
    assert best["incorrect"] == ["torchscript-bf16-cl"]
    assert best["enhancer_default_is_fastest"]
    assert stats.summarise([1.0, 2.0, 3.0, 4.0, 100.0])["median_ms"] == 3.0


def test_command_names_match_the_library():
    assert tuple(stats.VARIANTS) == command.VARIANT_NAMES
    assert command.DEFAULT_VARIANTS == stats.DEFAULT_VARIANTS
    tol = stats.Tolerance()
    assert (
        tol.occupancy_mismatch,
        tol.mean_abs_diff,
    ) == (command.DEFAULT_MAX_MISMATCH, command.DEFAULT_MAX_MEAN_DIFF)


def test_bad_arguments_are_one_line_errors(tmp_path, capsys):
    assert main(["benchmark", "--steps", "0", "--out", str(tmp_path)]) == 2
    assert main(["benchmark", "--model", str(tmp_path / "nope.ts"), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "steps must be positive" in err[0] and "not found" in err[1]


def test_tiny_run_writes_json_with_every_stage_and_a_png(tmp_path, capsys):
    out = tmp_path / "bench"
    argv = ["benchmark", "--steps", "1", "--threads", "1", "--repeats", "2", "--frames", "1"]
    assert main([*argv, "--warmup", "1", "--out", str(out), "--no-progress"]) == 0
    result = json.loads((out / "benchmark.json").read_text())
    assert sorted(p.name for p in out.iterdir()) == ["benchmark.json", "benchmark.png"]
    assert (out / "benchmark.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    m = result["machine"]
    assert m["cpu_model"] and m["torch"] == torch.__version__ and m["device"] == "cpu"
    assert [r["variant"] for r in result["results"]] == list(stats.DEFAULT_VARIANTS)
    for r in result["results"]:
        assert set(r["stages"]) == set(stats.STAGES)
        for stage in stats.STAGES:
            assert r["stages"][stage]["n"] == 2, stage
            assert len(r["samples_ms"][stage]) == 2
        assert r["memory"]["rss_peak_mib"] > 0
    ref = result["results"][0]
    assert ref["variant"] == "fp32-eager" and ref["agreement"]["max_abs_diff"] == 0.0
    # the plain TorchScript file computes exactly what its eager rebuild does
    assert result["results"][1]["agreement"]["max_abs_diff"] < 1e-3
    from radar_diffusion_ros.runtime.backends import preferred_backend
    from radar_diffusion_ros.runtime.enhancer import default_model_path
    from radar_diffusion_ros.runtime.export import load_model

    want = preferred_backend(load_model(default_model_path()).config)
    assert result["model"]["enhancer_default_variant"] == want  # what from_file runs
    assert m["cpu_model"] in result["model"]["enhancer_default_why"]  # and why, naming the CPU
    assert m["cpu_isa"] and isinstance(m["native_bf16"], bool)
    assert 1.0 < result["model"]["network_gflop"] < 100.0  # the shipped default: ~10 GFLOP
    assert [r["backend"] for r in result["results"] if r["enhancer_default"]] == [want]
    (fast,) = result["fastest"]
    assert fast["fastest_correct"] not in fast["incorrect"]
    printed = capsys.readouterr().out
    assert "| threads | steps | backend |" in printed and "fastest correct" in printed
    assert "GFLOP per forward" in printed and m["cpu_isa"] in printed


def test_node_benchmark_times_the_node_process_and_its_stages(tmp_path, capsys):
    """benchmark --node: the node as its own process on this test's DDS domain (loopback);
    every published frame is accounted for (out + dropped = in) and the node's per-stage
    medians come back from /diagnostics. With 2 steps and a latency budget no frame can
    meet (0.1 ms), the governor lowers them to 1, and the report says so."""
    pytest.importorskip("rclpy")
    from test_node import export_test_model

    model = export_test_model(tmp_path / "tiny.ts")
    out = tmp_path / "bench"
    argv = ["benchmark", "--node", "--model", str(model), "--rates", "10", "--duration", "3"]
    argv += ["--steps", "2", "--latency-budget", "0.0001", "--cores", "1"]
    assert main([*argv, "--backend", "torchscript", "--out", str(out), "--no-progress"]) == 0
    (r,) = json.loads((out / "node.json").read_text())["results"]
    # pinned to one CPU, the node's CPU time per answered frame is measured
    assert r["node_cpus"] == sorted(os.sched_getaffinity(0))[:1]
    assert r["node_cpu_ms_per_frame"] > 0
    assert 29 <= r["frames_in"] <= 31 and 0 < r["frames_out"] <= r["frames_in"]
    assert r["dropped_fraction"] == pytest.approx(1 - r["frames_out"] / r["frames_in"], abs=1e-3)
    assert r["latency_ms_median"] <= r["latency_ms_p99"] <= r["latency_ms_max"]
    assert {"receive", "buffer_wait", "sample", "pointcloud2", "publish"} <= set(
        r["node_stage_ms_median"]
    )
    assert r["node_backend"] == "torchscript"  # the test model runs fp32
    assert r["node_steps_lowered"] == 1 and "1" in r["node_steps_reported"]
    assert set(r["node_steps_reported"]) <= {"1", "2"}
    printed = capsys.readouterr().out
    assert "| input Hz |" in printed and "lowered 1 times" in printed
    assert main(["benchmark", "--node", "--duration", "0", "--out", str(out)]) == 2
    assert main(["benchmark", "--node", "--latency-budget", "-1", "--out", str(out)]) == 2
    assert main(["benchmark", "--node", "--cores", "-1", "--out", str(out)]) == 2
    assert (
        main(["benchmark", "--node", "--cores", "999", "--model", str(model), "--out", str(out)])
        == 2
    )
