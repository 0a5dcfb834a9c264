"""colcon build into a temporary install tree, then run the enhancer the way `ros2 run` does.

`ros2 run radar_diffusion_ros enhancer` finds the package prefix through ament_index
(AMENT_PREFIX_PATH plus the resource marker) and executes <prefix>/lib/<pkg>/<exe>; the
ros2 CLI itself is not on PyPI, so this test does those two steps by hand.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("rclpy")
pytest.importorskip("ament_index_python")

import rclpy
from ament_index_python.packages import get_package_prefix, get_package_share_directory
from test_node import export_test_model, ros_env, run_until_published

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parents[1]
PACKAGE = "radar_diffusion_ros"


@pytest.fixture(scope="module")
def install_tree(tmp_path_factory) -> Path:
    colcon = shutil.which("colcon") or str(Path(sys.executable).with_name("colcon"))
    if not Path(colcon).exists():
        pytest.skip("colcon (colcon-common-extensions) is not installed")
    work = tmp_path_factory.mktemp("colcon")
    cmd = [
        colcon, "--log-base", str(work / "log"), "build",
        "--paths", str(ROOT),
        "--build-base", str(work / "build"),
        "--install-base", str(work / "install"),
    ]  # fmt: skip
    proc = subprocess.run(cmd, cwd=work, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return work / "install"


@pytest.fixture(scope="module")
def ros_peer_context():
    rclpy.init()
    yield
    rclpy.try_shutdown()


def test_install_tree_layout(install_tree):
    prefix = install_tree / PACKAGE
    assert (prefix / "share/ament_index/resource_index/packages" / PACKAGE).is_file()
    for name in ("config/enhancer.yaml", "config/enhancer.rviz", "launch/enhancer.launch.py"):
        assert (prefix / "share" / PACKAGE / name).is_file(), name
    assert os.access(prefix / "lib" / PACKAGE / "enhancer", os.X_OK)


def test_ros2_run_style_start_publishes_and_stops_on_sigint(
    install_tree, ros_peer_context, tmp_path, monkeypatch
):
    prefix_dir = install_tree / PACKAGE
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(prefix_dir))
    prefix = Path(get_package_prefix(PACKAGE))  # what `ros2 run` does
    share = Path(get_package_share_directory(PACKAGE))
    exe = prefix / "lib" / PACKAGE / "enhancer"
    assert exe.is_file() and prefix == prefix_dir
    # The tree's default model is replaced by the small test model, so the node starts with
    # no model_path at all: the shipped-model lookup through ament_index is exercised too.
    from radar_diffusion_ros.runtime.enhancer import DEFAULT_MODEL_NAME

    model = share / "models" / DEFAULT_MODEL_NAME
    model.parent.mkdir(parents=True, exist_ok=True)
    export_test_model(model)

    site = next((prefix / "lib").glob("python3*/site-packages"))
    env = ros_env()
    env["AMENT_PREFIX_PATH"] = str(prefix)
    env["PYTHONPATH"] = os.pathsep.join([str(site), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    where = subprocess.run(
        [sys.executable, "-c", "import radar_diffusion_ros.ros.node as m; print(m.__file__)"],
        env=env, capture_output=True, text=True, timeout=60, cwd=tmp_path,
    )  # fmt: skip
    assert where.stdout.strip().startswith(str(site)), where.stdout + where.stderr

    cmd = [str(exe), "--ros-args", "-r", "__ns:=/colcon", "-p", "warmup_runs:=1"]
    rc, log, n_out = run_until_published(cmd, env, "colcon", stop=signal.SIGINT)
    assert n_out >= 1, log
    assert rc == 0, log
    assert f"ready: model {model}" in log
