"""Bags through crashes: a recorder killed mid-write (file cut short, no metadata.yaml) is
salvaged by enhance-bag and evaluate --bag, --strict refuses it, and a run killed with
SIGKILL leaves nothing that stops the next one into the same OUT."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_node import export_test_model

from radar_diffusion_ros.bags.reader import open_bag
from radar_diffusion_ros.bags.salvage import readable_bag, salvage_bag
from radar_diffusion_ros.bags.vod2bag import convert_vod_to_bag
from radar_diffusion_ros.cli import main
from radar_diffusion_ros.datasets.vod import VoDDataset
from radar_diffusion_ros.errors import DatasetError
from radar_diffusion_ros.io_utils import remove_stale_temporaries
from radar_diffusion_ros.topics import ENHANCED_TOPIC, RADAR_TOPIC

CUT = 0.6


@pytest.fixture(scope="module")
def bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A 16-frame simulated drive as an intact bag per storage, and each cut at 60 % of its
    bytes with its metadata.yaml gone (a recorder killed mid-write)."""
    from radar_diffusion_ros.lab.simulator import SimConfig, simulate

    root = tmp_path_factory.mktemp("salvage")
    simulate(root / "vod", frames=16, seed=4, clips=1, config=SimConfig(sensors=None))
    out = {}
    for storage, ext in (("mcap", "mcap"), ("sqlite3", "db3")):
        intact = root / f"intact_{storage}"
        convert_vod_to_bag(VoDDataset(root / "vod"), intact, storage=storage)
        data = (intact / f"{intact.name}.{ext}").read_bytes()
        cut = root / f"cut_{storage}"
        cut.mkdir()
        (cut / f"{cut.name}.{ext}").write_bytes(data[: int(CUT * len(data))])
        out[storage], out[f"cut_{storage}"] = intact, cut
    out["model"] = export_test_model(root / "tiny_test.ts")
    return out


def _stamps(bag: Path, topic: str) -> list[int]:
    reader = open_bag(bag)
    try:
        conns = [c for c in reader.connections if c.topic == topic]
        return [t for _, t, _ in reader.messages(connections=conns)]
    finally:
        reader.close()


def _whole_before_cut_mcap(intact: Path, cut_at: int) -> list[int]:
    """Log times of the radar messages in chunks that end before ``cut_at`` (the MCAP
    summary of the intact file says where each chunk is and what it holds)."""
    from mcap.reader import make_reader

    with (intact / f"{intact.name}.mcap").open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        radar = {k for k, c in summary.channels.items() if c.topic == RADAR_TOPIC}
        whole = [
            ci for ci in summary.chunk_indexes if ci.chunk_start_offset + ci.chunk_length <= cut_at
        ]
        times = []
        for ci in whole:
            for msg in reader.iter_messages(
                topics=[RADAR_TOPIC], starting_at=ci.message_start_time,
                ending_at=ci.message_end_time,
            ):  # fmt: skip
                if msg[1].id in radar:
                    times.append(msg[2].log_time)
    return sorted(set(times))


def test_a_cut_mcap_keeps_every_radar_frame_stored_whole_before_the_cut(bags, tmp_path):
    intact, cut = bags["mcap"], bags["cut_mcap"]
    size = (intact / f"{intact.name}.mcap").stat().st_size
    with pytest.raises(DatasetError):
        open_bag(cut)  # rosbags alone cannot read it
    report = salvage_bag(cut, tmp_path / "salvaged")
    want = _whole_before_cut_mcap(intact, int(CUT * size))
    got = _stamps(tmp_path / "salvaged", RADAR_TOPIC)
    assert want and got[: len(want)] == want  # every one of them, in order
    assert got == _stamps(intact, RADAR_TOPIC)[: len(got)]  # and nothing made up
    assert report.messages > 0 and report.bytes_lost is not None
    assert 0 < report.bytes_lost < size - int(CUT * size) + size  # the tail, not the whole
    assert "no metadata" in report.describe()


def test_a_cut_sqlite3_bag_is_salvaged_in_order(bags, tmp_path):
    intact, cut = bags["sqlite3"], bags["cut_sqlite3"]
    with pytest.raises(DatasetError):
        open_bag(cut)
    report = salvage_bag(cut, tmp_path / "salvaged")
    got = _stamps(tmp_path / "salvaged", RADAR_TOPIC)
    every = _stamps(intact, RADAR_TOPIC)
    assert got == every[: len(got)]
    assert len(got) >= int(0.5 * len(every))  # ~60 % of the bytes: most of the early frames
    assert report.storage == "sqlite3" and report.messages >= 2 * len(got)


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_enhance_bag_salvages_and_strict_refuses(bags, tmp_path, capsys, storage):
    cut = bags[f"cut_{storage}"]
    out = tmp_path / "out"
    argv = ["enhance-bag", str(cut), str(out), "--quiet", "--model", str(bags["model"])]
    assert main([*argv, "--strict"]) == 2
    err = capsys.readouterr().err
    assert "not a readable rosbag2" in err and "--strict" in err and not out.exists()
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert "salvaged:" in err and "complete messages" in err
    enhanced = _stamps(out, ENHANCED_TOPIC)
    assert enhanced and len(enhanced) <= len(_stamps(out, RADAR_TOPIC))
    assert not any(p.name.startswith("rd_salvage_") for p in Path("/tmp").iterdir()
                   if p.stat().st_mtime > time.time() - 5)  # fmt: skip


def test_evaluate_bag_salvages(bags, tmp_path, capsys):
    out = tmp_path / "eval"
    argv = ["evaluate", "--bag", str(bags["cut_mcap"]), "--out", str(out)]
    argv += ["--model", str(bags["model"])]
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 0, err
    assert "salvaged:" in err and (out / "summary.md").is_file()


def test_readable_bag_is_the_bag_itself_when_intact(bags):
    with readable_bag(bags["mcap"]) as (path, report):
        assert path == bags["mcap"] and report is None


def test_a_killed_run_leaves_nothing_that_stops_the_next(bags, tmp_path):
    """enhance-bag killed with SIGKILL mid-write; the rerun into the same OUT succeeds and no
    temporary folder remains."""
    out = tmp_path / "out"
    args = ["enhance-bag", str(bags["mcap"]), str(out), "--quiet"]
    # The shipped model, a full-size network: slow enough to be killed mid-write.
    cmd = [sys.executable, "-m", "radar_diffusion_ros.cli", *args, "--backend", "torchscript"]
    args += ["--model", str(bags["model"])]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        end = time.monotonic() + 120
        while not any(p.name.startswith(".out.tmp-") for p in tmp_path.iterdir()):
            assert proc.poll() is None, "enhance-bag ended before it was killed"
            assert time.monotonic() < end
            time.sleep(0.01)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    stale = [p for p in tmp_path.iterdir() if p.name.startswith(".out.tmp-")]
    assert stale and not out.exists()  # what SIGKILL leaves behind
    assert main(args) == 0
    assert out.is_dir() and sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_stale_temporaries_of_live_writers_are_kept(tmp_path):
    target = tmp_path / "report.md"
    mine = tmp_path / f".report.tmp{os.getpid()}.md"  # this process: alive
    dead_pid = 2**22 + 12345  # above pid_max on Linux: no such process
    dead = [tmp_path / f".report.tmp{dead_pid}.md", tmp_path / f".report.md.old{dead_pid}"]
    for p in [mine, *dead]:
        p.write_text("x")
    bag_tmp = tmp_path / f".bag.tmp-{dead_pid}"
    bag_tmp.mkdir()
    removed = remove_stale_temporaries(target) + remove_stale_temporaries(tmp_path / "bag")
    assert sorted(removed) == sorted([*dead, bag_tmp])
    assert mine.exists() and not any(p.exists() for p in dead) and not bag_tmp.exists()


def test_play_salvages(bags, capsys):
    pytest.importorskip("rclpy")
    argv = ["play", str(bags["cut_mcap"]), "--rate", "50", "--quiet", "--ack-timeout", "0"]
    assert main(argv) == 0
    captured = capsys.readouterr()
    assert "salvaged:" in captured.err and "done after" in captured.out
