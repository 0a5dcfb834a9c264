"""rosbag2 workflows (pure-Python bag I/O through rosbags): VoD conversion and friends."""

from __future__ import annotations
