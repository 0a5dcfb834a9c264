"""Realism statistics (core.realism), the report and the `realism` command."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from radar_diffusion_ros.core.realism import (
    STAT_KEYS,
    aggregate_stats,
    compare,
    frame_stats,
)

ASTYX = Path("/work/data/dataset_astyx_hires2019")


def _cloud(*xy: tuple[float, float], z: float = 0.0) -> np.ndarray:
    return np.array([[x, y, z] for x, y in xy], dtype=np.float32)


def test_frame_stats_by_hand() -> None:
    # LiDAR: two points; radar: one on the first, one 1.5 m off the second, one 3 m away.
    lidar = _cloud((10.0, 0.0), (20.0, 0.0))
    radar = _cloud((10.0, 0.0), (20.0, 1.5), (10.0, 3.0), z=0.2)
    s = frame_stats(radar, lidar, radar_height=0.5)
    d_r = np.array([0.0, 1.5, 3.0])  # radar -> LiDAR, in 2D
    d_l = np.array([0.0, 1.5])  # LiDAR -> radar
    assert s["cd"] == pytest.approx(0.5 * d_r.mean() + 0.5 * d_l.mean())
    assert s["mhd"] == pytest.approx(max(np.median(d_r), np.median(d_l)))
    assert s["ucd"] == pytest.approx(d_l.mean())
    assert s["radar_in_0.5"] == pytest.approx(1 / 3)
    assert s["radar_in_2"] == pytest.approx(2 / 3)
    assert s["lidar_in_1"] == pytest.approx(1 / 2)
    assert (s["n_radar"], s["n_lidar"]) == (3, 2)
    ranges = [10.0, math.hypot(20.0, 1.5), math.hypot(10.0, 3.0)]
    assert s["range_median"] == pytest.approx(np.median(ranges))
    assert s["height_median"] == pytest.approx(0.7)  # z 0.2 + mount 0.5
    np.testing.assert_allclose(s["heights"], [0.7, 0.7, 0.7], atol=1e-6)


def test_z_is_ignored_by_the_distances() -> None:
    lidar = _cloud((5.0, 1.0), z=1.0)
    radar = _cloud((5.0, 1.0), z=-1.0)
    s = frame_stats(radar, lidar)
    assert s["cd"] == 0.0 and s["radar_in_0.5"] == 1.0


def test_empty_clouds_are_nan_but_counted() -> None:
    s = frame_stats(np.zeros((0, 3)), _cloud((1.0, 0.0)))
    assert math.isnan(s["cd"]) and math.isnan(s["radar_in_2"]) and math.isnan(s["range_median"])
    assert (s["n_radar"], s["n_lidar"]) == (0, 1)
    full = frame_stats(_cloud((1.0, 0.0)), _cloud((1.0, 0.5)))
    agg = aggregate_stats("x", [s, full])
    assert (agg.n_frames, agg.n_scored) == (2, 1)
    assert agg.values["cd"] == pytest.approx(0.5)  # the empty frame is left out...
    assert agg.values["n_radar"] == pytest.approx(0.5)  # ...but its count is averaged


def test_aggregate_pools_ranges_and_heights() -> None:
    a = frame_stats(_cloud((2.0, 0.0), (4.0, 0.0)), _cloud((2.0, 0.0)), radar_height=1.0)
    b = frame_stats(_cloud((10.0, 0.0)), _cloud((10.0, 0.0)), radar_height=0.0)
    agg = aggregate_stats("x", [a, b])
    assert agg.values["range_median"] == pytest.approx(4.0)  # of 2, 4, 10
    assert agg.values["height_median"] == pytest.approx(1.0)  # of 1, 1, 0
    assert agg.n_points == 3
    assert agg.range_hist.sum() == pytest.approx(1.0)
    assert agg.height_hist.sum() == pytest.approx(1.0)


def _stats(name: str, **values: float):
    agg = aggregate_stats(name, [frame_stats(_cloud((1.0, 0.0)), _cloud((1.0, 0.0)))])
    agg.values.update(values)
    return agg


def test_compare_band_and_bracket() -> None:
    a, b = _stats("A", cd=1.0), _stats("B", cd=0.5)
    c = {x.key: x for x in compare(_stats("sim", cd=0.85), [a, b])}["cd"]
    assert c.deviation["A"] == pytest.approx(-0.15) and c.passed["A"]
    assert c.deviation["B"] == pytest.approx(0.7) and not c.passed["B"]
    assert c.bracket == pytest.approx((0.4, 1.2)) and c.in_bracket
    out = {x.key: x for x in compare(_stats("sim", cd=1.25), [a, b])}["cd"]
    assert not out.in_bracket and not out.passed["A"]
    assert [x.key for x in compare(a, [b])] == list(STAT_KEYS)
    share = {x.key: x for x in compare(_stats("sim", **{"radar_in_2": 0.99}), [a, b])}
    assert share["radar_in_2"].bracket[1] == 1.0  # shares: the band is clipped at 100 %


@pytest.fixture(scope="module")
def sim_folder(tmp_path_factory) -> Path:
    from radar_diffusion_ros.lab.simulator import simulate

    out = tmp_path_factory.mktemp("realism") / "sim"
    simulate(out, frames=4, seed=4, clips=2)  # a VoD-like and an Astyx-like clip
    return out


def test_dataset_stats_of_a_simulated_folder(sim_folder: Path) -> None:
    from radar_diffusion_ros.lab.realism_report import dataset_stats

    whole, low, high = dataset_stats(str(sim_folder), progress=False, split_mount=1.0)
    assert whole.n_frames == 4 and low.n_frames == 2 and high.n_frames == 2
    assert low.radar_height < 1.0 <= high.radar_height
    assert whole.values["n_radar"] > 0 and whole.n_scored == 4
    (first,) = dataset_stats(f"{sim_folder}#0:1", progress=False)
    assert first.n_frames == 1


def test_cli_realism_writes_table_and_figure(sim_folder: Path, tmp_path: Path, capsys) -> None:
    from radar_diffusion_ros.cli import main

    out = tmp_path / "report" / "realism.md"
    args = ["realism", "--real", f"first={sim_folder}#0:2", "--real", f"{sim_folder}#2:4"]
    args += ["--sim", str(sim_folder), "--split-mount", "1.0", "--out", str(out), "--quiet"]
    assert main(args) == 0
    printed = capsys.readouterr().out
    text = out.read_text()
    assert "| CD 2D (m) |" in text and "bracket" in text and "radar<1" in text
    assert "| statistic | first | sim 2:4 |" in text
    assert "Made with `radar-diffusion realism" in text
    assert out.with_suffix(".png").stat().st_size > 1000
    assert text.split("![")[0].strip() in printed
    assert sorted(p.name for p in out.parent.iterdir()) == ["realism.md", "realism.png"]
    # The sim against itself: every statistic in the band.
    assert main(["realism", "--real", str(sim_folder), "--sim", str(sim_folder), "--quiet"]) == 0
    assert (
        f"{len(STAT_KEYS)}/{len(STAT_KEYS)} statistics inside the band" in capsys.readouterr().out
    )


def test_source_names() -> None:
    from radar_diffusion_ros.lab.realism_report import parse_source, source_name

    assert source_name("/data/astyx#0:400") == "astyx 0:400"
    assert source_name("Astyx=/data/astyx#0:400") == "Astyx"
    assert parse_source("Astyx=/data/astyx#0:400") == ("Astyx", "/data/astyx#0:400")
    assert parse_source("/data/a=b") == (None, "/data/a=b")


def test_cli_realism_needs_both_sides(sim_folder: Path, capsys) -> None:
    from radar_diffusion_ros.cli import main

    assert main(["realism", "--sim", str(sim_folder), "--quiet"]) == 2
    assert "--real" in capsys.readouterr().err


def test_real_references_when_present(real_vod_root: Path) -> None:
    """Real frames (skipped without the data): the statistics are finite and plausible."""
    from radar_diffusion_ros.lab.realism_report import dataset_stats

    (vod,) = dataset_stats(str(real_vod_root), progress=False)
    assert vod.n_scored == vod.n_frames >= 1
    assert all(math.isfinite(v) for v in vod.values.values())
    assert 0.2 < vod.values["cd"] < 2.0 and vod.values["n_lidar"] > 1000
    if not (ASTYX / "dataset.json").is_file():
        pytest.skip("Astyx HiRes2019 not present")
    (astyx,) = dataset_stats(f"{ASTYX}#0:5", progress=False)  # never frames >= 400
    assert astyx.n_frames == 5 and astyx.values["n_radar"] > vod.values["n_radar"]
