from __future__ import annotations

from pathlib import Path

import pytest

from radar_diffusion_ros.config import Config
from radar_diffusion_ros.config_file import load_config
from radar_diffusion_ros.errors import ConfigError


def test_defaults_are_the_paper_geometry():
    cfg = Config.from_dict({})
    assert (cfg.bev.height, cfg.bev.width) == (256, 256)
    assert cfg.bev.range_z == pytest.approx(2.5)
    assert cfg.sde.lambda_ == pytest.approx(50 / 255)
    assert cfg.loss.w == 2.0


def test_json_round_trip_is_exact():
    cfg = Config.from_dict({"loss": {"w": 4}, "model": {"preset": "base", "prediction": "noise"}})
    assert Config.from_json(cfg.to_json()) == cfg


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"loss": {"w8": 4}}, "unknown key(s) loss.w8"),
        ({"bogus": {}}, "unknown key(s) bogus"),
        ({"bev": {"x_range": [30, 0]}}, "bev.x_range: lower bound 30.0 must be below"),
        ({"bev": {"resolution": 0.13}}, "does not divide"),
        ({"bev": {"gamma": 5.0}}, "bev.gamma"),
        ({"sde": {"T": "100"}}, "sde.T: expected an integer"),
        ({"sde": {"T": True}}, "sde.T: expected an integer"),
        ({"model": {"prediction": "score"}}, "model.prediction: 'score' is not one of"),
        ({"bev": {"x_range": [0, 30, 60]}}, "expected 2 values"),
        ({"loss": {"w": float("nan")}}, "finite"),
        ({"train": {"crop": 100}}, "multiple of 2**depth"),
        ({"model": {"preset": "custom"}}, "preset 'custom' needs"),
    ],
)
def test_invalid_configs_are_rejected_with_the_key(data, message):
    with pytest.raises(ConfigError) as exc:
        Config.from_dict(data)
    assert message in str(exc.value)


def test_yaml_file_and_overrides(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("loss:\n  w: 5\ntrain:\n  data: [a, b]\n")
    cfg = load_config(p, overrides={"train.batch_size": 2})
    assert cfg.loss.w == 5.0
    assert cfg.train.data == ("a", "b")
    assert cfg.train.batch_size == 2
    p.write_text("loss: [1, 2]\n")
    with pytest.raises(ConfigError, match=r"c\.yaml: loss: expected a mapping"):
        load_config(p)
    with pytest.raises(ConfigError, match="config file not found"):
        load_config(tmp_path / "missing.yaml")


def test_a_config_file_extends_another(tmp_path):
    """Sections merge key by key, a list replaces the base's, the path is the file's own
    folder's, and the merged config is the one validated (a bad key in the base is named)."""
    (tmp_path / "base").mkdir()
    (tmp_path / "base" / "root.yaml").write_text(
        "loss:\n  w: 5\n  occupancy_weight: 2.0\ntrain:\n  data: [a, b]\n  batch_size: 4\n"
    )
    (tmp_path / "mid.yaml").write_text("extends: base/root.yaml\nloss:\n  w: 3\n")
    (tmp_path / "leaf.yaml").write_text("extends: mid.yaml\ntrain:\n  data: [c]\n")
    cfg = load_config(tmp_path / "leaf.yaml", overrides={"train.batch_size": 2})
    assert (cfg.loss.w, cfg.loss.occupancy_weight) == (3.0, 2.0)
    assert cfg.train.data == ("c",) and cfg.train.batch_size == 2
    assert load_config(tmp_path / "mid.yaml").train.data == ("a", "b")

    (tmp_path / "typo.yaml").write_text("extends: mid.yaml\nloss:\n  w8: 1\n")
    with pytest.raises(ConfigError, match=r"typo\.yaml: unknown key\(s\) loss\.w8"):
        load_config(tmp_path / "typo.yaml")
    (tmp_path / "orphan.yaml").write_text("extends: gone.yaml\n")
    with pytest.raises(ConfigError, match=r"not found: .*gone\.yaml \(extended by .*orphan"):
        load_config(tmp_path / "orphan.yaml")
    (tmp_path / "a.yaml").write_text("extends: b.yaml\n")
    (tmp_path / "b.yaml").write_text("extends: a.yaml\n")
    with pytest.raises(ConfigError, match="in a loop"):
        load_config(tmp_path / "a.yaml")
    (tmp_path / "num.yaml").write_text("extends: 3\n")
    with pytest.raises(ConfigError, match="extends: expected the file name"):
        load_config(tmp_path / "num.yaml")


@pytest.mark.parametrize(
    "path",
    sorted((Path(__file__).parents[1] / "config").glob("train_*.yaml")),
    ids=lambda p: p.name,
)
def test_every_shipped_training_config_loads(path):
    cfg = load_config(path)
    assert cfg.train.iterations > 0


def test_retired_keys_of_older_model_files():
    """A model file made when inference.ensemble existed still loads (its value 1 is what the
    code does); any other value is refused with a clear message, not silently dropped."""
    d = Config().to_dict()
    d["inference"]["ensemble"] = 1
    assert Config.from_dict(d) == Config()
    d["inference"]["ensemble"] = 2
    with pytest.raises(ConfigError, match=r"inference\.ensemble: 2 is no longer supported"):
        Config.from_dict(d)


def test_rollout_share_is_checked() -> None:
    from radar_diffusion_ros.errors import ConfigError

    with pytest.raises(ConfigError, match="rollout"):
        Config.from_dict({"train": {"rollout": 1.5}})
    assert Config.from_dict({"train": {"rollout": 0.3}}).train.rollout == 0.3
