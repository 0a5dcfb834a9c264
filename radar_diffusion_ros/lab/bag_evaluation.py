"""``evaluate --bag``: a rosbag2 scored like a dataset folder, frame by frame.

The radar frames the node would enhance (the node's own frame buffer replayed on the bag
clock, :class:`~radar_diffusion_ros.bags.dataset.BagDataset`), the LiDAR scan of the same
stamp moved into the radar frame with ``/tf_static``, and the clouds of an enhanced topic
matched by stamp.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from radar_diffusion_ros.config import Config
from radar_diffusion_ros.errors import DatasetError
from radar_diffusion_ros.topics import (
    ENHANCED_FIELDS,
    ENHANCED_TOPIC,
    LIDAR_TOPIC,
    ODOM_TOPIC,
    RADAR_TOPIC,
)

__all__ = ["evaluate_bag"]


def evaluate_bag(
    bag: str | Path,
    cfg: Config,
    methods: dict[str, Callable[..., Any]],
    radar_topic: str = RADAR_TOPIC,
    lidar_topic: str = LIDAR_TOPIC,
    odom_topic: str | None = ODOM_TOPIC,
    enhanced_topic: str | None = None,
    lidar_tolerance: float = 0.05,
    radar_height: float | None = None,
    limit: int | None = None,
    every: int = 1,
    observe: Callable[[str, str, np.ndarray, np.ndarray, np.ndarray], None] | None = None,
) -> tuple[list[dict[str, Any]], list[str]]:
    """Per-frame rows (as ``evaluate_dataset``) and notes for the user.

    ``enhanced_topic`` None: the default topic if the bag has it; "" for none. Frames without
    an enhanced cloud are left out (and counted in a note). ``radar_height``: the radar's
    height above the ground (None: the model's mount, as the node's ``radar_height`` 0).
    ``observe``: as in ``evaluate_dataset`` (it also sees frames left out afterwards).
    """
    from radar_diffusion_ros.bags.dataset import BagDataset
    from radar_diffusion_ros.bags.reader import open_bag
    from radar_diffusion_ros.lab.evaluation import evaluate_dataset
    from radar_diffusion_ros.runtime.ingest import NodeConfig

    topic = enhanced_topic
    if topic is None:  # the default topic, only if the bag has it
        reader = open_bag(bag)
        try:
            present = any(c.topic == ENHANCED_TOPIC for c in reader.connections)
        finally:
            reader.close()
        topic = ENHANCED_TOPIC if present else ""
    options = NodeConfig(
        num_frames=cfg.bev.num_frames,
        use_odometry=odom_topic is not None,
        radar_height=radar_height or 0.0,
    )
    notes: list[str] = []
    empty = np.zeros((0, len(ENHANCED_FIELDS)), np.float32)
    methods = dict(methods)
    with BagDataset(
        bag,
        radar_topic=radar_topic,
        lidar_topic=lidar_topic,
        odom_topic=odom_topic,
        enhanced_topic=topic or None,
        options=options,
        lidar_tolerance=lidar_tolerance,
        progress=True,
    ) as ds:
        index = {fid: i for i, fid in enumerate(ds.frame_ids)}
        if topic:

            def read_enhanced(s: Any) -> np.ndarray:
                pts = ds.enhanced(index[s.frame_id])
                return empty if pts is None else pts

            methods[f"enhanced ({topic})"] = read_enhanced
        rows = evaluate_dataset(ds, cfg, methods, limit=limit, every=every, observe=observe)
        if topic:
            keep = {fid for fid, i in index.items() if ds.enhanced(i) is not None}
            left_out = len({r["frame"] for r in rows} - keep)
            rows = [r for r in rows if r["frame"] in keep]
            if left_out:
                notes.append(f"{left_out} radar frame(s) without a cloud on {topic}: left out")
        if not rows:
            raise DatasetError(
                f"{bag}: no frame to evaluate (radar frames with a pose, a LiDAR scan "
                f"within {lidar_tolerance} s{' and an enhanced cloud' if topic else ''})"
            )
        if ds.pose_conflicts:
            notes.append(
                f"note: {ds.pose_conflicts} history pose(s) differed between frames (late "
                "odometry); the raw radar uses each frame's first pose"
            )
    return rows, notes
