"""CD / MHD / UCD / UMHD against hand-computed values and a brute-force reference."""

from __future__ import annotations

import math

import numpy as np
import pytest

from radar_diffusion_ros.core.metrics import (
    aggregate_metrics,
    chamfer_distance,
    cloud_metrics,
    modified_hausdorff_distance,
    nn_distances,
    unidirectional_chamfer_distance,
    unidirectional_mhd,
)
from radar_diffusion_ros.errors import InputError

SQRT2 = math.sqrt(2.0)


def brute(pred: np.ndarray, ref: np.ndarray, dims: int) -> dict[str, float]:
    """Reference implementation: full pairwise distance matrix."""
    P, R = pred[:, :dims], ref[:, :dims]
    D = np.sqrt(((P[:, None, :] - R[None, :, :]) ** 2).sum(-1))  # (|P|, |R|)
    d_pr, d_rp = D.min(axis=1), D.min(axis=0)
    return {
        "cd": 0.5 * d_pr.mean() + 0.5 * d_rp.mean(),
        "mhd": max(np.median(d_pr), np.median(d_rp)),
        "ucd": d_rp.mean(),
        "umhd": np.median(d_rp),
    }


def test_hand_computed_tiny_clouds():
    A = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    B = np.array([[0.0, 1.0, 0.0]])
    # d(A, B) = [1, sqrt2]; d(B, A) = [1]
    m = cloud_metrics(A, B, dims=2)
    assert m["cd"] == pytest.approx(0.5 * (1 + SQRT2) / 2 + 0.5 * 1.0)
    assert m["mhd"] == pytest.approx((1 + SQRT2) / 2)
    assert m["ucd"] == pytest.approx(1.0)
    assert m["umhd"] == pytest.approx(1.0)
    assert (m["n_pred"], m["n_ref"]) == (2, 1)
    np.testing.assert_allclose(nn_distances(A, B), [1.0, SQRT2])
    assert chamfer_distance(A, B) == pytest.approx(m["cd"])
    assert modified_hausdorff_distance(A, B) == pytest.approx(m["mhd"])


def test_symmetric_metrics_symmetric_one_way_not():
    A = np.array([[0.0, 0.0], [1.0, 0.0]])
    B = np.array([[0.0, 1.0]])
    ab, ba = cloud_metrics(A, B), cloud_metrics(B, A)
    assert ab["cd"] == pytest.approx(ba["cd"])
    assert ab["mhd"] == pytest.approx(ba["mhd"])
    # UCD looks only from the reference: with ref = A both A points are scored.
    assert ab["ucd"] == pytest.approx(1.0)
    assert ba["ucd"] == pytest.approx((1 + SQRT2) / 2)
    assert unidirectional_chamfer_distance(B, A, dims=2) == pytest.approx((1 + SQRT2) / 2)
    assert unidirectional_mhd(B, A, dims=2) == pytest.approx((1 + SQRT2) / 2)


def test_extra_prediction_points_do_not_change_ucd():
    ref = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
    pred = np.array([[0.0, 0.1, 0.0], [2.0, 0.2, 0.0]])
    extra = np.vstack([pred, [[50.0, 50.0, 0.0]]])  # a point LiDAR cannot see
    base, more = cloud_metrics(pred, ref), cloud_metrics(extra, ref)
    assert more["ucd"] == pytest.approx(base["ucd"]) == pytest.approx(0.15)
    assert more["umhd"] == pytest.approx(base["umhd"])
    assert more["cd"] > base["cd"] + 5.0  # the symmetric CD does pay for it


def test_2d_ignores_height_3d_does_not():
    A = np.array([[0.0, 0.0, 0.0]])
    B = np.array([[0.0, 0.0, 2.0], [3.0, 4.0, 0.0]])
    m2, m3 = cloud_metrics(A, B, dims=2), cloud_metrics(A, B, dims=3)
    # 2D: d(A,B) = [0], d(B,A) = [0, 5]; 3D: d(A,B) = [2], d(B,A) = [2, 5]
    assert m2["cd"] == pytest.approx(1.25)
    assert m3["cd"] == pytest.approx(2.75)
    assert m2["mhd"] == pytest.approx(2.5)
    assert m3["mhd"] == pytest.approx(3.5)
    assert m2["ucd"] == pytest.approx(2.5) and m3["ucd"] == pytest.approx(3.5)


def test_extra_columns_are_ignored():
    rng = np.random.default_rng(0)
    A, B = rng.normal(size=(30, 3)), rng.normal(size=(20, 3))
    A4 = np.hstack([A, rng.normal(size=(30, 2)) * 100])  # intensity, velocity, ...
    assert cloud_metrics(A4, B, dims=3) == cloud_metrics(A, B, dims=3)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("dims", [2, 3])
def test_random_against_brute_force(seed: int, dims: int):
    rng = np.random.default_rng(seed)
    P = rng.uniform(-20, 20, size=(rng.integers(1, 300), 4)).astype(np.float32)
    R = rng.uniform(-20, 20, size=(rng.integers(1, 300), 3))
    got, want = cloud_metrics(P, R, dims=dims), brute(P.astype(np.float64), R, dims)
    for k, v in want.items():
        assert got[k] == pytest.approx(v, rel=1e-9, abs=1e-9), k


def test_identical_clouds_are_zero():
    X = np.random.default_rng(1).normal(size=(50, 3))
    m = cloud_metrics(X, X.copy(), dims=3)
    assert all(m[k] == 0.0 for k in ("cd", "mhd", "ucd", "umhd"))


@pytest.mark.parametrize(
    ("n_pred", "n_ref"),
    [(0, 5), (5, 0), (0, 0)],
)
def test_empty_cloud_gives_nan(n_pred: int, n_ref: int):
    rng = np.random.default_rng(2)
    m = cloud_metrics(rng.normal(size=(n_pred, 3)), rng.normal(size=(n_ref, 3)))
    assert all(math.isnan(m[k]) for k in ("cd", "mhd", "ucd", "umhd"))
    assert (m["n_pred"], m["n_ref"]) == (n_pred, n_ref)
    a, b = rng.normal(size=(n_pred, 3)), rng.normal(size=(n_ref, 3))
    assert math.isnan(chamfer_distance(a, b))
    assert math.isnan(modified_hausdorff_distance(a, b))
    assert math.isnan(unidirectional_chamfer_distance(a, b))
    assert math.isnan(unidirectional_mhd(a, b))


def test_nn_distances_to_empty_is_inf_and_from_empty_is_empty():
    X = np.ones((3, 3))
    assert np.all(np.isinf(nn_distances(X, np.zeros((0, 3)))))
    assert nn_distances(np.zeros((0, 3)), X).shape == (0,)
    assert nn_distances(np.array([]), X).shape == (0,)


def test_aggregate_means_over_scored_frames_and_counts_the_rest():
    rng = np.random.default_rng(3)
    frames = [rng.normal(size=(40, 3)) for _ in range(4)]
    refs = [rng.normal(size=(30, 3)) for _ in range(4)]
    scored = [cloud_metrics(p, r) for p, r in zip(frames, refs, strict=True)]
    per_frame = [
        *scored,
        cloud_metrics(np.zeros((0, 3)), refs[0]),  # model produced nothing
        cloud_metrics(frames[0], np.zeros((0, 3))),  # no LiDAR
        cloud_metrics(np.zeros((0, 3)), np.zeros((0, 3))),  # neither
    ]
    agg = aggregate_metrics(per_frame)
    for k in ("cd", "mhd", "ucd", "umhd"):
        assert agg[k] == pytest.approx(np.mean([m[k] for m in scored]))
    assert agg["n_frames"] == 7 and agg["n_valid"] == 4
    assert agg["n_empty_pred"] == 1 and agg["n_empty_ref"] == 2 and agg["n_invalid"] == 0


def test_aggregate_edge_cases():
    empty = aggregate_metrics([])
    assert empty["n_frames"] == 0 and math.isnan(empty["cd"])
    nan_row = {"cd": math.nan, "mhd": 1.0, "ucd": 1.0, "umhd": 1.0}
    assert aggregate_metrics([nan_row])["n_invalid"] == 1
    with pytest.raises(InputError, match="lacks keys"):
        aggregate_metrics([{"cd": 1.0}])


def test_bad_inputs_raise():
    X = np.zeros((4, 3))
    with pytest.raises(InputError, match="dims"):
        cloud_metrics(X, X, dims=4)
    with pytest.raises(InputError, match=r"\(N, >=3\)"):
        cloud_metrics(np.zeros((4, 2)), X, dims=3)
    with pytest.raises(InputError, match="non-finite"):
        cloud_metrics(np.array([[np.nan, 0.0, 0.0]]), X)


# --------------------------------------------------------------------------- FID_BEV

import sys  # noqa: E402
import types  # noqa: E402

from radar_diffusion_ros.core import fid  # noqa: E402
from radar_diffusion_ros.errors import MetricUnavailable  # noqa: E402


def _sym_sqrt(S: np.ndarray) -> np.ndarray:
    w, V = np.linalg.eigh(S)
    return (V * np.sqrt(np.clip(w, 0, None))) @ V.T


def _frechet_eig(mu1, s1, mu2, s2) -> float:
    """Independent formula: tr sqrt(s1 s2) = tr sqrt(s1^1/2 s2 s1^1/2) (symmetric PSD)."""
    r = _sym_sqrt(s1)
    inner = np.linalg.eigvalsh(r @ s2 @ r)
    return float(
        ((mu1 - mu2) ** 2).sum()
        + np.trace(s1)
        + np.trace(s2)
        - 2 * np.sqrt(np.clip(inner, 0, None)).sum()
    )


def test_frechet_1d_gaussians_closed_form():
    # d^2 = (m1 - m2)^2 + (sd1 - sd2)^2
    got = fid.frechet_distance(
        np.array([1.0]), np.array([[4.0]]), np.array([-2.0]), np.array([[9.0]])
    )
    assert got == pytest.approx(9.0 + 1.0)
    args = (np.array([1.0]), np.array([[4.0]]), np.array([-2.0]), np.array([[9.0]]))
    assert fid.frechet_distance(*args, method="eigh") == pytest.approx(10.0)


def test_frechet_diagonal_closed_form():
    mu1, mu2 = np.array([0.0, 1.0, 2.0]), np.array([1.0, 1.0, 0.0])
    v1, v2 = np.array([1.0, 4.0, 0.25]), np.array([4.0, 1.0, 1.0])
    want = 1.0 + 0.0 + 4.0 + (1 - 2) ** 2 + (2 - 1) ** 2 + (0.5 - 1) ** 2
    assert fid.frechet_distance(mu1, np.diag(v1), mu2, np.diag(v2)) == pytest.approx(want)


def test_frechet_full_covariances_against_eigen_formula():
    rng = np.random.default_rng(4)
    A, B = rng.normal(size=(6, 6)), rng.normal(size=(6, 6))
    s1, s2 = A @ A.T + 0.1 * np.eye(6), B @ B.T + 0.1 * np.eye(6)
    mu1, mu2 = rng.normal(size=6), rng.normal(size=6)
    got = fid.frechet_distance(mu1, s1, mu2, s2)
    assert got == pytest.approx(_frechet_eig(mu1, s1, mu2, s2), rel=1e-8)
    assert fid.frechet_distance(mu1, s1, mu2, s2, method="eigh") == pytest.approx(got, rel=1e-8)
    with pytest.raises(InputError, match="method"):
        fid.frechet_distance(mu1, s1, mu2, s2, method="svd")
    assert fid.frechet_distance(mu1, s1, mu1, s1) == pytest.approx(0.0, abs=1e-8)
    assert fid.frechet_distance(mu1, s1, mu2, s1) == pytest.approx(((mu1 - mu2) ** 2).sum())


def test_frechet_singular_covariances_stay_finite_and_real():
    rng = np.random.default_rng(5)
    f1, f2 = rng.normal(size=(5, 12)), rng.normal(size=(7, 12)) + 0.5  # N < D: rank-deficient
    mu1, s1 = fid.activation_statistics(f1)
    mu2, s2 = fid.activation_statistics(f2)
    got = fid.frechet_distance(mu1, s1, mu2, s2)
    assert np.isfinite(got) and got > 0
    assert got == pytest.approx(_frechet_eig(mu1, s1, mu2, s2), rel=1e-4)
    assert fid.frechet_distance(mu1, s1, mu2, s2, method="eigh") == pytest.approx(got, rel=1e-4)
    zero = np.zeros((12, 12))  # both covariances exactly zero: needs the eps retry or not
    assert fid.frechet_distance(mu1, zero, mu2, zero) == pytest.approx(((mu1 - mu2) ** 2).sum())


def test_fid_from_features_hand_computed():
    # gen: mean 1, var 2; ref: mean 7, var 8 -> 36 + (sqrt2 - sqrt8)^2 = 38
    assert fid.fid_from_features(
        np.array([[0.0], [2.0]]), np.array([[5.0], [9.0]])
    ) == pytest.approx(38.0)


def test_frechet_bad_inputs():
    with pytest.raises(InputError, match="shapes"):
        fid.frechet_distance(np.zeros(2), np.eye(2), np.zeros(3), np.eye(3))
    with pytest.raises(InputError, match="non-finite"):
        fid.frechet_distance(np.array([np.nan]), np.eye(1), np.zeros(1), np.eye(1))
    with pytest.raises(InputError, match="N >= 2"):
        fid.activation_statistics(np.zeros((1, 4)))
    with pytest.raises(InputError, match="imaginary"):  # not a covariance: sqrt(-1 * 1)
        fid.frechet_distance(np.zeros(1), np.array([[-1.0]]), np.zeros(1), np.eye(1))


def test_bevs_to_tensor_replicates_grey_and_scales():
    bevs = np.zeros((2, 4, 5), dtype=np.uint8)
    bevs[1, 2, 3] = 255
    bevs[0, 0, 0] = 51
    x = fid.bevs_to_tensor(bevs)
    assert tuple(x.shape) == (2, 3, 4, 5)
    assert float(x[1, 2, 2, 3]) == 1.0 and float(x[0, 1, 0, 0]) == pytest.approx(0.2)
    assert bool((x[:, 0] == x[:, 1]).all() and (x[:, 1] == x[:, 2]).all())
    assert tuple(fid.bevs_to_tensor(bevs[0]).shape) == (1, 3, 4, 5)
    with pytest.raises(InputError, match="uint8"):
        fid.bevs_to_tensor(bevs.astype(np.float32))
    with pytest.raises(InputError, match="grey"):
        fid.bevs_to_tensor(np.zeros((2, 4, 5, 3), dtype=np.uint8))


def test_weights_lookup_order(tmp_path, monkeypatch):
    arg, env = tmp_path / "arg.pth", tmp_path / "env.pth"
    arg.write_bytes(b"x")
    env.write_bytes(b"x")
    hub = tmp_path / "torchhome" / "hub" / "checkpoints" / fid.FID_WEIGHTS_NAME
    monkeypatch.setenv("TORCH_HOME", str(tmp_path / "torchhome"))
    monkeypatch.delenv(fid.FID_WEIGHTS_ENV, raising=False)
    with pytest.raises(MetricUnavailable, match="torch hub cache"):
        fid.resolve_weights()
    hub.parent.mkdir(parents=True)
    hub.write_bytes(b"x")
    assert fid.resolve_weights() == hub
    monkeypatch.setenv(fid.FID_WEIGHTS_ENV, str(env))
    assert fid.resolve_weights() == env
    assert fid.resolve_weights(arg) == arg
    with pytest.raises(MetricUnavailable, match=r"missing\.pth"):
        fid.resolve_weights(tmp_path / "missing.pth")


def test_unavailable_path_reports_reason(tmp_path, monkeypatch):
    monkeypatch.setenv("TORCH_HOME", str(tmp_path))  # no weights anywhere
    monkeypatch.delenv(fid.FID_WEIGHTS_ENV, raising=False)
    ok, reason = fid.fid_available()
    assert not ok and reason
    try:
        import pytorch_fid.inception  # noqa: F401

        assert "weights not found" in reason
    except ImportError:
        assert "pytorch_fid is not importable" in reason
    bevs = np.zeros((2, 8, 8), dtype=np.uint8)
    with pytest.raises(MetricUnavailable):
        fid.compute_fid(bevs, bevs)
    value, text = fid.fid_or_reason(bevs, bevs)
    assert value is None and text == f"unavailable ({reason})"


class _FakeInceptionV3:
    """Stands in for pytorch_fid.inception.InceptionV3: loads its weights through torch hub."""

    BLOCK_INDEX_BY_DIM = {64: 0, 2048: 3}  # noqa: RUF012

    def __init__(self, blocks, resize_input, normalize_input, use_fid_inception):
        import torch

        assert blocks == [0] and resize_input and normalize_input and use_fid_inception
        url = "https://example.invalid/fid_weights/" + fid.FID_WEIGHTS_NAME
        self.w = torch.hub.load_state_dict_from_url(url, progress=False)["w"]

    def to(self, device):
        return self

    def eval(self):
        return self

    def __call__(self, x):
        import torch

        x = torch.nn.functional.interpolate(x, size=(299, 299), mode="bilinear")
        stats = torch.stack([x.mean((1, 2, 3)), x.std((1, 2, 3))], dim=1)  # (N, 2)
        return [(stats @ self.w)[:, :, None, None]]


def test_compute_fid_pipeline_with_fake_network(tmp_path, monkeypatch):
    """Weights at an arbitrary path reach the network with no download, features flow through."""
    import torch

    w = torch.zeros(2, 64)  # dims=64 keeps the 2048-D sqrtm (tens of seconds) out of the test
    w[0, 0], w[1, 1] = 1.0, 1.0
    weights = tmp_path / "my_inception.pth"
    torch.save({"w": w}, weights)

    def no_download(*a, **k):
        raise AssertionError("tried to download")

    monkeypatch.setattr(torch.hub, "download_url_to_file", no_download)
    pkg, mod = types.ModuleType("pytorch_fid"), types.ModuleType("pytorch_fid.inception")
    mod.InceptionV3 = _FakeInceptionV3
    pkg.inception = mod
    monkeypatch.setitem(sys.modules, "pytorch_fid", pkg)
    monkeypatch.setitem(sys.modules, "pytorch_fid.inception", mod)
    hub_before = torch.hub.get_dir()

    ok, where = fid.fid_available(weights)
    assert ok and where == str(weights)
    rng = np.random.default_rng(6)
    a = rng.integers(0, 256, size=(6, 32, 32), dtype=np.uint8)
    b = (rng.random((5, 32, 32)) < 0.05).astype(np.uint8) * 255  # sparse, like BEVs
    feats = fid.inception_features(a, weights=weights, batch_size=4, dims=64)
    assert feats.shape == (6, 64) and feats[:, 2:].max() == 0.0
    assert feats[:, 0] == pytest.approx(a.reshape(6, -1).mean(1) / 255, abs=2e-3)
    got = fid.compute_fid(a, b, weights=weights, batch_size=4, dims=64)
    want = fid.fid_from_features(feats, fid.inception_features(b, weights=weights, dims=64))
    assert got == pytest.approx(want) and got > 0
    assert fid.compute_fid(a, a, weights=weights, dims=64) == pytest.approx(0.0, abs=1e-9)
    with pytest.raises(InputError, match="dims must be one of"):
        fid.compute_fid(a, b, weights=weights, dims=100)
    value, text = fid.fid_or_reason(a, b, weights=weights, dims=64)
    assert value == pytest.approx(got) and text == f"{got:.2f}"
    assert torch.hub.get_dir() == hub_before  # global hub dir restored


def test_real_inception_features_when_available():
    ok, reason = fid.fid_available()
    if not ok:
        pytest.skip(f"FID unavailable here: {reason}")
    rng = np.random.default_rng(7)
    bevs = (rng.random((3, 64, 64)) < 0.1).astype(np.uint8) * 255
    feats = fid.inception_features(bevs, batch_size=2)
    assert feats.shape == (3, 2048) and np.all(np.isfinite(feats)) and feats.min() >= 0
    assert fid.compute_fid(bevs, bevs) == pytest.approx(0.0, abs=1e-3)


def test_metrics_from_distances_is_cloud_metrics_of_the_same_queries():
    from radar_diffusion_ros.core.metrics import cloud_metrics, metrics_from_distances, nn_distances

    rng = np.random.default_rng(3)
    pred, ref = rng.uniform(0, 10, (40, 3)), rng.uniform(0, 10, (70, 3))
    got = metrics_from_distances(nn_distances(pred, ref, 2), nn_distances(ref, pred, 2))
    assert got == cloud_metrics(pred, ref, dims=2)
    empty = metrics_from_distances(np.zeros(0), nn_distances(ref, pred[:0], 2))
    assert np.isnan(empty["cd"]) and empty["n_pred"] == 0 and empty["n_ref"] == 70
