"""The driving encoder and the Perceiver-IO decoder of the paper (§3.2, supplement Table S1) in
PyTorch: the reference the core's C++ inference is tested against, and what the avatar trainer
differentiates. docs/avatar-model.md states every operation and the choices the paper leaves
open; `DecoderConfig` holds every size.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from .. import _core

LEAKY_SLOPE = 0.2


@dataclass(frozen=True)
class DecoderConfig:
    joints: int                  # J: the encoder reads 6 J numbers
    uv_size: int                 # S: the Gaussians' UV maps are S x S
    latent_dim: int = 128        # d_z
    driving_dim: int = 288       # d_p
    encoder_hidden: int = 256
    tokens: int = 4096           # N_in
    token_features: int = 128    # c: per-token features of the z branch before the map to d
    width: int = 1024            # d
    latent_tokens: int = 512     # N_latent
    blocks: int = 12             # L
    heads: int = 16
    mlp_ratio: int = 4
    output_size: int = 64        # H: N_out = H * H output queries
    upsample_channels: tuple = (256, 128, 64)
    sh_degree: int = 2

    def __post_init__(self):
        object.__setattr__(self, "upsample_channels", tuple(int(c) for c in self.upsample_channels))
        sizes = {k: v for k, v in dataclasses.asdict(self).items() if k != "upsample_channels"}
        bad = [k for k, v in sizes.items() if not isinstance(v, int) or isinstance(v, bool) or v < (0 if k == "sh_degree" else 1)]
        if bad:
            raise _core.DrapeError(f"decoder config: {', '.join(bad)} must be positive integers")
        if self.width % self.heads:
            raise _core.DrapeError(f"decoder config: width {self.width} is not a multiple of heads {self.heads}")
        if not self.upsample_channels or min(self.upsample_channels) < 1:
            raise _core.DrapeError("decoder config: upsample_channels must list at least one positive channel count")
        if self.output_size << len(self.upsample_channels) != self.uv_size:
            raise _core.DrapeError(f"decoder config: output_size {self.output_size} doubled by "
                                   f"{len(self.upsample_channels)} upsampling blocks is not uv_size {self.uv_size}")
        if self.sh_degree > 3:
            raise _core.DrapeError("decoder config: sh_degree must be 0..3")

    @property
    def head_channels(self) -> int:
        """δt 3, δr 3, δo 1, δs 3, then SH degrees 1..D as (coefficients x RGB)."""
        return 10 + 3 * ((self.sh_degree + 1) ** 2 - 1)

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["upsample_channels"] = list(self.upsample_channels)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "DecoderConfig":
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(d) - names
        if unknown:
            raise _core.DrapeError(f"decoder config: unknown keys {sorted(unknown)}")
        return cls(**d)


def preset(name: str, joints: int) -> DecoderConfig:
    """`paper`: Table S1 (512 x 512 UV maps); `small`: the shipped avatar's, trained on this
    machine (128 x 128); `tiny`: for tests (32 x 32)."""
    presets = {
        "paper": {"uv_size": 512},
        "small": dict(uv_size=128, tokens=256, token_features=16, width=128, latent_tokens=64, blocks=2, heads=4,
                      mlp_ratio=2, output_size=16, upsample_channels=(64, 32, 32)),
        "tiny": dict(uv_size=32, tokens=16, token_features=8, width=32, latent_tokens=8, blocks=1, heads=2,
                     mlp_ratio=2, output_size=8, upsample_channels=(16, 8), encoder_hidden=32),
    }
    if name not in presets:
        raise _core.DrapeError(f"no decoder preset '{name}' (presets: {', '.join(presets)})")
    return DecoderConfig(joints=joints, **presets[name])


class PoseEncoder(nn.Module):
    """E: the 6-D pose input (6 J, core's `pose_input`) -> p (d_p): three linear layers."""

    def __init__(self, config: DecoderConfig):
        super().__init__()
        h = config.encoder_hidden
        self.layers = nn.ModuleList([nn.Linear(6 * config.joints, h), nn.Linear(h, h), nn.Linear(h, config.driving_dim)])

    def forward(self, x):
        for i, layer in enumerate(self.layers):
            x = layer(x)
            if i + 1 < len(self.layers):
                x = F.leaky_relu(x, LEAKY_SLOPE)
        return x


class Attention(nn.Module):
    """Multi-head attention with its query and output projections; keys and values come in
    projected (the input tokens' are computed once and shared by all blocks)."""

    def __init__(self, width: int, heads: int):
        super().__init__()
        self.heads = heads
        self.query = nn.Linear(width, width)
        self.out = nn.Linear(width, width)

    def forward(self, x, k, v):
        q = self.query(x)
        shape = lambda t: t.unflatten(-1, (self.heads, -1)).transpose(-3, -2)  # (..., heads, n, d / heads)
        o = F.scaled_dot_product_attention(shape(q), shape(k), shape(v))
        return self.out(o.transpose(-3, -2).flatten(-2))


class SelfAttention(nn.Module):
    def __init__(self, width: int, heads: int):
        super().__init__()
        self.key, self.value = nn.Linear(width, width), nn.Linear(width, width)
        self.attention = Attention(width, heads)

    def forward(self, x):
        return self.attention(x, self.key(x), self.value(x))


class Mlp(nn.Sequential):
    def __init__(self, width: int, ratio: int):
        super().__init__(nn.Linear(width, ratio * width), nn.GELU(), nn.Linear(ratio * width, width))


class Block(nn.Module):
    """Cross-attention from the latent array to the input tokens, then self-attention within it;
    pre-norm residuals, an MLP after each."""

    def __init__(self, c: DecoderConfig):
        super().__init__()
        d = c.width
        self.cross_norm, self.cross = nn.LayerNorm(d), Attention(d, c.heads)
        self.cross_mlp_norm, self.cross_mlp = nn.LayerNorm(d), Mlp(d, c.mlp_ratio)
        self.self_norm, self.self_attention = nn.LayerNorm(d), SelfAttention(d, c.heads)
        self.self_mlp_norm, self.self_mlp = nn.LayerNorm(d), Mlp(d, c.mlp_ratio)

    def forward(self, h, k, v):
        h = h + self.cross(self.cross_norm(h), k, v)
        h = h + self.cross_mlp(self.cross_mlp_norm(h))
        h = h + self.self_attention(self.self_norm(h))
        return h + self.self_mlp(self.self_mlp_norm(h))


class UpsampleBlock(nn.Module):
    """Bilinear x2, two weight-normalized 3x3 convolutions, a skip from the upsampled input."""

    def __init__(self, c_in: int, c_out: int):
        super().__init__()
        wn = nn.utils.parametrizations.weight_norm
        self.conv1 = wn(nn.Conv2d(c_in, c_out, 3, padding=1))
        self.conv2 = wn(nn.Conv2d(c_out, c_out, 3, padding=1))
        self.skip = nn.Conv2d(c_in, c_out, 1) if c_in != c_out else None

    def forward(self, x):
        u = F.interpolate(x, scale_factor=2, mode="bilinear", align_corners=False)
        y = self.conv2(F.leaky_relu(self.conv1(u), LEAKY_SLOPE))
        return F.leaky_relu(y + (u if self.skip is None else self.skip(u)), LEAKY_SLOPE)


class AvatarDecoder(nn.Module):
    """(p, z) -> correctives: (batch, head_channels, S, S) UV maps (docs/avatar-model.md)."""

    def __init__(self, c: DecoderConfig):
        super().__init__()
        self.config = c
        d = c.width
        self.z_norm = nn.LayerNorm(c.latent_dim)
        self.z_expand = nn.Linear(c.latent_dim, c.tokens * c.token_features)
        self.z_tokens = nn.Linear(c.token_features, d)
        self.p_norm = nn.LayerNorm(c.driving_dim)
        self.p_token = nn.Linear(c.driving_dim, d)
        self.input_norm = nn.LayerNorm(d)
        self.input_key, self.input_value = nn.Linear(d, d), nn.Linear(d, d)
        self.latent_array = nn.Parameter(torch.randn(c.latent_tokens, d) * 0.02)
        self.blocks = nn.ModuleList([Block(c) for _ in range(c.blocks)])
        self.output_norm = nn.LayerNorm(d)
        self.output_key, self.output_value = nn.Linear(d, d), nn.Linear(d, d)
        self.output_queries = nn.Parameter(torch.randn(c.output_size ** 2, d) * 0.02)
        self.output_attention = Attention(d, c.heads)
        channels = (d, *c.upsample_channels)
        self.upsample = nn.ModuleList([UpsampleBlock(a, b) for a, b in zip(channels[:-1], channels[1:])])
        self.head = nn.Conv2d(channels[-1], c.head_channels, 1)
        nn.init.zeros_(self.head.weight)
        nn.init.zeros_(self.head.bias)

    def tokens(self, p, z):
        """The input tokens X (batch, N_in, d)."""
        c = self.config
        xz = self.z_tokens(self.z_expand(self.z_norm(z)).unflatten(-1, (c.tokens, c.token_features)))
        return xz + self.p_token(self.p_norm(p))[:, None, :]

    def latent(self, x):
        """The processed latent array H^(L) from the input tokens."""
        xn = self.input_norm(x)
        k, v = self.input_key(xn), self.input_value(xn)
        h = self.latent_array.expand(x.shape[0], -1, -1)
        for block in self.blocks:
            h = block(h, k, v)
        return h

    def feature_map(self, h):
        """The output cross-attention, as a (batch, d, H, H) map."""
        hn = self.output_norm(h)
        q = self.output_queries.expand(h.shape[0], -1, -1)
        o = q + self.output_attention(q, self.output_key(hn), self.output_value(hn))
        s = self.config.output_size
        return o.transpose(1, 2).unflatten(2, (s, s))

    def forward(self, p, z):
        f = self.feature_map(self.latent(self.tokens(p, z)))
        for block in self.upsample:
            f = block(f)
        return self.head(f)


def folded_state(module: nn.Module) -> dict:
    """The module's tensors as inference reads them, named as its parameters: weight
    normalization folded into plain weights (`name.weight`), all float32 numpy arrays."""
    out, owned = {}, set()
    for name, sub in module.named_modules():
        if isinstance(sub, (nn.Linear, nn.Conv2d, nn.LayerNorm)):
            prefix = f"{name}." if name else ""
            out[prefix + "weight"] = sub.weight
            out[prefix + "bias"] = sub.bias
            owned.update(prefix + n for n, _ in sub.named_parameters())
    for name, p in module.named_parameters():
        if name not in owned:
            out[name] = p
    return {k: v.detach().float().contiguous().numpy() for k, v in out.items()}


def math_flops(c: DecoderConfig) -> float:
    """Multiply-adds x 2 of one decode (batch 1): the figure the benchmark divides by time."""
    d, n, m, q = c.width, c.tokens, c.latent_tokens, c.output_size ** 2
    f = 2 * c.latent_dim * n * c.token_features + 2 * n * c.token_features * d + 2 * 2 * n * d * d
    per_block = 2 * (2 * m * d * d + 2 * m * n * d) + 2 * (4 * m * d * d + 2 * m * m * d) + 2 * 2 * (2 * m * d * c.mlp_ratio * d)
    f += c.blocks * per_block
    f += 2 * (2 * m * d * d + 2 * q * d * d + 2 * q * m * d)
    size, ch = c.output_size, d
    for out in c.upsample_channels:
        size *= 2
        f += 2 * size * size * 9 * (ch * out + out * out) + (2 * size * size * ch * out if ch != out else 0)
        ch = out
    return float(f + 2 * size * size * ch * c.head_channels)

