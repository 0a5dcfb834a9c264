"""PointCloud2 <-> numpy: round trips, layouts, zero-copy, and clear rejections."""

from __future__ import annotations

import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("rclpy")

from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import PointCloud2, PointField

from radar_diffusion_ros.errors import InputError
from radar_diffusion_ros.ros.messages import MessageError
from radar_diffusion_ros.ros.pointcloud2 import (
    make_cloud,
    make_structured_cloud,
    read_points,
    structured_view,
)
from radar_diffusion_ros.topics import ENHANCED_FIELDS


def xyzv(n: int, seed: int = 0) -> np.ndarray:
    """n points of the enhanced layout: x, y, z, value, confidence."""
    return np.random.default_rng(seed).normal(size=(n, 5)).astype(np.float32)


def test_round_trip_through_rclpy_serialisation():
    pts = xyzv(500)
    msg = make_cloud(pts, frame_id="radar")  # the enhanced layout by default
    assert [f.name for f in msg.fields] == ["x", "y", "z", "value", "confidence"]
    assert tuple(f.name for f in msg.fields) == ENHANCED_FIELDS
    assert [f.offset for f in msg.fields] == [0, 4, 8, 12, 16]
    assert all(f.datatype == PointField.FLOAT32 for f in msg.fields)
    assert msg.point_step == 20 and msg.row_step == 20 * 500 and msg.height == 1
    back = deserialize_message(serialize_message(msg), PointCloud2)
    assert back.header.frame_id == "radar"
    np.testing.assert_array_equal(read_points(back, ENHANCED_FIELDS), pts)
    np.testing.assert_array_equal(read_points(back, ("confidence", "x")), pts[:, [4, 0]])
    np.testing.assert_array_equal(read_points(back), pts[:, :3])
    old = make_cloud(pts[:, :4], field_names=("x", "y", "z", "value"))  # the older layout
    assert old.point_step == 16
    np.testing.assert_array_equal(read_points(old, ("x", "y", "z", "value")), pts[:, :4])


def test_float64_fields_in_any_order_with_padding():
    dtype = np.dtype(
        {
            "names": ["intensity", "z", "ring", "x", "y"],
            "formats": ["<f4", "<f8", "<u2", "<f8", "<f8"],
            "offsets": [0, 8, 16, 20, 32],
            "itemsize": 48,  # 8 trailing pad bytes
        }
    )
    arr = np.zeros(7, dtype=dtype)
    rng = np.random.default_rng(1)
    for name in ("x", "y", "z", "intensity"):
        arr[name] = rng.normal(size=7)
    msg = make_structured_cloud(arr, frame_id="r")
    assert msg.point_step == 48
    out = read_points(msg)
    expected = np.stack([arr["x"], arr["y"], arr["z"]], axis=1).astype(np.float32)
    np.testing.assert_array_equal(out, expected)
    np.testing.assert_array_equal(read_points(msg, ("intensity",))[:, 0], arr["intensity"])


def test_padded_rows_of_an_organised_cloud():
    height, width, step = 3, 4, 12
    row_step = width * step + 5  # each row carries 5 bytes of padding
    grid = np.arange(height * width * 3, dtype="<f4").reshape(height, width, 3)
    data = bytearray(row_step * height)
    for r in range(height):
        data[r * row_step : r * row_step + width * step] = grid[r].tobytes()
    msg = PointCloud2(height=height, width=width, point_step=step, row_step=row_step)
    msg.fields = [
        PointField(name=n, offset=4 * i, datatype=7, count=1) for i, n in enumerate("xyz")
    ]
    msg.data = bytes(data)
    np.testing.assert_array_equal(read_points(msg), grid.reshape(-1, 3))


def test_overlapping_fields_are_allowed():
    """Drivers alias bytes (e.g. rgb and rgba at one offset); that is not an error."""
    pts = xyzv(5)
    msg = make_cloud(pts)
    msg.fields.append(PointField(name="alias", offset=0, datatype=PointField.FLOAT32, count=1))
    np.testing.assert_array_equal(read_points(msg, ("alias", "z"))[:, 0], pts[:, 0])


def test_view_is_zero_copy():
    msg = make_cloud(xyzv(100))
    view = structured_view(msg)
    assert np.shares_memory(view, np.frombuffer(msg.data, dtype=np.uint8))
    assert view.dtype.itemsize == msg.point_step and view.shape == (100,)


def test_nan_and_inf_points_are_dropped_unless_asked_to_keep():
    pts = xyzv(6)
    pts[1, 0] = np.nan
    pts[4, 2] = np.inf
    msg = make_cloud(pts)
    assert not msg.is_dense
    out = read_points(msg)
    np.testing.assert_array_equal(out, pts[[0, 2, 3, 5], :3])
    assert read_points(msg, drop_invalid=False).shape == (6, 3)


def test_empty_cloud():
    msg = make_cloud(np.zeros((0, 5), np.float32))
    assert read_points(msg).shape == (0, 3)
    assert read_points(deserialize_message(serialize_message(msg), PointCloud2)).shape == (0, 3)


def _bad(reason: str, msg: PointCloud2, match: str, **kwargs) -> None:
    with pytest.raises(MessageError, match=match) as info:
        read_points(msg, **kwargs)
    assert info.value.reason == reason and isinstance(info.value, InputError)


def test_rejections_name_the_problem():
    good = make_cloud(xyzv(10))

    msg = make_cloud(xyzv(10))
    msg.is_bigendian = True
    _bad("big_endian", msg, "big-endian")

    msg = make_cloud(xyzv(10))
    msg.data = bytes(msg.data)[:-3]
    _bad("bad_layout", msg, "197 bytes, expected row_step 200")

    msg = make_cloud(xyzv(10))
    msg.row_step = 150
    _bad("bad_layout", msg, "row_step 150 is smaller")

    msg = make_cloud(xyzv(10))
    msg.point_step = 12  # the 'value' field at offset 12 no longer fits
    msg.row_step = 120
    _bad("bad_layout", msg, "'value'.*does not fit in point_step 12")

    msg = make_cloud(xyzv(10))
    msg.point_step = 0
    _bad("bad_layout", msg, "point_step must be positive")

    msg = make_cloud(xyzv(10)[:, :2], field_names=("x", "y"))
    _bad("missing_fields", msg, "lacks field.*z")

    msg = make_cloud(xyzv(10))
    msg.fields[3].datatype = 42
    _bad("bad_field", msg, "unknown datatype 42")

    msg = make_cloud(xyzv(10))
    msg.fields[1].name = "x"
    _bad("bad_field", msg, "'x' appears twice")

    _bad("too_many_points", good, "10 points, more than max 5", max_points=5)

    with pytest.raises(InputError, match=r"\(N, 5\)"):
        make_cloud(np.zeros((3, 3), np.float32))


def test_building_a_large_cloud_uses_the_fast_path():
    pts = xyzv(1_000_000)
    t0 = time.perf_counter()
    msg = make_cloud(pts)
    elapsed = time.perf_counter() - t0
    assert len(msg.data) == 20_000_000
    # bytes path: ~20 ms here; assigning a numpy array instead takes over a second
    assert elapsed < 0.5, f"building a 20 MB cloud took {elapsed:.3f} s"
    t0 = time.perf_counter()
    out = read_points(msg)
    assert time.perf_counter() - t0 < 0.5 and out.shape == (1_000_000, 3)


_TYPES = ["<f4", "<f8", "<u1", "<u2", "<i4"]


@settings(max_examples=40, deadline=None)
@given(
    order=st.permutations(["x", "y", "z", "a", "b"]),
    xyz_type=st.sampled_from(["<f4", "<f8"]),
    extra_types=st.tuples(st.sampled_from(_TYPES), st.sampled_from(_TYPES)),
    gaps=st.lists(st.integers(0, 5), min_size=6, max_size=6),
    n=st.integers(0, 20),
)
def test_any_field_order_and_padding_reads_back(order, xyz_type, extra_types, gaps, n):
    types = {"x": xyz_type, "y": xyz_type, "z": xyz_type, "a": extra_types[0], "b": extra_types[1]}
    offsets, offset = [], 0
    for name, gap in zip(order, gaps, strict=False):
        offset += gap
        offsets.append(offset)
        offset += np.dtype(types[name]).itemsize
    dtype = np.dtype(
        {
            "names": list(order),
            "formats": [types[k] for k in order],
            "offsets": offsets,
            "itemsize": offset + gaps[5],
        }
    )
    arr = np.zeros(n, dtype=dtype)
    values = np.random.default_rng(n).uniform(-50, 50, size=(n, 3)).astype(np.float32)
    for i, name in enumerate("xyz"):
        arr[name] = values[:, i]
    out = read_points(make_structured_cloud(arr))
    np.testing.assert_array_equal(out, values)
