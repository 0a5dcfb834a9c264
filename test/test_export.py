from __future__ import annotations

import dataclasses
import zipfile

import numpy as np
import pytest
import torch
from _synthetic import small_config, synthetic_pairs

from radar_diffusion_ros.config import BEVConfig
from radar_diffusion_ros.core.networks import build_network
from radar_diffusion_ros.errors import InputError, ModelError
from radar_diffusion_ros.lab.training.checkpoint import export_checkpoint, load_checkpoint_network
from radar_diffusion_ros.lab.training.train import fit
from radar_diffusion_ros.runtime.enhancer import Enhancer
from radar_diffusion_ros.runtime.export import export_model, load_model


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    cfg = small_config(str(out), iterations=10, ckpt_every=10)
    result = fit(cfg, synthetic_pairs(4), progress=False)
    path, meta = export_checkpoint(result.last_checkpoint, out / "model.ts")
    return cfg, result.last_checkpoint, path, meta


def test_scripted_output_equals_eager(trained):
    cfg, ckpt, path, meta = trained
    assert meta["step"] == 10 and meta["weights"] == "ema"
    eager, _, _ = load_checkpoint_network(ckpt)
    loaded = load_model(path)
    assert loaded.config == cfg
    g = torch.Generator().manual_seed(0)
    x, mu = torch.rand(2, 1, 64, 64, generator=g), torch.rand(2, 1, 64, 64, generator=g)
    t = torch.tensor([3, 77])
    with torch.no_grad():
        torch.testing.assert_close(loaded.module(x, mu, t), eager(x, mu, t), atol=1e-5, rtol=1e-4)


def test_bad_model_files_are_rejected_with_a_reason(tmp_path, trained):
    _, ckpt, path, _ = trained
    with pytest.raises(ModelError, match="not found"):
        load_model(tmp_path / "nope.ts")
    junk = tmp_path / "junk.ts"
    junk.write_bytes(b"\x00not a model" * 100)
    with pytest.raises(ModelError, match="not a readable TorchScript model"):
        load_model(junk)
    truncated = tmp_path / "truncated.ts"
    truncated.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.raises(ModelError, match="not a readable TorchScript model"):
        load_model(truncated)
    with pytest.raises(ModelError, match="not a readable TorchScript model"):
        load_model(ckpt)  # a training checkpoint is the wrong kind of file
    plain = tmp_path / "plain.ts"
    torch.jit.save(torch.jit.script(torch.nn.Linear(2, 2)), str(plain))
    with pytest.raises(ModelError, match="without an embedded radar_diffusion config"):
        load_model(plain)
    with pytest.raises(ModelError, match="expected 'radarhd'"):
        load_model(path, expect_kind="radarhd")
    with pytest.raises(ModelError, match="does not match"):
        load_model(path, expect_bev=BEVConfig())


def test_tampered_config_is_rejected(tmp_path, trained):
    _, _, path, _ = trained
    bad = tmp_path / "tampered.ts"
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(bad, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename.endswith("radar_diffusion/config.json"):
                data = data.replace(b'"w": 2.0', b'"w8": 2.0')
            dst.writestr(item, data)
    with pytest.raises(ModelError, match="unknown key"):
        load_model(bad)


def test_export_is_atomic(tmp_path, monkeypatch):
    """A save that dies half-way (after writing part of the file) leaves no file and an
    existing model untouched: a non-atomic export would leave the partial bytes."""
    cfg = small_config(str(tmp_path))
    target = tmp_path / "m.ts"

    def fail(module, f, *args, **kwargs):
        with open(f, "wb") as out:
            out.write(b"PK\x03\x04 the first bytes of a zip archive")
        raise OSError("disk full")

    monkeypatch.setattr(torch.jit, "save", fail)
    with pytest.raises(OSError):
        export_model(build_network(cfg.model), cfg, target)
    assert list(tmp_path.iterdir()) == []
    target.write_bytes(b"an older model")
    with pytest.raises(OSError):
        export_model(build_network(cfg.model), cfg, target)
    assert target.read_bytes() == b"an older model"
    assert list(tmp_path.iterdir()) == [target]


def test_enhancer_is_deterministic_and_validates_steps(trained):
    cfg, _, path, _ = trained
    enh = Enhancer.from_file(path, seed=5)
    rng = np.random.default_rng(0)
    clouds = [rng.uniform([0.5, -3, -0.5], [7, 3, 1.5], (80, 3)).astype(np.float32)] * 3
    poses = [np.eye(4)] * 3
    a = enh.enhance(clouds, poses)
    b = enh.enhance(clouds, poses)
    assert np.array_equal(a.points, b.points) and np.array_equal(a.bev, b.bev)
    assert a.radar_bev.shape == (64, 64) and a.points.dtype == np.float32
    assert set(a.timings) == {"aggregate", "rasterise", "sample", "decode"}
    enh.seed = 6
    c = enh.enhance(clouds, poses)
    assert not np.array_equal(a.bev, c.bev)
    for bad in (0, 101, 2.5, True):
        with pytest.raises(InputError, match="sampling steps"):
            enh.steps = bad
    enh.steps = 100
    assert enh.steps == 100
    with pytest.raises(InputError, match="threshold"):
        enh.threshold = 0
    with pytest.raises(InputError, match="no radar frame"):
        enh.enhance([], [])
    # Points decode inside the BEV box and the FOV.
    pts = a.points
    assert np.all(np.abs(np.degrees(np.arctan2(pts[:, 1], pts[:, 0]))) <= cfg.bev.fov_deg + 1)


def test_enhancer_rejects_missing_cuda(trained):
    if torch.cuda.is_available():
        pytest.skip("CUDA present")
    with pytest.raises(ModelError, match="CUDA is not available"):
        Enhancer.from_file(trained[2], device="cuda")


def test_checkpoint_loader_rejects_other_files(tmp_path):
    p = tmp_path / "x.pt"
    torch.save({"something": 1}, p)
    with pytest.raises(ModelError, match="not a radar_diffusion training checkpoint"):
        load_checkpoint_network(p)


def test_replace_keeps_validation():
    cfg = small_config("/tmp/x")
    with pytest.raises(Exception, match=r"inference\.steps"):
        cfg.replace(inference=dataclasses.replace(cfg.inference, steps=1000))


def test_export_embeds_chosen_inference_defaults(tmp_path, trained):
    _, ckpt, _, _ = trained
    path, _ = export_checkpoint(ckpt, tmp_path / "m.ts", inference={"steps": 3, "threshold": 30.0})
    enh = Enhancer.from_file(path)
    assert (enh.steps, enh.threshold) == (3, 30.0)
    with pytest.raises(Exception, match=r"exceeds sde\.T"):
        export_checkpoint(ckpt, tmp_path / "bad.ts", inference={"steps": 1000})
    assert not (tmp_path / "bad.ts").exists()
