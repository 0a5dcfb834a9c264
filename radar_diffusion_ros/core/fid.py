"""FID_BEV: Frechet distance between Inception-v3 pool features of generated and LiDAR BEVs.

The Frechet maths (``frechet_distance``, ``activation_statistics``, ``fid_from_features``)
needs only numpy/scipy. Feature extraction uses pytorch-fid's ``InceptionV3`` (2048-d pool3
features, the network every published FID uses) and its ported TF weights
``pt_inception-2015-12-05-6726825d.pth``. Neither is a hard dependency: pytorch-fid needs
torchvision, and the weights are a separate download that this package never fetches. When
either is missing, ``compute_fid`` raises ``MetricUnavailable`` with the reason, and
``fid_or_reason`` gives the text a report should print, ``"unavailable (<reason>)"``, so no
number is ever made up.

Weights are looked up in this order: the ``weights`` argument, the environment variable
``RADAR_DIFFUSION_FID_WEIGHTS``, then torch hub's cache
``<torch.hub.get_dir()>/checkpoints/pt_inception-2015-12-05-6726825d.pth``
(by default ``~/.cache/torch/hub/checkpoints/...``).

BEVs are grey uint8 (H, W) images. As pytorch-fid does for image files, they are scaled to
[0, 1], the grey channel is replicated to RGB, and the network resizes to 299x299
(bilinear) and maps to [-1, 1] itself.
"""

from __future__ import annotations

import contextlib
import importlib
import os
import tempfile
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from scipy import linalg

from radar_diffusion_ros.errors import InputError, MetricUnavailable

__all__ = [
    "FID_WEIGHTS_ENV",
    "FID_WEIGHTS_NAME",
    "activation_statistics",
    "bevs_to_tensor",
    "compute_fid",
    "fid_available",
    "fid_from_features",
    "fid_or_reason",
    "frechet_distance",
    "inception_features",
    "resolve_weights",
]

FID_WEIGHTS_NAME = "pt_inception-2015-12-05-6726825d.pth"
FID_WEIGHTS_ENV = "RADAR_DIFFUSION_FID_WEIGHTS"
POOL_DIMS = 2048


# --------------------------------------------------------------------------- Frechet maths


def _quiet_sqrtm(A: np.ndarray) -> np.ndarray:
    """sqrtm without its singular-matrix warnings: the caller checks the result itself."""
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore", linalg.LinAlgWarning)
        return linalg.sqrtm(A)


def frechet_distance(
    mu1: np.ndarray,
    sigma1: np.ndarray,
    mu2: np.ndarray,
    sigma2: np.ndarray,
    eps: float = 1e-6,
    method: str = "sqrtm",
) -> float:
    """Frechet distance between N(mu1, sigma1) and N(mu2, sigma2).

    d^2 = |mu1 - mu2|^2 + tr(sigma1 + sigma2 - 2 sqrt(sigma1 sigma2)).
    ``method="sqrtm"`` (default, as pytorch-fid): scipy's sqrtm of sigma1 sigma2. Near-singular
    covariances (fewer samples than feature dims) can make it non-finite; then eps is added
    to both diagonals and it is retried. A complex result from round-off is reduced to its
    real part; a large imaginary part means the inputs are not covariances and raises.
    ``method="eigh"``: the same trace as sum sqrt(eig(s1^1/2 s2 s1^1/2)), symmetric
    eigensolvers only, several times faster at D=2048 (the two agree to round-off).
    """
    mu1, mu2 = (np.atleast_1d(np.asarray(m, np.float64)) for m in (mu1, mu2))
    s1, s2 = (np.atleast_2d(np.asarray(s, np.float64)) for s in (sigma1, sigma2))
    d = mu1.shape[0]
    if mu1.shape != (d,) or mu2.shape != (d,) or s1.shape != (d, d) or s2.shape != (d, d):
        raise InputError(
            "frechet_distance: shapes must be mu (D,), sigma (D, D) alike for both, got "
            f"{mu1.shape}, {s1.shape}, {mu2.shape}, {s2.shape}"
        )
    for name, arr in (("mu1", mu1), ("sigma1", s1), ("mu2", mu2), ("sigma2", s2)):
        if not np.all(np.isfinite(arr)):
            raise InputError(f"frechet_distance: {name} contains non-finite values")
    diff = mu1 - mu2
    if method == "eigh":
        w, V = np.linalg.eigh(s1)
        root = (V * np.sqrt(np.clip(w, 0.0, None))) @ V.T
        inner = np.linalg.eigvalsh(root @ s2 @ root)
        tr_covmean = float(np.sqrt(np.clip(inner, 0.0, None)).sum())
        return max(float(diff @ diff + np.trace(s1) + np.trace(s2) - 2.0 * tr_covmean), 0.0)
    if method != "sqrtm":
        raise InputError(f"frechet_distance: method must be 'sqrtm' or 'eigh', got {method!r}")
    covmean = _quiet_sqrtm(s1 @ s2)
    if not np.all(np.isfinite(covmean)):
        offset = np.eye(d) * eps
        covmean = _quiet_sqrtm((s1 + offset) @ (s2 + offset))
        if not np.all(np.isfinite(covmean)):
            raise InputError("frechet_distance: sqrtm of the covariance product is not finite")
    if np.iscomplexobj(covmean):
        if not np.allclose(np.diagonal(covmean).imag, 0.0, atol=1e-3):
            worst = float(np.max(np.abs(covmean.imag)))
            raise InputError(f"frechet_distance: sqrtm has imaginary part {worst:.3g}")
        covmean = covmean.real
    value = float(diff @ diff + np.trace(s1) + np.trace(s2) - 2.0 * np.trace(covmean))
    return max(value, 0.0)  # a squared distance: anything below 0 is round-off


def activation_statistics(features: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and (unbiased) covariance of (N, D) features; needs N >= 2."""
    f = np.asarray(features, dtype=np.float64)
    if f.ndim != 2 or f.shape[0] < 2:
        raise InputError(f"activation_statistics: need (N >= 2, D) features, got shape {f.shape}")
    return f.mean(axis=0), np.cov(f, rowvar=False)


def fid_from_features(feat_gen: np.ndarray, feat_ref: np.ndarray, method: str = "sqrtm") -> float:
    """FID between two feature sets (N, D) and (M, D)."""
    mu1, s1 = activation_statistics(feat_gen)
    mu2, s2 = activation_statistics(feat_ref)
    return frechet_distance(mu1, s1, mu2, s2, method=method)


# --------------------------------------------------------------------------- availability


def _hub_weights_path() -> Path:
    """Where torch hub caches pytorch-fid's weights (honours TORCH_HOME)."""
    try:
        import torch.hub

        hub = Path(torch.hub.get_dir())
    except ImportError:
        base = os.environ.get("TORCH_HOME") or os.path.join(
            os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "torch"
        )
        hub = Path(base) / "hub"
    return hub / "checkpoints" / FID_WEIGHTS_NAME


def resolve_weights(weights: str | os.PathLike[str] | None = None) -> Path:
    """The weights file to use: argument, then $RADAR_DIFFUSION_FID_WEIGHTS, then hub cache.

    Raises MetricUnavailable naming the path(s) looked at when no file exists.
    """
    if weights is not None:
        source, path = "argument", Path(weights).expanduser()
    elif os.environ.get(FID_WEIGHTS_ENV):
        source, path = f"${FID_WEIGHTS_ENV}", Path(os.environ[FID_WEIGHTS_ENV]).expanduser()
    else:
        source, path = "torch hub cache", _hub_weights_path()
    if not path.is_file():
        raise MetricUnavailable(f"Inception weights not found at {path} ({source})")
    return path


def _import_pytorch_fid() -> Any:
    """pytorch_fid.inception, or MetricUnavailable saying what failed to import."""
    try:
        return importlib.import_module("pytorch_fid.inception")
    except ImportError as exc:
        missing = getattr(exc, "name", None) or str(exc)
        raise MetricUnavailable(
            f"pytorch_fid is not importable (missing {missing}; it needs torchvision)"
        ) from exc


def fid_available(weights: str | os.PathLike[str] | None = None) -> tuple[bool, str]:
    """(True, weights path) if FID can be computed here, else (False, reason)."""
    try:
        _import_pytorch_fid()
        path = resolve_weights(weights)
    except MetricUnavailable as exc:
        return False, str(exc)
    return True, str(path)


# --------------------------------------------------------------------------- features


def bevs_to_tensor(bevs: Sequence[np.ndarray] | np.ndarray) -> Any:
    """Grey uint8 BEVs (N, H, W) -> float tensor (N, 3, H, W) in [0, 1], grey replicated."""
    import torch

    arr = np.asarray(bevs)
    if arr.ndim == 2:
        arr = arr[None]
    if arr.ndim != 3 or arr.shape[0] == 0:
        raise InputError(f"FID: BEVs must be grey (N, H, W) images, got shape {arr.shape}")
    if arr.dtype != np.uint8:
        raise InputError(f"FID: BEVs must be uint8 (0..255), got dtype {arr.dtype}")
    x = torch.from_numpy(arr.astype(np.float32) / 255.0)
    return x[:, None].expand(-1, 3, -1, -1).contiguous()


@contextlib.contextmanager
def _hub_dir_serving(weights: Path) -> Iterator[None]:
    """Let torch hub find `weights` under pytorch-fid's file name, so nothing is downloaded."""
    import torch.hub

    if weights.resolve() == _hub_weights_path().resolve():
        yield
        return
    old = torch.hub.get_dir()
    with tempfile.TemporaryDirectory(prefix="rdr_fid_") as tmp:
        ckpt = Path(tmp) / "checkpoints"
        ckpt.mkdir()
        (ckpt / FID_WEIGHTS_NAME).symlink_to(weights.resolve())
        torch.hub.set_dir(tmp)
        try:
            yield
        finally:
            torch.hub.set_dir(old)


def _load_inception(weights: Path, device: str, dims: int = POOL_DIMS) -> Any:
    module = _import_pytorch_fid()
    blocks = module.InceptionV3.BLOCK_INDEX_BY_DIM
    if dims not in blocks:
        raise InputError(f"FID: dims must be one of {sorted(blocks)}, got {dims}")
    block = blocks[dims]
    with _hub_dir_serving(weights):
        model = module.InceptionV3(
            [block], resize_input=True, normalize_input=True, use_fid_inception=True
        )
    return model.to(device).eval()


def inception_features(
    bevs: Sequence[np.ndarray] | np.ndarray,
    weights: str | os.PathLike[str] | None = None,
    batch_size: int = 32,
    device: str = "cpu",
    model: Any = None,
    dims: int = POOL_DIMS,
) -> np.ndarray:
    """(N, dims) Inception features of grey uint8 BEVs; 2048 = pool3, the standard FID.

    The network is built from ``weights`` unless a ``model`` from an earlier call is given.
    """
    import torch

    x = bevs_to_tensor(bevs)
    if model is None:
        _import_pytorch_fid()
        model = _load_inception(resolve_weights(weights), device, dims)
    out = []
    with torch.no_grad():
        for i in range(0, x.shape[0], batch_size):
            feat = model(x[i : i + batch_size].to(device))[0]
            if feat.shape[2:] != (1, 1):
                feat = torch.nn.functional.adaptive_avg_pool2d(feat, (1, 1))
            out.append(feat.flatten(1).cpu().numpy().astype(np.float64))
    return np.concatenate(out, axis=0)


def compute_fid(
    gen_bevs: Sequence[np.ndarray] | np.ndarray,
    ref_bevs: Sequence[np.ndarray] | np.ndarray,
    weights: str | os.PathLike[str] | None = None,
    batch_size: int = 32,
    device: str = "cpu",
    dims: int = POOL_DIMS,
    method: str = "sqrtm",
) -> float:
    """FID_BEV between generated and LiDAR BEV sets (each >= 2 images).

    Raises MetricUnavailable when pytorch_fid/torchvision or the weights are missing. With
    fewer images than 2048 the covariances are singular; the value is still the standard
    estimate (as pytorch-fid would give) but is biased upwards for small sets. ``dims`` picks
    the Inception block (2048 = pool3, the only one comparable with published FIDs);
    ``method`` is passed to ``frechet_distance`` (sqrtm at D=2048 takes tens of seconds on
    2 busy cores, "eigh" a few times less).
    """
    for name, b in (("generated", gen_bevs), ("reference", ref_bevs)):
        if len(b) < 2:
            raise InputError(f"compute_fid: need at least 2 {name} BEVs, got {len(b)}")
    _import_pytorch_fid()  # first, so the reason matches fid_available's
    model = _load_inception(resolve_weights(weights), device, dims)
    f_gen = inception_features(gen_bevs, batch_size=batch_size, device=device, model=model)
    f_ref = inception_features(ref_bevs, batch_size=batch_size, device=device, model=model)
    return fid_from_features(f_gen, f_ref, method=method)


def fid_or_reason(
    gen_bevs: Sequence[np.ndarray] | np.ndarray,
    ref_bevs: Sequence[np.ndarray] | np.ndarray,
    weights: str | os.PathLike[str] | None = None,
    **kwargs: Any,
) -> tuple[float | None, str]:
    """(value, text) for reports: text is the value or ``"unavailable (<reason>)"``."""
    try:
        value = compute_fid(gen_bevs, ref_bevs, weights=weights, **kwargs)
    except MetricUnavailable as exc:
        return None, f"unavailable ({exc})"
    return value, f"{value:.2f}"
