"""The product apart from the lab: what the runtime imports, and what runs without ROS."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "radar_diffusion_ros"
PRODUCT = ("runtime", "ros", "bags", "core", "datasets")  # what a user installs and runs

ROS_PACKAGES = ("rclpy", "sensor_msgs", "std_msgs", "geometry_msgs", "nav_msgs",
                "builtin_interfaces", "diagnostic_msgs", "rcl_interfaces", "tf2_msgs",
                "ament_index_python")  # fmt: skip
LAB_PACKAGES = ("pypatchworkpp", "lion_pytorch", "small_gicp", "matplotlib")  # setup.py's lab


def blocking(names: tuple[str, ...]) -> str:
    """Python source that makes the packages ``names`` unimportable for what follows it."""
    return f"""
import importlib.abc, sys
BLOCK = {names!r}
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name.split(".")[0] in BLOCK:
            raise ImportError(f"blocked for the test: {{name}}")
sys.meta_path.insert(0, Block())
"""


# Runs a command with every ROS 2 Python package and the lab extra's packages unimportable (as
# on a machine without ROS, and after `pip install .` without extras).
NO_ROS = (
    blocking(ROS_PACKAGES + LAB_PACKAGES)
    + r"""
from radar_diffusion_ros.cli import main
code = main(sys.argv[1:])
mods = sorted(m for m in sys.modules if m.startswith("radar_diffusion_ros."))
print("MODULES " + " ".join(mods))
sys.exit(code)
"""
)


@pytest.fixture(scope="module")
def drive(tmp_path_factory) -> Path:
    from radar_diffusion_ros.bags.vod2bag import convert_vod_to_bag
    from radar_diffusion_ros.datasets.vod import VoDDataset
    from radar_diffusion_ros.lab.simulator import SimConfig, simulate

    root = tmp_path_factory.mktemp("layers")
    simulate(root / "vod", frames=6, seed=5, clips=1, config=SimConfig(sensors=None))
    convert_vod_to_bag(VoDDataset(root / "vod"), root / "bag", storage="mcap")
    return root


def _run(args: list[str]) -> tuple[int, set[str], str]:
    proc = subprocess.run(
        [sys.executable, "-c", NO_ROS, *args], capture_output=True, text=True, timeout=600
    )
    line = next((ln for ln in proc.stdout.splitlines() if ln.startswith("MODULES ")), "MODULES ")
    return proc.returncode, set(line.split()[1:]), proc.stdout + proc.stderr


def _lab(modules: set[str]) -> list[str]:
    return sorted(m for m in modules if m.startswith("radar_diffusion_ros.lab"))


def test_the_product_imports_nothing_of_the_lab():
    """No module of the runtime, the ROS layer, the bag tools, the core or the dataset readers
    imports the lab, not even lazily inside a function."""
    import ast

    offenders = []
    for part in PRODUCT:
        for path in sorted((ROOT / part).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text())):
                names = []
                if isinstance(node, ast.ImportFrom) and node.module:
                    names = [node.module]
                elif isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                offenders += [
                    f"{path.relative_to(ROOT)}: {n}"
                    for n in names
                    if n.startswith("radar_diffusion_ros.lab")
                ]
    assert offenders == []


def test_enhance_imports_nothing_of_the_lab_and_needs_no_ros(drive, tmp_path):
    code, modules, out = _run(["enhance", str(drive / "vod"), str(tmp_path / "out"), "--frames",
                               "0:2", "--backend", "torchscript"])  # fmt: skip
    assert code == 0, out
    assert len(list((tmp_path / "out").glob("*.bin"))) == 2
    assert "radar_diffusion_ros.runtime.enhancer" in modules
    assert _lab(modules) == []


def test_enhance_bag_runs_without_rclpy_or_any_message_package(drive, tmp_path):
    code, modules, out = _run(["enhance-bag", str(drive / "bag"), str(tmp_path / "out"),
                               "--quiet", "--backend", "torchscript"])  # fmt: skip
    assert code == 0, out
    assert "enhanced 6 of 6 radar frames" in out
    assert not any(m.startswith("radar_diffusion_ros.ros.") for m in modules)
    assert _lab(modules) == []


def test_onnx_graph_is_cached_by_content(tmp_path, monkeypatch):
    """The second start of a model loads its ONNX graph from the cache: no eager rebuild
    and no export (the node used to do both at every start)."""
    pytest.importorskip("onnx")
    from _synthetic import TINY_NET, small_config

    from radar_diffusion_ros.config import Config
    from radar_diffusion_ros.core.networks import build_network
    from radar_diffusion_ros.runtime.backends import ModelSource, onnx_cache_path
    from radar_diffusion_ros.runtime.export import export_model

    monkeypatch.setenv("RADAR_DIFFUSION_CACHE", str(tmp_path / "cache"))
    cfg = Config.from_dict({**small_config(str(tmp_path)).to_dict(), "model": TINY_NET})
    path = export_model(build_network(cfg.model), cfg, tmp_path / "m.ts")
    first = ModelSource.open(path).onnx_model()
    cached = onnx_cache_path(path)
    assert cached is not None and cached.is_file() and first.path == cached

    def no_rebuild(self):
        raise AssertionError("the network was rebuilt although its graph is cached")

    monkeypatch.setattr(ModelSource, "eager_network", no_rebuild)
    second = ModelSource.open(path).onnx_model()
    assert second.data == first.data
    cached.write_bytes(b"damaged")  # a broken entry is made again, not trusted
    monkeypatch.undo()
    monkeypatch.setenv("RADAR_DIFFUSION_CACHE", str(tmp_path / "cache"))
    assert ModelSource.open(path).onnx_model().data == first.data


def test_the_node_imports_none_of_the_lab_extra():
    """`pip install .` without the lab extra gives a working node: its modules (and the
    whole runtime) import, and the default model loads, with the lab's packages unimportable."""
    pytest.importorskip("rclpy")
    script = blocking(LAB_PACKAGES) + (
        "import radar_diffusion_ros.ros.node, radar_diffusion_ros.runtime.enhancer\n"
        "import radar_diffusion_ros.runtime.backends, radar_diffusion_ros.bags.enhance_bag\n"
        "from radar_diffusion_ros.runtime.enhancer import Enhancer\n"
        "Enhancer.from_file(backend='torchscript')\n"
        "print('ok')\n"
    )
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=300)  # fmt: skip
    assert proc.returncode == 0 and proc.stdout.strip().endswith("ok"), proc.stderr
