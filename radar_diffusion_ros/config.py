"""One typed configuration for the whole pipeline, validated on load.

Every section is a frozen dataclass. ``Config.from_dict`` rejects unknown keys (a typo never
silently becomes a default), checks types, and runs each section's ``validate``. The same
dict (``Config.to_dict``) is embedded in checkpoints and exported models, so a model file
describes itself.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
from dataclasses import dataclass, field
from typing import Any, Literal, get_args

import numpy as np

from radar_diffusion_ros.config_train import LossConfig, TrainConfig, by_mount
from radar_diffusion_ros.errors import ConfigError
from radar_diffusion_ros.strict import build_dataclass, to_plain
from radar_diffusion_ros.strict import check as _check

__all__ = [
    "BEVConfig",
    "Config",
    "GroundConfig",
    "InferenceConfig",
    "LossConfig",
    "ModelConfig",
    "SDEConfig",
    "TrainConfig",
    "check_steps",
]


@dataclass(frozen=True)
class BEVConfig:
    """Bird's-eye-view geometry (paper III-A): x forward, y left, z up, radar at the origin.

    A pixel's grey value is ``[max z - gamma]_+ / range_z * 255`` with
    ``range_z = z_range[1] - gamma``; occupied pixels are at least 1 so that 0 means blank.

    ``z_reference`` says what ``z_range`` and ``gamma`` are measured from:

    - ``sensor`` (the paper, and every model before mount-aware BEVs): the radar frame. The
      same window then cuts another slice of the world on a car whose radar sits higher.
    - ``ground``: height above the ground under the radar. A frame's radar height (from the
      dataset's calibration or the node's ``radar_height``) turns it into a radar-frame window
      with :meth:`in_radar_frame`; ``radar_height`` is the mount used when none is given.

    Rasterising and decoding only accept radar-frame geometry, so a ground-referenced config
    can never be used without its mount height.
    """

    x_range: tuple[float, float] = (0.0, 30.0)
    y_range: tuple[float, float] = (-15.0, 15.0)
    z_range: tuple[float, float] = (-0.8, 1.7)
    resolution: float = 30.0 / 256.0
    gamma: float = -0.8
    fov_deg: float = 60.0
    num_frames: int = 5
    z_reference: Literal["sensor", "ground"] = "sensor"
    radar_height: float = 0.0

    def validate(self, path: str = "bev") -> None:
        for name in ("x_range", "y_range", "z_range"):
            lo, hi = getattr(self, name)
            _check(lo < hi, f"{path}.{name}: lower bound {lo} must be below upper bound {hi}")
        _check(self.resolution > 0, f"{path}.resolution must be positive, got {self.resolution}")
        for name in ("x_range", "y_range"):
            lo, hi = getattr(self, name)
            n = (hi - lo) / self.resolution
            _check(
                abs(n - round(n)) < 1e-6,
                f"{path}.resolution {self.resolution} does not divide {name} extent {hi - lo}",
            )
        _check(
            self.z_range[0] <= self.gamma < self.z_range[1],
            f"{path}.gamma {self.gamma} must lie in [z_range[0], z_range[1])",
        )
        _check(0 < self.fov_deg <= 180, f"{path}.fov_deg must be in (0, 180], got {self.fov_deg}")
        _check(self.num_frames >= 1, f"{path}.num_frames must be >= 1, got {self.num_frames}")
        _check(
            self.z_reference == "ground" or self.radar_height == 0.0,
            f"{path}.radar_height is only used with z_reference 'ground'",
        )
        _check(self.radar_height >= 0, f"{path}.radar_height must be >= 0 (m above ground)")

    def mount(self, radar_height: float | None = None) -> float:
        """The radar's height above the ground in m: ``radar_height`` where a frame or a
        setting gives one, else this config's default mount (``self.radar_height``)."""
        return self.radar_height if radar_height is None else float(radar_height)

    def in_radar_frame(self, radar_height: float | None = None) -> BEVConfig:
        """This geometry in the radar frame, for a radar ``radar_height`` m above the ground
        (default: ``self.radar_height``). A sensor-referenced config is returned as it is."""
        if self.z_reference == "sensor":
            return self
        h = self.mount(radar_height)
        if not math.isfinite(h) or h < 0:
            raise ConfigError(f"radar height must be a finite number >= 0, got {radar_height}")
        z0, z1 = self.z_range
        return dataclasses.replace(
            self,
            z_reference="sensor",
            radar_height=0.0,
            z_range=(z0 - h, z1 - h),
            gamma=self.gamma - h,
        )

    @property
    def height(self) -> int:
        """Rows: along x (forward); row 0 is the far edge."""
        return round((self.x_range[1] - self.x_range[0]) / self.resolution)

    @property
    def width(self) -> int:
        """Columns: along y (lateral); column 0 is the left (+y) edge."""
        return round((self.y_range[1] - self.y_range[0]) / self.resolution)

    @property
    def range_z(self) -> float:
        return self.z_range[1] - self.gamma


@dataclass(frozen=True)
class GroundConfig:
    """LiDAR ground removal with Patchwork++ (run in the LiDAR frame)."""

    enabled: bool = True
    sensor_height: float = 1.73
    max_range: float = 80.0
    min_range: float = 2.0
    th_dist: float = 0.125
    num_iter: int = 3
    uprightness_thr: float = 0.707
    # Object-contact guard: a ground point with a non-ground point guard_band[0]..[1] m
    # above it in the same guard_cell (m) xy cell is an object's base, not ground.
    contact_guard: bool = True
    guard_cell: float = 0.1
    guard_band: tuple[float, float] = (0.1, 0.5)
    # Near rings: a plane whose mean is more than these heights above -sensor_height is not
    # ground (Patchwork++ elevation_thr; it starts at 0 and only adapts over a sequence).
    elevation_margins: tuple[float, float, float, float] = (0.5, 0.6, 0.8, 1.0)
    # Patchwork++'s temporal ground revert turns rejected flat patches (car roofs) back to
    # ground; off by default.
    temporal_revert: bool = False

    def validate(self, path: str = "ground") -> None:
        _check(self.sensor_height > 0, f"{path}.sensor_height must be positive")
        _check(0 <= self.min_range < self.max_range, f"{path}: need 0 <= min_range < max_range")
        _check(self.th_dist > 0, f"{path}.th_dist must be positive")
        _check(self.num_iter >= 1, f"{path}.num_iter must be >= 1")
        _check(0 < self.uprightness_thr <= 1, f"{path}.uprightness_thr must be in (0, 1]")
        _check(self.guard_cell > 0, f"{path}.guard_cell must be positive")
        _check(
            0 <= self.guard_band[0] < self.guard_band[1],
            f"{path}.guard_band must be increasing and >= 0, got {self.guard_band}",
        )
        _check(
            all(m > 0 for m in self.elevation_margins),
            f"{path}.elevation_margins must be positive, got {self.elevation_margins}",
        )


@dataclass(frozen=True)
class SDEConfig:
    """Mean-reverting SDE (IR-SDE). ``sigma`` is in grey levels: lambda = sigma / 255."""

    T: int = 100
    sigma: float = 50.0
    schedule: Literal["cosine", "linear", "constant"] = "cosine"
    eps: float = 0.005

    def validate(self, path: str = "sde") -> None:
        _check(self.T >= 1, f"{path}.T must be >= 1, got {self.T}")
        _check(self.sigma > 0, f"{path}.sigma must be positive, got {self.sigma}")
        _check(0 < self.eps < 1, f"{path}.eps must be in (0, 1), got {self.eps}")

    @property
    def lambda_(self) -> float:
        return self.sigma / 255.0


NETWORK_PRESETS: dict[str, dict[str, Any]] = {
    # ~2M parameters, CPU real-time: ~40-50 ms per 256 x 256 step in bf16 on 2 cores
    # (benchmarks/bench_network.py); attention gives global context at 64^2 and 32^2.
    "tiny": {"nf": 16, "ch_mult": (1, 2, 4, 8), "num_res_blocks": 1, "attention": True},
    # Paper scale (tens of millions of parameters).
    "base": {"nf": 64, "ch_mult": (1, 2, 4, 8), "num_res_blocks": 2, "attention": True},
}


@dataclass(frozen=True)
class ModelConfig:
    """Network and what it predicts.

    ``kind``: ``diffusion`` (conditional U-Net inside the SDE) or ``radarhd`` (one-pass
    baseline). ``prediction``: what the U-Net outputs (``noise`` as in the paper, ``x0``
    or ``v``); each is converted exactly to the score the SDE needs.
    Fields left as ``None`` take the preset's value.
    """

    kind: Literal["diffusion", "radarhd"] = "diffusion"
    preset: Literal["tiny", "base", "custom"] = "tiny"
    prediction: Literal["noise", "x0", "v"] = "x0"
    nf: int | None = None
    ch_mult: tuple[int, ...] | None = None
    num_res_blocks: int | None = None
    attention: bool | None = None
    dropout: float = 0.0
    # Space-to-depth factor at the input (and depth-to-space at the output): 2 folds each
    # 2 x 2 block of pixels into channels, so every level runs at half the resolution for a
    # quarter of the convolution cost while each output pixel still has its own channel.
    # 1: the paper's full-resolution U-Net.
    stem_stride: int = 1
    # Extra input channels beside the radar BEV (see core.bev.extra_channels): ``range``,
    # each pixel's distance from the radar / the farthest BEV corner. The network is
    # translation-equivariant and trains on crops, so without it a crop does not tell it how
    # far away it is, while radar noise, ghosts and LiDAR sparsity all grow with range.
    # ``mount``: the radar's height above the ground / 2 m, constant over the image (needs
    # bev.z_reference 'ground'): a ground-referenced window shows the same slice of the world
    # on every car, but a 0.5 m and a 1.6 m radar see it differently (multipath, occlusion,
    # ground returns), so the network is told which it is looking through.
    # ``history``: the number of radar frames aggregated into the BEV / bev.num_frames,
    # constant over the image: a snapshot and a full buffer of the same scene differ in
    # density and ghost rate, and the node starts every drive (and every pose gap) with one.
    # ``rcs``, ``doppler``: the radar points' RCS rank and speed over the ground, per pixel
    # (core.attributes): ghosts are weak and movers smear across a pose-aligned buffer.
    # ``hits``, ``recency``: how many buffer frames hit each pixel's neighbourhood and how
    # old its newest point is (core.attributes): surfaces are hit again, ghosts seldom.
    # ``repeats``, ``staleness``: the same, 0 for a single snapshot (frames beyond the first;
    # the newest point's age), so snapshots reach the network as they did without them.
    input_channels: tuple[
        Literal[
            "range", "mount", "history", "rcs", "doppler", "hits", "recency", "repeats", "staleness"
        ],
        ...,
    ] = ()
    # Diffusion models: a second output channel, the logit of "LiDAR occupies this pixel"
    # (trained with BCE, so calibrated); decoding keeps the pixels whose probability reaches
    # inference.occupancy_threshold and takes their height from the sampled BEV.
    occupancy_head: bool = False
    # > 0 (odd, pixels): the occupancy logit is a residual on the classical prior, the
    # k x k dilation of the radar BEV's occupied pixels (+3 inside it: probability 1/2 at the
    # head's initial prior). The network starts as that dilation and learns to prune ghosts
    # and fill gaps, so it never has to learn to express the dilation it must beat.
    occupancy_base: int = 0

    def __post_init__(self) -> None:
        # Fill the preset's values in, so a saved config stays valid if a preset changes later.
        preset = NETWORK_PRESETS.get(self.preset, {})
        for key in ("nf", "ch_mult", "num_res_blocks", "attention"):
            if getattr(self, key) is None and key in preset:
                object.__setattr__(self, key, preset[key])

    def resolved(self) -> dict[str, Any]:
        """Network hyper-parameters with preset defaults filled in."""
        base = dict(NETWORK_PRESETS.get(self.preset, {}))
        for key in ("nf", "ch_mult", "num_res_blocks", "attention"):
            value = getattr(self, key)
            if value is not None:
                base[key] = value
        return base

    def validate(self, path: str = "model") -> None:
        net = self.resolved()
        missing = [k for k in ("nf", "ch_mult", "num_res_blocks", "attention") if k not in net]
        _check(not missing, f"{path}: preset 'custom' needs {', '.join(missing)}")
        _check(net["nf"] >= 4, f"{path}.nf must be >= 4")
        _check(len(net["ch_mult"]) >= 1, f"{path}.ch_mult must not be empty")
        _check(all(m >= 1 for m in net["ch_mult"]), f"{path}.ch_mult entries must be >= 1")
        _check(net["num_res_blocks"] >= 1, f"{path}.num_res_blocks must be >= 1")
        _check(0 <= self.dropout < 1, f"{path}.dropout must be in [0, 1)")
        _check(self.stem_stride in (1, 2, 4), f"{path}.stem_stride must be 1, 2 or 4")
        _check(
            len(set(self.input_channels)) == len(self.input_channels),
            f"{path}.input_channels has duplicates: {list(self.input_channels)}",
        )
        _check(
            not (self.occupancy_head and self.kind == "radarhd"),
            f"{path}.occupancy_head is for diffusion models (radarhd always has one)",
        )
        _check(
            self.occupancy_base == 0 or (self.occupancy_base % 2 == 1 and self.occupancy_head),
            f"{path}.occupancy_base must be 0 or an odd kernel size with occupancy_head",
        )

    @property
    def has_occupancy(self) -> bool:
        """Whether the network outputs an occupancy logit (radarhd, or occupancy_head)."""
        return self.kind == "radarhd" or self.occupancy_head

    @property
    def depth(self) -> int:
        return len(self.resolved()["ch_mult"]) - 1

    @property
    def multiple(self) -> int:
        """What an input's height and width are padded to a multiple of."""
        return 2**self.depth * self.stem_stride


Sampler = Literal["fewstep_posterior", "fewstep_deterministic", "posterior", "sde", "ode"]
SAMPLER_NAMES: tuple[str, ...] = get_args(Sampler)


def check_steps(sampler: str, steps: Any, T: int) -> None:
    """ConfigError unless ``sampler`` can run ``steps`` reverse steps of a T-step SDE: the one
    statement of the step rules (1..T; ``posterior`` exactly T; ``sde`` / ``ode`` a divisor
    of T, evenly strided), asked by the config on load, the Enhancer and the node."""
    _check(sampler in SAMPLER_NAMES, f"unknown sampler {sampler!r}; valid: {SAMPLER_NAMES}")
    _check(
        not isinstance(steps, bool) and isinstance(steps, int) and steps >= 1,
        f"sampling steps must be an integer in 1..{T}, got {steps!r}",
    )
    _check(steps <= T, f"sampling steps must be in 1..{T}: {steps} exceeds sde.T = {T}")
    _check(sampler != "posterior" or steps == T, f"sampler 'posterior' needs steps = {T}")
    _check(
        sampler not in ("sde", "ode") or T % steps == 0,
        f"sampler {sampler!r} needs steps dividing {T}, got {steps}",
    )


def _check_mount_heights(key: str, rows: tuple[tuple[float, ...], ...]) -> None:
    """The heights of a per-mount table (first column): finite, >= 0 m, strictly ascending."""
    heights = [r[0] for r in rows]
    _check(all(math.isfinite(h) and h >= 0 for h in heights), f"{key}: heights >= 0 m")
    _check(heights == sorted(set(heights)), f"{key}: heights must be strictly ascending")


@dataclass(frozen=True)
class InferenceConfig:
    """How a model is sampled at run time (the Enhancer's, the node's and the CLI's defaults).

    ``threshold`` is in grey levels: output pixels at or above it become points. The exported
    model carries the defaults chosen by measurement (``radar-diffusion export --steps``).
    """

    sampler: Sampler = "fewstep_posterior"
    steps: int = 5
    threshold: float = 20.0
    bf16: bool = True
    fov_mask: bool = True
    # Models with an occupancy output: pixels with probability >= this become points.
    occupancy_threshold: float = 0.5
    # The same per radar mount, [[height m, threshold], ...] ascending in height, linear in
    # between and held beyond the ends; empty: occupancy_threshold at every mount. A
    # mount-conditioned model is surer of itself on some rigs than on others (a 64-beam LiDAR
    # taught it at 0.5 m, a 16-beam one at 1.55 m), so the probability that is best for the
    # Chamfer distance differs by mount; each entry is chosen on validation frames of its rig.
    # [[height, threshold for one radar frame, ..., threshold for a full bev.num_frames
    # buffer], ...] (every row of the same length, 3 to 1 + num_frames) makes it depend on
    # the history too: the thresholds are for frame counts evenly spaced from 1 to
    # num_frames, linear in between (three entries: linear from one frame to a full buffer;
    # 1 + num_frames: one per frame count). Aggregated frames show the network more, so it
    # is surer of itself, and the single snapshot of a node at start-up (or of a snapshot
    # dataset) needs another threshold than a full buffer.
    occupancy_threshold_by_mount: tuple[tuple[float, ...], ...] = ()
    # Models with an occupancy output publish a per-point confidence: the occupancy
    # probability of the point's pixel through this monotone table of [raw p, calibrated p]
    # rows (raw strictly ascending, calibrated non-decreasing, both in [0, 1]; linear in
    # between, held beyond the ends; empty: the raw probability). Fitted by
    # `radar-diffusion evaluate` (confidence_calibration_<label>.json) on held-out frames and
    # embedded with `radar-diffusion export --confidence-calibration`, it makes the
    # confidence read as P(a LiDAR return within confidence_radius metres (2D) of the
    # point). Models without an occupancy output publish confidence 1.0.
    confidence_calibration: tuple[tuple[float, float], ...] = ()
    confidence_radius: float = 0.25  # m: the hit radius the calibration means
    # Models with an occupancy output sampled with several steps: the occupancy is the
    # newest evaluation's (``last``), or the mean of every step's probability (``mean``: an
    # ensemble over the reverse trajectory, whose first member is the one-step answer, so a
    # step that drifts is outvoted instead of taken as it is); ``mean_ranked``: the mean's
    # ranking of the pixels with the first evaluation's values (each pixel gets the one-step
    # probability of the same rank), so extra steps choose which pixels pass a threshold but
    # not how many: thresholds fitted at one step keep their density at any step count;
    # ``quantile_ranked``: the same with the pixels ranked by the ``occupancy_steps_quantile``
    # quantile of their probabilities over the steps (nearest rank: the ceil(q n)-th smallest
    # of n; 1: the highest), so a pixel enough evaluations are sure of stays in (a mean lets
    # the later, less sure evaluations on a real rig vote isolated surfaces out and loses
    # coverage; below 1, a single evaluation's spike among many does not carry a pixel).
    occupancy_steps: Literal["last", "mean", "mean_ranked", "quantile_ranked"] = "last"
    occupancy_steps_quantile: float = 1.0
    # Test-time mirror: sample the left-right mirror of the input too and average both
    # answers (height and occupancy), for twice the network evaluations. Needs a BEV window
    # symmetric about the x axis (bev.y_range [-a, a]).
    flip_average: bool = False
    # Models with an occupancy output: publish the radar's own occupied pixels too where the
    # occupancy cut leaves them blank (at the radar's height), so the model adds to the
    # radar's detections and never drops one. The network prunes isolated returns that
    # often lie on real surfaces; keeping them costs little precision and much coverage.
    keep_radar: bool = False
    # Far from the radar the LiDAR that taught the model grows sparse (a 16-beam scan puts a
    # beam in the evaluation window only now and then at 25 m), so the model's far occupancy
    # is a smeared expectation and one threshold everywhere fills the far field with points
    # no LiDAR return is near. The threshold is multiplied by 1 + (factor - 1) * t, t rising
    # linearly from 0 at ``occupancy_far_range[0]`` to 1 at ``[1]`` m from the radar (2D,
    # pixel centres) and held beyond; the factor per mount ([[height m, factor], ...],
    # ascending, linear in between, held beyond the ends; empty: 1, no ramp). A setting's or
    # a sweep's threshold is the near one and is ramped the same way.
    occupancy_far_range: tuple[float, float] = (15.0, 30.0)
    occupancy_far_factor_by_mount: tuple[tuple[float, ...], ...] = ()
    # With keep_radar: a radar pixel at ramp position t is kept only where the model gives
    # it an occupancy of at least keep_radar_far_min * t (0: every radar pixel). Near the
    # radar every detection stays; far out, the isolated clutter the model doubts goes.
    keep_radar_far_min: float = 0.0
    # With keep_radar: > 0 publishes every pixel within this 2D distance (m) of an occupied
    # radar pixel too, at the model's height there (under the same floor): the classical
    # dilation as a base beside the occupancy cut, so a stricter cut can drop the model's far
    # structures and keep the coverage around each detection. 0: the radar's own pixels only.
    keep_radar_radius: float = 0.0
    # Models with an occupancy output: > 0 publishes a model pixel only within this 2D
    # distance (m) of an occupied pixel of the radar BEV the model saw (the whole aggregated
    # buffer), so no point lies farther than that from radar evidence; 0: off. A guarantee a
    # planner can rely on (no wall drawn metres from any detection), bought with coverage:
    # the trade per radius is measured by `radar-diffusion evaluate --evidence-radii`.
    evidence_radius: float = 0.0
    # > 0: the model file carries a second network for full buffers (``radar-diffusion
    # route``), which runs instead of this one whenever the input aggregates at least this
    # many radar frames, with its own embedded config (the same BEV, SDE, ground and kind;
    # its own input channels and operating point). Why: a network that learns the buffer's
    # channels (hits, recency) gains with a full buffer and loses single frames
    # (docs/decisions.md, "Buffer channels"), and the buffer's fill is known before each
    # call, so each frame still costs one network. 0: one network. 2 .. bev.num_frames.
    route_from_frames: int = 0
    # > 0: the routed network also runs every input from a radar at least this high (m above
    # the ground), whatever its frame count, and may itself be a file routed by frames (one
    # level: ``radar-diffusion route --from-mount``). Why: a base network can win on one rig
    # and lose on another (docs/decisions.md, "Route by mount"), and the mount, like the
    # fill, is known before each call. 0: no mount route.
    route_from_mount: float = 0.0

    @property
    def routed(self) -> bool:
        """Whether this file carries a second network (by frame count, mount or both)."""
        return bool(self.route_from_frames or self.route_from_mount)

    def routes_away(self, frames: int, mount: float) -> bool:
        """Whether an input aggregating ``frames`` radar frames from a radar ``mount`` m above
        the ground runs the file's routed network instead of this one (``route_from_*``)."""
        by_frames = 0 < self.route_from_frames <= frames
        return by_frames or 0 < self.route_from_mount <= mount

    def validate(self, path: str = "inference") -> None:
        _check(self.steps >= 1, f"{path}.steps must be >= 1, got {self.steps}")
        _check(0 < self.threshold <= 255, f"{path}.threshold must be in (0, 255]")
        _check(0 < self.occupancy_threshold < 1, f"{path}.occupancy_threshold must be in (0, 1)")
        _check(
            0 < self.occupancy_steps_quantile <= 1,
            f"{path}.occupancy_steps_quantile must be in (0, 1], got "
            f"{self.occupancy_steps_quantile}",
        )
        key = f"{path}.occupancy_threshold_by_mount"
        rows = self.occupancy_threshold_by_mount
        _check(
            len({len(r) for r in rows}) <= 1 and all(len(r) >= 2 for r in rows),
            f"{key} entries are all [height, threshold] or all [height, threshold for one "
            "frame, ..., threshold for a full buffer] of one length",
        )
        _check_mount_heights(key, rows)
        _check(all(0 < p < 1 for r in rows for p in r[1:]), f"{key}: thresholds must be in (0, 1)")
        near, far = self.occupancy_far_range
        _check(
            0 <= near < far,
            f"{path}.occupancy_far_range must be [start, end] m with 0 <= start < end, got "
            f"{list(self.occupancy_far_range)}",
        )
        key = f"{path}.occupancy_far_factor_by_mount"
        rows = self.occupancy_far_factor_by_mount
        _check(all(len(r) == 2 for r in rows), f"{key} entries are [height m, factor]")
        _check_mount_heights(key, rows)
        _check(
            all(r[1] >= 1 for r in rows),
            f"{key}: factors must be >= 1 (a factor only raises the far threshold)",
        )
        _check(
            0 <= self.keep_radar_far_min < 1,
            f"{path}.keep_radar_far_min must be in [0, 1), got {self.keep_radar_far_min}",
        )
        _check(
            0 <= self.keep_radar_radius <= 3,
            f"{path}.keep_radar_radius must be in [0, 3] m (0: the radar's own pixels), got "
            f"{self.keep_radar_radius}",
        )
        _check(
            0 <= self.evidence_radius <= 10,
            f"{path}.evidence_radius must be in [0, 10] m (0: off), got {self.evidence_radius}",
        )
        key = f"{path}.confidence_calibration"
        table = self.confidence_calibration
        _check(
            all(0 <= v <= 1 for r in table for v in r),
            f"{key}: rows are [raw p, calibrated p], both in [0, 1]",
        )
        raw, calibrated = [r[0] for r in table], [r[1] for r in table]
        _check(
            all(a < b for a, b in itertools.pairwise(raw)),
            f"{key}: raw probabilities must be strictly ascending, got {raw}",
        )
        _check(
            all(a <= b for a, b in itertools.pairwise(calibrated)),
            f"{key}: calibrated probabilities must be non-decreasing (a monotone map), got "
            f"{calibrated}",
        )
        _check(
            0 < self.confidence_radius <= 10,
            f"{path}.confidence_radius must be in (0, 10] m, got {self.confidence_radius}",
        )

    def occupancy_threshold_at(
        self, radar_height: float, frames: int | None = None, num_frames: int = 1
    ) -> float:
        """The occupancy threshold for a radar ``radar_height`` m above the ground whose input
        aggregates ``frames`` of at most ``num_frames`` radar frames (None: a full buffer)."""
        rows = self.occupancy_threshold_by_mount
        if not rows:
            return self.occupancy_threshold
        # this mount's thresholds, for frame counts evenly spaced from 1 to num_frames
        at_mount = [float(by_mount(rows, radar_height, c)) for c in range(1, len(rows[0]))]
        if len(at_mount) == 1:
            return at_mount[0]
        if frames is None or num_frames <= 1:
            return at_mount[-1]
        share = (min(max(frames, 1), num_frames) - 1) / (num_frames - 1)
        return float(np.interp(share * (len(at_mount) - 1), range(len(at_mount)), at_mount))

    def far_factor_at(self, radar_height: float) -> float:
        """The far-range threshold factor at a radar ``radar_height`` m above the ground
        (``occupancy_far_factor_by_mount``; 1 without a table)."""
        rows = self.occupancy_far_factor_by_mount
        return float(by_mount(rows, radar_height)) if rows else 1.0


# Keys older model files carry that no longer exist, with the one value that still means
# what the code does (e.g. a test-time ensemble of one sample: none).
RETIRED_KEYS: dict[tuple[str, str], Any] = {("inference", "ensemble"): 1}


def _without_retired(data: dict[str, Any]) -> dict[str, Any]:
    """``data`` without the retired keys; ConfigError if one has another value."""
    if not isinstance(data, dict):
        return data
    out = dict(data)
    for (section, key), value in RETIRED_KEYS.items():
        part = out.get(section)
        if isinstance(part, dict) and key in part:
            if part[key] != value:
                raise ConfigError(
                    f"{section}.{key}: {part[key]!r} is no longer supported (only {value!r})"
                )
            out[section] = {k: v for k, v in part.items() if k != key}
    return out


@dataclass(frozen=True)
class Config:
    """The whole configuration. Sections mirror the YAML files in ``config/``."""

    bev: BEVConfig = field(default_factory=BEVConfig)
    ground: GroundConfig = field(default_factory=GroundConfig)
    sde: SDEConfig = field(default_factory=SDEConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    loss: LossConfig = field(default_factory=LossConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    inference: InferenceConfig = field(default_factory=InferenceConfig)

    def validate(self) -> None:
        for f in dataclasses.fields(self):
            getattr(self, f.name).validate(f.name)
        if self.model.kind == "diffusion":  # the operating point the model file carries
            try:
                check_steps(self.inference.sampler, self.inference.steps, self.sde.T)
            except ConfigError as exc:
                raise ConfigError(f"inference.steps / inference.sampler: {exc}") from None
        _check(
            "mount" not in self.model.input_channels or self.bev.z_reference == "ground",
            "model.input_channels 'mount' needs bev.z_reference 'ground' (a known mount)",
        )
        _check(
            not self.inference.flip_average or self.bev.y_range[0] == -self.bev.y_range[1],
            f"inference.flip_average needs bev.y_range symmetric about 0, got {self.bev.y_range}",
        )
        _check(
            not self.inference.keep_radar or self.model.has_occupancy,
            "inference.keep_radar needs an occupancy output (model.occupancy_head)",
        )
        _check(
            not self.inference.keep_radar_far_min or self.inference.keep_radar,
            "inference.keep_radar_far_min needs inference.keep_radar",
        )
        _check(
            not self.inference.keep_radar_radius or self.inference.keep_radar,
            "inference.keep_radar_radius needs inference.keep_radar",
        )
        _check(
            not self.inference.occupancy_far_factor_by_mount or self.model.has_occupancy,
            "inference.occupancy_far_factor_by_mount needs an occupancy output "
            "(model.occupancy_head)",
        )
        _check(
            not self.inference.evidence_radius or self.model.has_occupancy,
            "inference.evidence_radius needs an occupancy output (model.occupancy_head)",
        )
        _check(
            self.loss.occupancy_precision_weight == 0 or self.model.has_occupancy,
            "loss.occupancy_precision_weight needs an occupancy output (model.occupancy_head)",
        )
        route = self.inference.route_from_frames
        _check(
            route == 0 or 2 <= route <= self.bev.num_frames,
            f"inference.route_from_frames must be 0 or in 2..bev.num_frames = "
            f"{self.bev.num_frames}, got {route}",
        )
        mount = self.inference.route_from_mount
        _check(
            math.isfinite(mount) and mount >= 0,
            f"inference.route_from_mount must be >= 0 m (0: no mount route), got {mount}",
        )
        rows = self.inference.occupancy_threshold_by_mount
        _check(
            not rows or len(rows[0]) <= 1 + max(2, self.bev.num_frames),
            f"inference.occupancy_threshold_by_mount rows have {len(rows[0]) - 1 if rows else 0} "
            f"thresholds, more than the {self.bev.num_frames} frame counts of bev.num_frames",
        )
        multiple = self.model.multiple
        if self.train.crop is not None:
            _check(
                self.train.crop % multiple == 0,
                f"train.crop {self.train.crop} must be a multiple of "
                f"2**depth * model.stem_stride = {multiple}",
            )

    @classmethod
    def from_dict(cls, data: dict[str, Any] | None) -> Config:
        cfg = build_dataclass(cls, _without_retired(data or {}))
        cfg.validate()
        return cfg

    def to_dict(self) -> dict[str, Any]:
        return to_plain(dataclasses.asdict(self))

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> Config:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ConfigError(f"embedded config is not valid JSON: {exc}") from exc
        return cls.from_dict(data)

    def replace(self, **sections: Any) -> Config:
        cfg = dataclasses.replace(self, **sections)
        cfg.validate()
        return cfg

    def without_route(self) -> Config:
        """This config as one network's: no ``inference.route_from_*``. A route belongs
        to a model file that carries the second network (``radar-diffusion route``), not to a
        network's graph or operating point."""
        inference = dataclasses.replace(self.inference, route_from_frames=0, route_from_mount=0.0)
        return dataclasses.replace(self, inference=inference)
