"""The node, live over DDS, and `enhance-bag`, offline, agree bit for bit on the same bag.

Both run the shipped model with the same seed and the same torch thread count. The count
matters: convolutions split their reductions by thread, and with the model's bf16 inference
one thread and two give clouds that differ in a few pixels (seen: 402 of 1856 BEV pixels
change grey level, 1 point more or less per frame), so the node is given ``torch_threads: 1``
like this test process (conftest).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from rosbags.highlevel import AnyReader

from radar_diffusion_ros.bags.vod2bag import convert_vod_to_bag
from radar_diffusion_ros.datasets.vod import VoDDataset

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "models" / "radar_diffusion_tiny.ts"
DOMAIN = 90 + os.getpid() % 10  # apart from conftest's 40..89 and test_play_record's 10..39
FRAMES, SEED = 8, 5


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from radar_diffusion_ros.lab.simulator import simulate

    root = tmp_path_factory.mktemp("node_vs_offline")
    simulate(root / "vod", frames=FRAMES, seed=11, clips=1)
    return convert_vod_to_bag(VoDDataset(root / "vod"), root / "bag").out


def clouds(bag: Path, topic: str = "/radar/enhanced_points") -> dict[tuple[int, int], bytes]:
    """Header stamp -> serialized cloud; the frame id is inside the bytes."""
    out: dict[tuple[int, int], bytes] = {}
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        for conn, _, raw in reader.messages(connections=conns):
            stamp = reader.deserialize(raw, conn.msgtype).header.stamp
            assert (stamp.sec, stamp.nanosec) not in out, "one cloud per radar frame"
            out[(stamp.sec, stamp.nanosec)] = bytes(raw)
    return out


def test_node_and_enhance_bag_give_the_same_clouds(bag: Path, tmp_path: Path) -> None:
    if not MODEL.is_file():
        pytest.skip(f"{MODEL} not present")
    import torch

    from radar_diffusion_ros.bags.enhance_bag import enhance_bag
    from radar_diffusion_ros.bags.reader import last_diagnostics
    from radar_diffusion_ros.ros.live import enhance_live
    from radar_diffusion_ros.runtime.enhancer import Enhancer
    from radar_diffusion_ros.topics import ENHANCED_TOPIC

    assert torch.get_num_threads() == 1
    live = enhance_live(
        bag,
        tmp_path / "live",
        {"model_path": str(MODEL), "seed": SEED, "torch_threads": 1, "warmup_runs": 2},
        DOMAIN,
        tmp_path / "node.log",
        rate=0.5,
        pace=True,  # never a frame dropped, whatever else runs on the machine
    )
    assert live.node_exit == 0, (tmp_path / "node.log").read_text()
    diag = last_diagnostics(tmp_path / "live")
    assert diag["frames_in"] == str(FRAMES) and diag["frames_dropped"] == "0", diag
    assert diag["frames_without_odometry"] == "0", diag

    summary = enhance_bag(Enhancer.from_file(MODEL, seed=SEED), bag, tmp_path / "offline")
    assert summary.enhanced == FRAMES

    node, offline = clouds(tmp_path / "live", ENHANCED_TOPIC), clouds(tmp_path / "offline")
    radar = clouds(bag, "/radar/points")
    assert sorted(node) == sorted(offline) == sorted(radar)  # the same frames, by stamp
    for stamp, ours in offline.items():
        theirs = node[stamp]
        # DDS may append up to 3 zero bytes that 4-align a payload; nothing else may differ.
        pad = theirs[len(ours) :]
        assert theirs[: len(ours)] == ours and len(pad) < 4 and not pad.strip(b"\0"), stamp
