"""ament_python package radar_diffusion_ros (also pip-installable)."""

from __future__ import annotations

import os
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "radar_diffusion_ros"


def files(pattern: str) -> list[str]:
    """Plain files only: a stray folder (e.g. __pycache__) would make the install fail."""
    return [p for p in glob(pattern) if os.path.isfile(p)]


setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=[PACKAGE, f"{PACKAGE}.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", files("config/*")),
        (f"share/{PACKAGE}/models", files("models/*")),
        (f"share/{PACKAGE}/launch", files("launch/*")),
    ],
    package_data={PACKAGE: ["py.typed"]},
    python_requires=">=3.10",
    # What the node, `enhance` and the bag tools need; test/test_layers.py runs them with the
    # lab extra's packages unimportable.
    install_requires=[
        "numpy>=1.26",
        "scipy>=1.11",
        "pyyaml>=6",
        "torch>=2.2",
        "rosbags>=0.10",
        "mcap>=1.1",  # salvaging truncated MCAP bags (bags.salvage)
        "opencv-python-headless>=4.8",
        "tqdm>=4.60",
    ],
    extras_require={
        # Training, simulation, evaluation and the Astyx drives: ground removal of the LiDAR
        # target, the Lion optimiser, LiDAR odometry and registration, plots.
        "lab": ["pypatchworkpp>=1.0", "lion-pytorch>=0.2", "small-gicp>=1.0", "matplotlib>=3.7"],
        # ROS 2 Jazzy from PyPI, for machines without an apt ROS install.
        "ros": [
            "ros-jazzy-rclpy",
            "ros-jazzy-common-interfaces",
            "ros-jazzy-rmw-fastrtps-cpp",
        ],
        # Faster CPU inference backends (radar_diffusion_ros.runtime.backends) and ONNX export;
        # nncf adds OpenVINO int8. The package works with TorchScript alone.
        "fast": ["onnx>=1.16", "onnxruntime>=1.18", "openvino>=2024.0"],
        "dev": ["pytest>=7", "hypothesis>=6", "ruff>=0.4", "colcon-common-extensions"],
    },
    zip_safe=True,
    maintainer="radar_diffusion_ros developers",
    maintainer_email="dev@radar-diffusion-ros.invalid",
    description="mmWave radar point-cloud super-resolution with a mean-reverting SDE.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            f"enhancer = {PACKAGE}.ros.node:main",
            f"radar-diffusion = {PACKAGE}.cli:main",
        ],
    },
)
