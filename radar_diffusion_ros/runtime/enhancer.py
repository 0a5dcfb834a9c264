"""The Enhancer: the whole method as one facade, free of ROS and file formats.

``enhance`` reads like the paper's inference path: move the last frames into the newest radar
frame, rasterise them into the BEV ``mu``, run the reverse SDE from ``mu + lambda z`` with the
chosen number of steps, and turn the generated BEV back into 3D points. The node, the bag
tools and the CLI all call this class as it is.

A model file may hold several networks and the table of which runs for which buffer fill
and mount (:mod:`runtime.network_table`); the Enhancer builds one Enhancer per network and
hands each call to the one the table picks (:meth:`Enhancer.select`), before any backend
runs.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from radar_diffusion_ros.config import BEVConfig, Config, InferenceConfig, check_steps
from radar_diffusion_ros.core.attributes import attribute_images
from radar_diffusion_ros.core.bev import (
    ATTRIBUTE_CHANNELS,
    POINT_CHANNELS,
    decode,
    fov_image_mask,
    rasterise,
)
from radar_diffusion_ros.core.confidence import calibrate
from radar_diffusion_ros.core.generate import (
    compose_bev,
    evidence_mask,
    generate,
    keep_mask,
    operating_point,
)
from radar_diffusion_ros.core.sde import MeanRevertingSDE
from radar_diffusion_ros.errors import ConfigError, InputError, ModelError
from radar_diffusion_ros.runtime.export import LoadedModel, load_model
from radar_diffusion_ros.runtime.network_table import NetworkRoute, select, table_text
from radar_diffusion_ros.runtime.pipeline import radar_input_points

__all__ = [
    "BASELINE_MODEL_NAME",
    "DEFAULT_MODEL_NAME",
    "SIM_MODEL_NAME",
    "EnhancedFrame",
    "Enhancer",
    "SamplingSettings",
    "check_occupancy_threshold_scale",
    "default_model_path",
]

# The default: trained on real radar (Astyx HiRes2019, CC BY-NC-SA 4.0, models/README.md)
# beside low-mount simulated clips, with the radar's mount and the number of aggregated
# frames as inputs (models/README.md).
DEFAULT_MODEL_NAME = "radar_diffusion_astyx_fast.ts"
SIM_MODEL_NAME = "radar_diffusion_tiny.ts"  # the simulator-only model
BASELINE_MODEL_NAME = "radarhd_tiny.ts"  # the RadarHD-style one-pass baseline


def default_model_path(name: str = DEFAULT_MODEL_NAME) -> Path:
    """A shipped model (default: ours): the installed share folder when ROS knows the
    package, else the source tree's ``models/`` (a checkout, an editable install), else the
    share folder a plain ``pip install .`` writes under the environment's prefix."""
    try:
        from ament_index_python.packages import get_package_share_directory

        share = Path(get_package_share_directory("radar_diffusion_ros")) / "models"
        if (share / name).is_file():
            return share / name
    except Exception:  # not installed as a ROS package, or no ament_index: use the tree
        pass
    tree = Path(__file__).resolve().parents[2] / "models" / name
    pip = Path(sys.prefix) / "share" / "radar_diffusion_ros" / "models" / name
    return pip if not tree.is_file() and pip.is_file() else tree


def resolve_device(device: str) -> torch.device:
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if device.startswith("cuda") and not torch.cuda.is_available():
        raise ModelError(f"device {device!r} requested but CUDA is not available here")
    try:
        return torch.device(device)
    except RuntimeError as exc:
        raise ModelError(f"unknown device {device!r}: use auto, cpu or cuda[:N]") from exc


@dataclass(frozen=True)
class SamplingSettings:
    """How one call samples: overrides of the model's operating point (its embedded
    ``inference``): reverse-SDE steps, noise seed, output grey threshold, occupancy
    probability threshold, evidence radius (m, ``inference.evidence_radius``; 0: off), and
    a factor on the occupancy threshold in force (``occupancy_threshold_scale``: above 1
    fewer, surer points, below 1 more coverage; the model's per-mount, per-history table
    keeps its shape, which one fixed threshold would not).
    ``None`` is the one spelling of "the model's own" (for the occupancy threshold: the
    model's for the frame's mount and history, ``inference.occupancy_threshold_at``);
    ``Enhancer.checked`` resolves it. Passed per call (``Enhancer.enhance(...,
    settings=...)``) or swapped whole, never edited in place."""

    steps: int | None = None
    seed: int = 0
    threshold: float | None = None
    occupancy_threshold: float | None = None
    evidence_radius: float | None = None
    occupancy_threshold_scale: float = 1.0


#: The largest occupancy threshold scale: beyond it nearly every threshold is capped at
#: MAX_OCCUPANCY_THRESHOLD and the model publishes almost nothing but the radar's pixels.
MAX_OCCUPANCY_THRESHOLD_SCALE = 10.0
MAX_OCCUPANCY_THRESHOLD = 0.999


def check_occupancy_threshold_scale(scale: float) -> float:
    """``scale`` as a float; InputError outside (0, MAX_OCCUPANCY_THRESHOLD_SCALE] (NaN too):
    the one bound of the node's parameter, ``enhance``'s flag and ``evaluate``'s sweeps."""
    if not 0 < float(scale) <= MAX_OCCUPANCY_THRESHOLD_SCALE:  # also rejects NaN
        raise InputError(
            "occupancy threshold scale multiplies the threshold in force and must be in "
            f"(0, {MAX_OCCUPANCY_THRESHOLD_SCALE:g}], got {scale} (1: as is)"
        )
    return float(scale)


@dataclass
class EnhancedFrame:
    """Result of one enhancement, everything in the newest radar frame.

    ``points`` keeps the View-of-Delft layout of the ``enhance`` command's .bin files;
    ``confidence`` is aligned with it row by row: the calibrated occupancy probability of
    each point's pixel through ``inference.confidence_calibration`` (with a fitted table:
    P(a LiDAR return within ``inference.confidence_radius`` m in 2D)), 1.0 for models
    without an occupancy output.
    :meth:`with_confidence` is both side by side, the published message's layout."""

    points: np.ndarray  # (K, 4) float32 x, y, z, value (grey / 255, the height code)
    confidence: np.ndarray  # (K,) float32 in [0, 1], aligned with points
    radar_bev: np.ndarray  # (H, W) uint8 input
    bev: np.ndarray  # (H, W) uint8 output
    bev_float: np.ndarray  # (H, W) float32 output in [0, 1], before rounding and threshold
    timings: dict[str, float] = field(default_factory=dict)  # seconds per stage
    # Models with an occupancy output: the generated heights before the occupancy cut, and
    # the occupancy probability (both (H, W) float32), to decode at other thresholds.
    height: np.ndarray | None = None
    occupancy: np.ndarray | None = None
    network: int = 0  # which network of the model file ran (its table, Enhancer.select)

    def with_confidence(self) -> np.ndarray:
        """(K, 5) float32 x, y, z, value, confidence: ``topics.ENHANCED_FIELDS``, what the
        node and ``enhance-bag`` publish."""
        return np.column_stack([self.points, self.confidence]).astype(np.float32, copy=False)


class _Setting:
    """One field of ``Enhancer.settings`` as an attribute; assigning swaps in a new, checked
    settings object (the old one is never edited)."""

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, obj: Any, objtype: type | None = None) -> Any:
        return self if obj is None else getattr(obj.settings, self.name)

    def __set__(self, obj: Any, value: Any) -> None:
        obj._settings = obj.with_settings(**{self.name: value})  # checked there


class Enhancer:
    """Radar frames with poses -> dense LiDAR-like 3D points.

    ``backend``: the runtime of the network (:func:`backends.open_network`): ``torchscript``
    (the loaded module, the default here), ``auto`` (the fastest correct one installed,
    what :meth:`from_file` uses) or a backend name; ``threads`` its thread count.
    ``self_check``: compare the backend with fp32 at load (:func:`backends.self_check`; off
    only where a variant is measured as it is, as in ``benchmark``).
    ``backend_name`` says what runs, ``backend_why`` why (the CPU's native precisions, the
    load-time self-check), ``backend_warning`` why the wanted backend did not run, if so.
    """

    def __init__(
        self,
        model: LoadedModel,
        device: str = "cpu",
        steps: int | None = None,
        seed: int = 0,
        threshold: float | None = None,
        sampler: str | None = None,
        occupancy_threshold: float | None = None,
        backend: str = "torchscript",
        threads: int | None = None,
        self_check: bool = True,
        evidence_radius: float | None = None,
        occupancy_threshold_scale: float = 1.0,
    ) -> None:
        from radar_diffusion_ros.runtime.backends import open_network

        self.model = model
        self.config: Config = model.config
        self.device = resolve_device(device)
        model = dataclasses.replace(model, module=model.module.to(self.device))
        choice = open_network(model, backend, threads, self.device.type, check=self_check)
        self.net, self.backend_name = choice.net, choice.name
        self.backend_why, self.backend_warning = choice.why, choice.warning
        self.sde = (
            MeanRevertingSDE(self.config.sde).to(self.device)
            if self.config.model.kind == "diffusion"
            else None
        )
        inf = self.config.inference
        self.sampler = sampler or inf.sampler
        self._fov = (
            torch.from_numpy(fov_image_mask(self.config.bev)).float().to(self.device)[None, None]
            if inf.fov_mask
            else None
        )
        self._settings = self.checked(
            SamplingSettings(
                steps,
                seed,
                threshold,
                occupancy_threshold,
                evidence_radius,
                occupancy_threshold_scale,
            )
        )
        # A file of several networks: one Enhancer per network (the same runtime, threads
        # and self-check; this one's sampler, so a call's settings mean the same on all)
        # and the flat table that picks one per call.
        self.table = model.table
        self.networks: tuple[Enhancer, ...] = (self,)
        if model.networks[1:]:
            plain = dataclasses.replace(model, networks=(), table=())
            others = tuple(
                Enhancer(m, device=str(self.device), sampler=self.sampler, backend=backend,
                         threads=threads, self_check=self_check)
                for m in model.networks[1:]
            )  # fmt: skip
            self.model = plain
            self.networks = (self, *others)
        self._selected: dict[tuple[int, float], NetworkRoute] = {}

    @classmethod
    def from_file(
        cls,
        path: str | Path | None = None,
        device: str = "cpu",
        backend: str = "auto",
        **kwargs: Any,
    ) -> Enhancer:
        """Load an exported model (default: the shipped one) and build an Enhancer, on the
        fastest correct backend installed unless ``backend`` says otherwise."""
        dev = resolve_device(device)
        model = load_model(path or default_model_path(), device=dev)
        return cls(model, device=str(dev), backend=backend, **kwargs)

    def pick(
        self, frames: int | None = None, radar_height: float | None = None
    ) -> tuple[Enhancer, int | None]:
        """``(network, frames it is fed)`` for an input aggregating ``frames`` radar frames
        (None: a full buffer) from a radar ``radar_height`` m above the ground (None: the
        model's default mount): one lookup in the file's table, remembered (a node's mount
        never changes); a row that feeds the newest frame alone gives 1, any other the
        ``frames`` asked for (the network checks them). A file of one network gives this one."""
        if not self.table:
            return self, frames
        n = self.num_frames if frames is None else max(1, min(int(frames), self.num_frames))
        key = (n, self.config.bev.mount(radar_height))
        if (row := self._selected.get(key)) is None:
            row = self._selected[key] = select(self.table, *key)
        return self.networks[row.network], 1 if row.newest else frames

    def select(self, frames: int | None = None, radar_height: float | None = None) -> Enhancer:
        """The Enhancer of the network that runs such an input (:meth:`pick`)."""
        return self.pick(frames, radar_height)[0]

    def network_index(self, frames: int | None = None, radar_height: float | None = None) -> int:
        """Which network of the file :meth:`select` picks (0: the outer one)."""
        return self.networks.index(self.select(frames, radar_height))

    def route_text(self) -> str:
        """Which network runs for which input, in words (the node's diagnostics)."""
        return table_text(self.table) if self.table else "one network"

    @property
    def max_steps(self) -> int:
        """Largest valid ``steps`` (T); a one-pass baseline has exactly one step."""
        return self.config.sde.T if self.sde is not None else 1

    def checked(self, settings: SamplingSettings) -> SamplingSettings:
        """``settings`` resolved and checked: ``None`` for steps or threshold is the model's
        own (``inference`` of the model file, its operating point); InputError if this model
        cannot sample with them."""
        inf = self.config.inference
        steps = inf.steps if settings.steps is None else settings.steps
        if isinstance(steps, np.integer):
            steps = int(steps)
        try:
            if self.sde is None:  # the one-pass baseline
                if steps != 1:
                    raise ConfigError(f"sampling steps must be 1 for a one-pass model, got {steps}")
            else:
                check_steps(self.sampler, steps, self.max_steps)
        except ConfigError as exc:
            raise InputError(str(exc)) from None
        threshold = inf.threshold if settings.threshold is None else settings.threshold
        if not 0 < float(threshold) <= 255:
            raise InputError(
                f"threshold is in grey levels and must be in (0, 255], got {threshold}"
            )
        occ = settings.occupancy_threshold
        if occ is not None and not 0 < float(occ) < 1:
            raise InputError(f"occupancy threshold is a probability in (0, 1), got {occ}")
        scale = check_occupancy_threshold_scale(settings.occupancy_threshold_scale)
        if scale != 1.0 and not self.config.model.has_occupancy:
            raise InputError(
                "occupancy threshold scale needs a model with an occupancy output "
                f"({self.config.model.kind} model without one)"
            )
        radius = settings.evidence_radius
        if radius is not None:  # the config's own checks: its bound, an occupancy output
            inf = dataclasses.replace(inf, evidence_radius=float(radius))
            try:
                dataclasses.replace(self.config, inference=inf).validate()
            except ConfigError as exc:
                raise InputError(str(exc)) from None
        return dataclasses.replace(
            settings,
            steps=steps,
            seed=int(settings.seed),
            threshold=float(threshold),
            occupancy_threshold=None if occ is None else float(occ),
            evidence_radius=None if radius is None else float(radius),
            occupancy_threshold_scale=scale,
        )

    def inference_for(self, settings: SamplingSettings | None = None) -> InferenceConfig:
        """The model's ``inference`` with the decode overrides of ``settings`` (default:
        ``self.settings``) that live there (the evidence radius)."""
        s = settings or self._settings
        inf = self.config.inference
        if s.evidence_radius is None or s.evidence_radius == inf.evidence_radius:
            return inf
        return dataclasses.replace(inf, evidence_radius=s.evidence_radius)

    def occupancy_threshold_for(
        self,
        radar_height: float | None = None,
        settings: SamplingSettings | None = None,
        frames: int | None = None,
    ) -> float:
        """The occupancy threshold a frame from a radar ``radar_height`` m above the ground,
        aggregating ``frames`` radar frames, is decoded at: the settings' own, else the
        model's for that mount and history (None: the model's default mount; a full
        ``num_frames`` buffer); either times the settings' scale, at most
        MAX_OCCUPANCY_THRESHOLD."""
        s = settings or self._settings
        if s.occupancy_threshold is not None:
            p = s.occupancy_threshold
        elif (route := self.pick(frames, radar_height))[0] is not self:
            return route[0].occupancy_threshold_for(radar_height, s, route[1])  # scaled there
        else:
            frames = route[1]
            h = self.config.bev.mount(radar_height)
            p = self.config.inference.occupancy_threshold_at(h, frames, self.num_frames)
        return min(p * s.occupancy_threshold_scale, MAX_OCCUPANCY_THRESHOLD)

    def operating_point_for(
        self,
        radar_height: float | None = None,
        frames: int | None = None,
        threshold: float | None = None,
        inference: InferenceConfig | None = None,
    ) -> tuple[float | np.ndarray, float | np.ndarray]:
        """``(threshold, radar floor)`` a frame from a radar ``radar_height`` m above the
        ground, aggregating ``frames`` radar frames, is composed at (:func:`compose_bev`):
        the near threshold (``threshold``, default :meth:`occupancy_threshold_for`) raised
        with range by the mount's far factor, and the occupancy a kept radar pixel needs;
        scalars or (H, W) images (``core.generate.operating_point``). ``inference``: another
        operating point than the model's (evaluate's sweeps)."""
        route, frames = self.pick(frames, radar_height)
        if route is not self:
            return route.operating_point_for(radar_height, frames, threshold, inference)
        inf = self.config.inference if inference is None else inference
        if threshold is None:
            threshold = self.occupancy_threshold_for(radar_height, None, frames)
        mount = self.config.bev.mount(radar_height)
        return operating_point(inf, self.config.bev, threshold, mount)

    @property
    def settings(self) -> SamplingSettings:
        """The sampling settings calls use unless they pass their own (immutable; assigning
        swaps the whole object, so a concurrent call sees the old or the new one)."""
        return self._settings

    @settings.setter
    def settings(self, value: SamplingSettings) -> None:
        self._settings = self.checked(value)

    def with_settings(self, **changes: Any) -> SamplingSettings:
        """The current settings with ``changes``, checked: for one call's ``settings=``."""
        return self.checked(dataclasses.replace(self._settings, **changes))

    # The single settings as attributes: each assignment swaps in a new settings object.
    steps = _Setting()
    seed = _Setting()
    threshold = _Setting()
    occupancy_threshold = _Setting()  # probability a pixel needs (models with occupancy)
    evidence_radius = _Setting()  # m from the radar's pixels a model pixel may lie; 0: off
    occupancy_threshold_scale = _Setting()  # factor on the threshold in force; 1: as is

    @property
    def num_frames(self) -> int:
        return self.config.bev.num_frames

    @property
    def input_channels(self) -> tuple[str, ...]:
        """The input channels any of the model's networks reads (``model.input_channels``)."""
        names = (n for e in self.networks for n in e.config.model.input_channels)
        return tuple(dict.fromkeys(names))

    @property
    def uses_attributes(self) -> bool:
        """Whether a network takes the radar points' RCS/Doppler (``rcs``/``doppler``
        input channels): only then are their images made."""
        return any(n in ATTRIBUTE_CHANNELS for n in self.input_channels)

    @property
    def uses_point_images(self) -> bool:
        """Whether this network takes any image of the aggregated points
        (``core.bev.POINT_CHANNELS``: RCS, Doppler, hits, recency)."""
        return any(n in POINT_CHANNELS for n in self.config.model.input_channels)

    def _point_images(self, points: np.ndarray, bev_cfg: BEVConfig) -> np.ndarray:
        """(len(POINT_CHANNELS), H, W) uint8 images of ``points`` (``attribute_images`` x
        255), only the rows the network reads made (the others stay 0, unread): this is on
        the node's latency path, and the RCS ranks and the Doppler images cost far more
        than the buffer's own."""
        used = tuple(n for n in POINT_CHANNELS if n in self.config.model.input_channels)
        out = np.zeros((len(POINT_CHANNELS), bev_cfg.height, bev_cfg.width), np.uint8)
        for name, image in zip(used, attribute_images(points, bev_cfg, used), strict=True):
            out[POINT_CHANNELS.index(name)] = np.rint(image * 255.0)
        return out

    def warm_up(self, runs: int = 2) -> None:
        """A few inferences on a dummy cloud: TorchScript optimises its graph during the first
        calls, which would otherwise show up as seconds of latency on the first real frames.
        Outputs do not depend on it (each call reseeds its generator)."""
        cfg = self.config.bev
        x = np.linspace(cfg.x_range[0] + 1.0, cfg.x_range[1] - 1.0, 64, dtype=np.float32)
        cloud = np.stack([x, np.zeros_like(x), np.zeros_like(x)], axis=1)
        for _ in range(max(runs, 0)):
            self.enhance([cloud], [np.eye(4)])
        for other in self.networks[1:]:
            other.warm_up(runs)

    def predict(
        self,
        mu: np.ndarray,
        settings: SamplingSettings | None = None,
        radar_height: float | None = None,
        frames: int | None = None,
        attributes: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """(H, W) uint8 radar BEV -> ``(height, occupancy)`` (H, W) float32 maps before the
        occupancy cut (occupancy None for models without one), blank outside the FOV, with
        this call's ``settings`` (default: ``self.settings``); ``radar_height``,
        ``frames`` and ``attributes`` as for :meth:`enhance_bev` (a routed model: the
        network for ``frames``, whose channels ``attributes`` must hold)."""
        s = settings or self._settings
        route, frames = self.pick(frames, radar_height)
        if route is not self:
            return route.predict(mu, s, radar_height, frames, attributes)
        x = torch.from_numpy(np.ascontiguousarray(mu)).float().div_(255.0)[None, None]
        attrs = None
        if attributes is not None and self.uses_point_images:
            attrs = torch.from_numpy(np.ascontiguousarray(attributes)).float().div_(255.0)[None]
            attrs = attrs.to(self.device)
        gen = torch.Generator(device=self.device).manual_seed(s.seed)
        height, occ = generate(
            self.net,
            self.sde,
            self.config,
            x.to(self.device),
            s.steps,
            gen,
            self.sampler,
            self._fov,
            radar_height=radar_height,
            frames=frames,
            attributes=attrs,
            # The outer autocast only matters for the TorchScript module; other backends set
            # their own precision (chosen from the CPU, backends.choose_backend).
            bf16=self.backend_name == "torchscript-bf16",
        )
        return height[0, 0].cpu().numpy(), None if occ is None else occ[0, 0].cpu().numpy()

    def compose(
        self,
        height: np.ndarray,
        occupancy: np.ndarray | None,
        threshold: float | None = None,
        radar: np.ndarray | None = None,
        radar_height: float | None = None,
        inference: InferenceConfig | None = None,
        frames: int | None = None,
    ) -> np.ndarray:
        """Output BEV in [0, 1]: ``height`` where the occupancy reaches ``threshold`` (default
        ``occupancy_threshold``; raised with range as ``inference.occupancy_far_*`` says for
        the mount ``radar_height``, None: the model's default); ``height`` itself for models
        without occupancy. With ``inference.keep_radar``, ``radar`` (the (H, W) uint8 radar
        BEV the model saw) adds its occupied pixels that the cut left blank (with
        ``keep_radar_radius`` every pixel that near them), far out only those the model does
        not doubt (``keep_radar_far_min``, :func:`compose_bev`); with
        ``inference.evidence_radius`` the model's pixels farther than that from any of its
        occupied pixels are left out (without ``radar``: InputError).
        ``inference``: another operating point than the model's (evaluate's sweeps);
        ``frames``: the radar frames the input aggregated (a routed model composes at the
        operating point of the network that made ``height``; None: a full buffer)."""
        route, frames = self.pick(frames, radar_height)
        if route is not self:
            return route.compose(
                height, occupancy, threshold, radar, radar_height, inference, frames
            )
        inf = self.config.inference if inference is None else inference
        thr, floor = self.operating_point_for(radar_height, frames, threshold, inf)
        keep = near = around = None
        if radar is not None and inf.keep_radar:
            keep = np.asarray(radar, dtype=np.float32) / 255.0
            around = keep_mask(inf, self.config.bev, radar)
        if inf.evidence_radius and occupancy is not None:
            if radar is None:
                raise InputError("inference.evidence_radius needs the radar BEV the model saw")
            near = evidence_mask(inf, self.config.bev, radar)
        return compose_bev(height, occupancy, thr, keep, floor, near, around)

    def enhance_bev(
        self,
        mu: np.ndarray,
        settings: SamplingSettings | None = None,
        radar_height: float | None = None,
        frames: int | None = None,
        attributes: np.ndarray | None = None,
    ) -> np.ndarray:
        """(H, W) uint8 radar BEV -> (H, W) float32 enhanced BEV in [0, 1] (``radar_height``:
        the mount, for models with a ``mount`` channel; None: the model's default;
        ``frames``: the radar frames the BEV aggregates; None: a full buffer;
        ``attributes``: (4, H, W) uint8 images of its points (``core.bev.POINT_CHANNELS``),
        ``runtime.pipeline.radar_inputs``; None: unknown)."""
        s = settings or self._settings
        route, frames = self.pick(frames, radar_height)
        if route is not self:
            return route.enhance_bev(mu, s, radar_height, frames, attributes)
        height, occupancy = self.predict(mu, s, radar_height, frames, attributes)
        thr = self.occupancy_threshold_for(radar_height, s, frames)
        return self.compose(height, occupancy, thr, mu, radar_height, self.inference_for(s), frames)

    def decode_with_confidence(
        self, out: np.ndarray, occupancy: np.ndarray | None, bev_cfg: BEVConfig, threshold: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """``decode`` of the output BEV ``out`` at the grey ``threshold``: (K, 4) points and
        their (K,) confidence, the occupancy of each point's pixel through the model's
        ``inference.confidence_calibration`` (1.0 everywhere without an occupancy output)."""
        if occupancy is None:
            points = decode(out, bev_cfg, threshold=threshold)
            return points, np.ones(len(points), np.float32)
        both = decode(out, bev_cfg, threshold=threshold, extra=occupancy)
        table = self.config.inference.confidence_calibration
        return np.ascontiguousarray(both[:, :4]), calibrate(both[:, 4], table)

    def bev_geometry(self, radar_height: float | None = None) -> BEVConfig:
        """The model's BEV window in the radar frame for a radar ``radar_height`` m above the
        ground (ground-referenced models; None: the model's default mount). Models with a
        radar-frame window ignore the height."""
        return self.config.bev.in_radar_frame(radar_height)

    def enhance(
        self,
        clouds: Sequence[np.ndarray],
        poses: Sequence[np.ndarray],
        radar_height: float | None = None,
        settings: SamplingSettings | None = None,
    ) -> EnhancedFrame:
        """Enhance the newest frame of ``clouds`` (each in its own radar frame, oldest first)
        given their world poses; only the last ``num_frames`` are used. A cloud is (N, 3)
        x, y, z, or (N, >= 6) in the View-of-Delft layout x, y, z, RCS, v_r, v_r_compensated
        (NaN: unknown), whose RCS and Doppler models with those input channels read.
        ``radar_height``: the radar's height above the ground, for ground-referenced models.
        ``settings``: this call's sampling settings (default: ``self.settings``, read once)."""
        s = settings or self._settings
        if len(clouds) == 0:
            raise InputError("enhance: no radar frame given")
        for i, c in enumerate(clouds):
            if c.ndim != 2 or c.shape[1] < 3:
                raise InputError(f"enhance: cloud {i} has shape {c.shape}, expected (N, >=3)")
        frames = min(len(clouds), self.num_frames)
        # the network of the file the table picks, fed what its row says
        route, frames = self.pick(frames, radar_height)
        clouds, poses = list(clouds)[-frames:], list(poses)[-frames:]
        if route is not self:
            out = route.enhance(clouds, poses, radar_height, s)
            return dataclasses.replace(out, network=self.networks.index(route))
        try:
            bev_cfg = self.bev_geometry(radar_height)
        except ConfigError as exc:
            raise InputError(f"enhance: {exc}") from None
        t0 = time.perf_counter()
        pts = radar_input_points(clouds, poses, bev_cfg, attributes=self.uses_attributes)
        t1 = time.perf_counter()
        mu = rasterise(pts, bev_cfg)
        attrs = None
        if self.uses_point_images:
            attrs = self._point_images(pts, bev_cfg)
        t2 = time.perf_counter()
        height, occupancy = self.predict(mu, s, radar_height, frames, attrs)
        thr = self.occupancy_threshold_for(radar_height, s, frames)
        out = self.compose(height, occupancy, thr, mu, radar_height, self.inference_for(s), frames)
        t3 = time.perf_counter()
        points, confidence = self.decode_with_confidence(out, occupancy, bev_cfg, s.threshold)
        bev = np.rint(out * 255.0).astype(np.uint8)
        t4 = time.perf_counter()
        timings = {"aggregate": t1 - t0, "rasterise": t2 - t1, "sample": t3 - t2, "decode": t4 - t3}
        return EnhancedFrame(
            points=points,
            confidence=confidence,
            radar_bev=mu,
            bev=bev,
            bev_float=out,
            timings=timings,
            height=None if occupancy is None else height,
            occupancy=occupancy,
        )
