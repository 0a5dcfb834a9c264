"""U-Nets of the method (notes section 4) and of the RadarHD baseline (section 6).

Both networks are built from one encoder-decoder (:class:`UNetBackbone`): residual blocks
(GroupNorm, SiLU, 3x3 conv) with optional FiLM (scale-shift) from a time embedding, stride-2
conv downsampling, nearest upsampling + conv, one skip per level, optional linear attention
at the two lowest-resolution levels and in the middle. Inputs of any size are reflect-padded
to a multiple of ``2**depth`` and the output is cropped back, so a 100 x 75 crop and a
256 x 256 BEV go through the same weights.

Everything here is TorchScript-compatible (``torch.jit.script``), works with channels_last
inputs and under ``torch.autocast("cpu", dtype=torch.bfloat16)``.
"""

from __future__ import annotations

import math
from typing import Any

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from radar_diffusion_ros.config import ModelConfig
from radar_diffusion_ros.errors import ConfigError

__all__ = [
    "ConditionalUNet",
    "RadarHDUNet",
    "UNetBackbone",
    "build_network",
    "count_parameters",
    "pad_to_multiple",
]

# What the classical prior adds to the occupancy logit inside its dilation
# (``occupancy_base``): from the prior's -3 to 0, probability 1/2.
_OCCUPANCY_BASE_GAIN = 3.0

# Occupancy prior of the RadarHD logit at init: LiDAR BEVs are ~5 % occupied, so starting at
# p = sigmoid(-3) ~ 0.05 avoids a first phase spent only on learning the class balance.
_OCCUPANCY_PRIOR_LOGIT = -3.0


def _groups(channels: int) -> int:
    """GroupNorm groups: about 4 channels per group, at most 32 groups, dividing evenly."""
    g = max(1, min(32, channels // 4))
    while channels % g:
        g -= 1
    return g


def pad_to_multiple(x: Tensor, multiple: int) -> Tensor:
    """Pad the bottom/right edges of (B, C, H, W) up to multiples of ``multiple``.

    Reflect padding keeps edge statistics natural; it needs pad < size, so tiny inputs fall
    back to replicate padding.
    """
    h = x.shape[-2]
    w = x.shape[-1]
    ph = (multiple - h % multiple) % multiple
    pw = (multiple - w % multiple) % multiple
    if ph == 0 and pw == 0:
        return x
    mode = "reflect" if ph < h and pw < w else "replicate"
    return F.pad(x, [0, pw, 0, ph], mode=mode)


class SinusoidalEmbedding(nn.Module):
    """Transformer-style sinusoidal features of a (B,) time index (int or float)."""

    def __init__(self, dim: int) -> None:
        super().__init__()
        half = dim // 2
        freqs = torch.exp(-math.log(10000.0) * torch.arange(half, dtype=torch.float32) / half)
        self.register_buffer("freqs", freqs, persistent=False)
        self.dim = dim

    def forward(self, t: Tensor) -> Tensor:
        args = t.float().reshape(-1, 1) * self.freqs.reshape(1, -1)
        emb = torch.cat([torch.sin(args), torch.cos(args)], dim=1)
        if emb.shape[1] < self.dim:  # odd dim
            emb = F.pad(emb, [0, self.dim - emb.shape[1]])
        return emb


class ResBlock(nn.Module):
    """Pre-activation residual block; ``emb_dim > 0`` adds FiLM from the embedding."""

    def __init__(self, in_ch: int, out_ch: int, emb_dim: int = 0, dropout: float = 0.0) -> None:
        super().__init__()
        self.norm1 = nn.GroupNorm(_groups(in_ch), in_ch)
        self.conv1 = nn.Conv2d(in_ch, out_ch, 3, padding=1)
        self.film = nn.Linear(emb_dim, 2 * out_ch) if emb_dim > 0 else None
        self.norm2 = nn.GroupNorm(_groups(out_ch), out_ch)
        self.dropout = nn.Dropout(dropout)
        self.conv2 = nn.Conv2d(out_ch, out_ch, 3, padding=1)
        self.skip = nn.Conv2d(in_ch, out_ch, 1) if in_ch != out_ch else nn.Identity()

    def forward(self, x: Tensor, emb: Tensor | None) -> Tensor:
        h = self.conv1(F.silu(self.norm1(x)))
        h = self.norm2(h)
        film = self.film
        if film is not None and emb is not None:
            scale, shift = film(F.silu(emb)).unsqueeze(-1).unsqueeze(-1).chunk(2, dim=1)
            h = h * (1.0 + scale) + shift
        h = self.conv2(self.dropout(F.silu(h)))
        return self.skip(x) + h


class LinearAttention(nn.Module):
    """Residual linear attention (softmax over channels for q, over positions for k).

    Cost is linear in the number of pixels, so global context is affordable at 32 x 32.
    """

    def __init__(self, channels: int, heads: int = 4, dim_head: int = 32) -> None:
        super().__init__()
        self.heads = heads
        self.dim_head = dim_head
        self.scale = dim_head**-0.5
        hidden = heads * dim_head
        self.norm = nn.GroupNorm(1, channels)
        self.qkv = nn.Conv2d(channels, 3 * hidden, 1, bias=False)
        self.out = nn.Sequential(nn.Conv2d(hidden, channels, 1), nn.GroupNorm(1, channels))

    def forward(self, x: Tensor) -> Tensor:
        b = x.shape[0]
        h = x.shape[2]
        w = x.shape[3]
        qkv = self.qkv(self.norm(x)).reshape(b, 3, self.heads, self.dim_head, h * w)
        q = qkv[:, 0].softmax(dim=-2) * self.scale
        k = qkv[:, 1].softmax(dim=-1)
        v = qkv[:, 2]
        context = torch.matmul(k, v.transpose(-1, -2))  # (b, heads, d, d)
        y = torch.matmul(context.transpose(-1, -2), q)  # (b, heads, d, hw)
        y = y.reshape(b, self.heads * self.dim_head, h, w)
        return x + self.out(y)


class EncoderLevel(nn.Module):
    """Residual blocks (+ attention) at one resolution; returns (skip, downsampled)."""

    def __init__(
        self,
        in_ch: int,
        ch: int,
        n_blocks: int,
        emb_dim: int,
        dropout: float,
        attn: bool,
        down: bool,
    ) -> None:
        super().__init__()
        self.blocks = nn.ModuleList(
            [ResBlock(in_ch if i == 0 else ch, ch, emb_dim, dropout) for i in range(n_blocks)]
        )
        self.attn = LinearAttention(ch) if attn else nn.Identity()
        self.down = nn.Conv2d(ch, ch, 3, stride=2, padding=1) if down else nn.Identity()

    def forward(self, x: Tensor, emb: Tensor | None) -> tuple[Tensor, Tensor]:
        for block in self.blocks:
            x = block(x, emb)
        x = self.attn(x)
        return x, self.down(x)


class DecoderLevel(nn.Module):
    """Concatenate the skip, residual blocks (+ attention), then upsample to ``up_ch``."""

    def __init__(
        self, ch: int, n_blocks: int, emb_dim: int, dropout: float, attn: bool, up_ch: int
    ) -> None:
        super().__init__()
        self.blocks = nn.ModuleList(
            [ResBlock(2 * ch if i == 0 else ch, ch, emb_dim, dropout) for i in range(n_blocks)]
        )
        self.attn = LinearAttention(ch) if attn else nn.Identity()
        self.up_conv = nn.Conv2d(ch, up_ch, 3, padding=1) if up_ch > 0 else None

    def forward(self, x: Tensor, skip: Tensor, emb: Tensor | None) -> Tensor:
        x = torch.cat([x, skip], dim=1)
        for block in self.blocks:
            x = block(x, emb)
        x = self.attn(x)
        up_conv = self.up_conv
        if up_conv is not None:
            x = up_conv(F.interpolate(x, scale_factor=2.0, mode="nearest"))
        return x


class UNetBackbone(nn.Module):
    """The shared encoder-decoder: (B, in_ch, H, W) [+ embedding] -> (B, out_ch, H, W).

    Level ``i`` has width ``nf * ch_mult[i]`` at resolution ``H / 2**i``; ``H`` and ``W``
    must already be multiples of ``2**depth`` (the wrapping networks pad). In eval mode on
    CPU the activations run NHWC (``channels_last_inference``; results are identical, about
    1.3x faster with oneDNN); set it to False to keep the caller's layout.
    """

    def __init__(
        self,
        in_ch: int,
        out_ch: int,
        nf: int,
        ch_mult: tuple[int, ...] | list[int],
        num_res_blocks: int,
        attention: bool,
        dropout: float = 0.0,
        emb_dim: int = 0,
        stem_stride: int = 1,
    ) -> None:
        super().__init__()
        widths = [nf * m for m in ch_mult]
        self.stem_stride = stem_stride
        s2 = stem_stride * stem_stride
        in_ch, out_ch = in_ch * s2, out_ch * s2
        depth = len(widths) - 1
        self.depth = depth

        def attn_at(i: int) -> bool:
            return attention and i >= depth - 1

        self.stem = nn.Conv2d(in_ch, widths[0], 3, padding=1)
        self.encoder = nn.ModuleList()
        prev = widths[0]
        for i, ch in enumerate(widths):
            level = EncoderLevel(prev, ch, num_res_blocks, emb_dim, dropout, attn_at(i), i < depth)
            self.encoder.append(level)
            prev = ch
        bottom = widths[-1]
        self.mid1 = ResBlock(bottom, bottom, emb_dim, dropout)
        self.mid_attn = LinearAttention(bottom) if attention else nn.Identity()
        self.mid2 = ResBlock(bottom, bottom, emb_dim, dropout)
        self.decoder = nn.ModuleList()
        for i in range(depth, -1, -1):
            up_ch = widths[i - 1] if i > 0 else 0
            self.decoder.append(
                DecoderLevel(widths[i], num_res_blocks, emb_dim, dropout, attn_at(i), up_ch)
            )
        self.head_norm = nn.GroupNorm(_groups(widths[0]), widths[0])
        self.head = nn.Conv2d(widths[0], out_ch, 3, padding=1)
        self.channels_last_inference = True

    def forward(self, x: Tensor, emb: Tensor | None) -> Tensor:
        if self.stem_stride > 1:
            x = F.pixel_unshuffle(x, self.stem_stride)
        h = self.stem(x)
        if self.channels_last_inference and not self.training and h.device.type == "cpu":
            # Inference on CPU: oneDNN convs are fastest in NHWC, and a 1- or 2-channel input
            # cannot carry the layout itself, so set it here. Not in training: GroupNorm's
            # NHWC backward is slow on CPU and outweighs the conv gain there.
            h = h.contiguous(memory_format=torch.channels_last)
        skips: list[Tensor] = []
        for level in self.encoder:
            skip, h = level(h, emb)
            skips.append(skip)
        h = self.mid2(self.mid_attn(self.mid1(h, emb)), emb)
        for level in self.decoder:
            h = level(h, skips.pop(), emb)
        out = self.head(F.silu(self.head_norm(h)))
        if self.stem_stride > 1:
            out = F.pixel_shuffle(out, self.stem_stride)
        return out


class ConditionalUNet(nn.Module):
    """Time-conditional U-Net of the SDE: forward(x_t, mu, t) -> (B, C, H, W) raw prediction,
    plus an occupancy logit as the last channel with ``occupancy_head``.

    The input is ``cat[x_t - mu, mu]`` (the residual to be removed and the condition); what
    the output means (noise, x0 or v) is decided by the SDE code. The last conv starts at
    zero so that training begins from a neutral prediction. ``t`` is a (B,) or scalar time
    index, integer or float. The output is float32 even under bf16 autocast.
    """

    def __init__(
        self,
        nf: int,
        ch_mult: tuple[int, ...] | list[int],
        num_res_blocks: int,
        attention: bool,
        dropout: float = 0.0,
        in_channels: int = 1,
        occupancy_head: bool = False,
        extra_channels: int = 0,
        stem_stride: int = 1,
        occupancy_base: int = 0,
    ) -> None:
        super().__init__()
        emb_dim = 4 * nf
        self.occupancy_base = occupancy_base if occupancy_head else 0
        self.base_gain = _OCCUPANCY_BASE_GAIN
        self.multiple = 2 ** (len(ch_mult) - 1) * stem_stride
        self.time_embed = nn.Sequential(
            SinusoidalEmbedding(nf), nn.Linear(nf, emb_dim), nn.SiLU(), nn.Linear(emb_dim, emb_dim)
        )
        out_channels = in_channels + (1 if occupancy_head else 0)
        self.in_channels = in_channels
        self.backbone = UNetBackbone(
            2 * in_channels + extra_channels,
            out_channels,
            nf,
            ch_mult,
            num_res_blocks,
            attention,
            dropout,
            emb_dim,
            stem_stride,
        )
        nn.init.zeros_(self.backbone.head.weight)
        nn.init.zeros_(self.backbone.head.bias)
        if occupancy_head:  # the last channel: occupancy logit, starting at the prior
            s2 = stem_stride * stem_stride  # depth-to-space: channel c is head channels c*s2..
            with torch.no_grad():
                self.backbone.head.bias[-s2:] = _OCCUPANCY_PRIOR_LOGIT

    def forward(self, x_t: Tensor, mu: Tensor, t: Tensor) -> Tensor:
        h = x_t.shape[-2]
        w = x_t.shape[-1]
        if t.dim() == 0 or t.numel() == 1:
            t = t.reshape(1).expand(x_t.shape[0])
        emb = self.time_embed(t)
        # mu may carry extra input channels after the radar BEV (model.input_channels)
        x = torch.cat([x_t - mu[:, : self.in_channels], mu], dim=1)
        x = pad_to_multiple(x, self.multiple)
        # float32 out: the SDE maths on the prediction must not run in bf16 under autocast.
        out = self.backbone(x, emb)[:, :, :h, :w].float()
        k = self.occupancy_base
        if k > 0:  # residual on the k x k dilation of the radar's occupied pixels
            radar = (mu[:, : self.in_channels] > 0).float().amax(dim=1, keepdim=True)
            base = F.max_pool2d(radar, kernel_size=k, stride=1, padding=k // 2)
            out = torch.cat([out[:, :-1], out[:, -1:] + self.base_gain * base], dim=1)
        return out


class RadarHDUNet(nn.Module):
    """One-pass baseline (RadarHD-style): forward(mu) -> (B, 2, H, W).

    Channel 0 is the occupancy logit, channel 1 the height as a grey fraction in [0, 1]
    (sigmoid). Same backbone as :class:`ConditionalUNet`, without time conditioning.
    """

    def __init__(
        self,
        nf: int,
        ch_mult: tuple[int, ...] | list[int],
        num_res_blocks: int,
        attention: bool,
        dropout: float = 0.0,
        in_channels: int = 1,
        stem_stride: int = 1,
    ) -> None:
        super().__init__()
        self.multiple = 2 ** (len(ch_mult) - 1) * stem_stride
        self.backbone = UNetBackbone(
            in_channels, 2, nf, ch_mult, num_res_blocks, attention, dropout, 0, stem_stride
        )
        nn.init.zeros_(self.backbone.head.weight)
        s2 = stem_stride * stem_stride
        with torch.no_grad():
            prior = torch.tensor([_OCCUPANCY_PRIOR_LOGIT, 0.0]).repeat_interleave(s2)
            self.backbone.head.bias.copy_(prior)

    def forward(self, mu: Tensor) -> Tensor:
        h = mu.shape[-2]
        w = mu.shape[-1]
        out = self.backbone(pad_to_multiple(mu, self.multiple), None)[:, :, :h, :w].float()
        return torch.cat([out[:, :1], torch.sigmoid(out[:, 1:])], dim=1)


def build_network(model_cfg: ModelConfig) -> nn.Module:
    """The network a :class:`ModelConfig` describes (kind diffusion|radarhd, preset filled in)."""
    net: dict[str, Any] = model_cfg.resolved()
    missing = [k for k in ("nf", "ch_mult", "num_res_blocks", "attention") if k not in net]
    if missing:
        raise ConfigError(f"model: preset {model_cfg.preset!r} lacks {', '.join(missing)}")
    kwargs = {
        "nf": int(net["nf"]),
        "ch_mult": tuple(int(m) for m in net["ch_mult"]),
        "num_res_blocks": int(net["num_res_blocks"]),
        "attention": bool(net["attention"]),
        "dropout": float(model_cfg.dropout),
        "stem_stride": int(model_cfg.stem_stride),
    }
    extra = len(model_cfg.input_channels)
    if model_cfg.kind == "diffusion":
        return ConditionalUNet(
            **kwargs,
            occupancy_head=model_cfg.occupancy_head,
            extra_channels=extra,
            occupancy_base=model_cfg.occupancy_base,
        )
    if model_cfg.kind == "radarhd":
        return RadarHDUNet(**kwargs, in_channels=1 + extra)
    raise ConfigError(f"model.kind: unknown network kind {model_cfg.kind!r}")


def count_parameters(net: nn.Module, trainable_only: bool = True) -> int:
    """Number of (trainable) parameters."""
    return sum(p.numel() for p in net.parameters() if p.requires_grad or not trainable_only)
