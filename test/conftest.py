"""Shared fixtures. Every test that starts ROS 2 keeps DDS on loopback on its own domain."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(40 + os.getpid() % 50))

# Tests share 2 cores with each other's subprocesses: one intra-op thread avoids torch's
# threads fighting (a 40k-element op took 46 ms with 2 threads under load, 0.3 ms with 1).
try:
    import torch

    torch.set_num_threads(1)
except ImportError:  # pragma: no cover
    pass


@pytest.fixture(autouse=True, scope="session")
def _onnx_cache(tmp_path_factory):
    """The backends' ONNX content cache in a folder of this run (not the user's ~/.cache)."""
    os.environ["RADAR_DIFFUSION_CACHE"] = str(tmp_path_factory.mktemp("cache"))


SHARED_VOD = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "vod_example_set"


@pytest.fixture
def real_vod_root() -> Path:
    """The real VoD example frames, when ../shared is present (skipped otherwise)."""
    if not (SHARED_VOD / "radar" / "training" / "velodyne").is_dir():
        pytest.skip("../shared/data/vod_example_set not present")
    return SHARED_VOD


@pytest.fixture(scope="module")
def sde():
    """The default mean-reverting SDE (paper settings: T = 100, sigma = 50, cosine)."""
    from radar_diffusion_ros.config import SDEConfig
    from radar_diffusion_ros.core.sde import MeanRevertingSDE

    return MeanRevertingSDE(SDEConfig())
