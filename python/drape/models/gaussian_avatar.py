"""The UV-anchored Gaussian avatar in PyTorch (paper §3.1): canonical Gaussian parameters, one
row per covered texel of the template's UV map (the anchors come from the core), the decoder's
correctives applied in each texel's tangent frame, and linear blend skinning. The core computes
the same for inference; docs/avatar-model.md is the specification both follow.
"""
from __future__ import annotations

import numpy as np
import torch
from torch import nn

from .. import _core
from .decoder import AvatarDecoder, DecoderConfig, PoseEncoder, folded_state

INITIAL_OPACITY = 0.9


def quat_mul(a, b):
    """Hamilton product of (..., 4) w, x, y, z quaternions."""
    aw, ax, ay, az = a.unbind(-1)
    bw, bx, by, bz = b.unbind(-1)
    return torch.stack([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                        aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw], -1)


def quat_exp(r):
    """Unit quaternion of a rotation vector (..., 3); smooth at zero (gradients included)."""
    t2 = (r * r).sum(-1, keepdim=True)
    small = t2 < 1e-8
    t = torch.sqrt(t2.clamp(min=1e-8))
    k = torch.where(small, 0.5 - t2 / 48, torch.sin(0.5 * t) / t)
    w = torch.where(small, 1 - t2 / 8, torch.cos(0.5 * t))
    return torch.cat([w, k * r], -1)


def quat_to_matrix(q):
    w, x, y, z = q.unbind(-1)
    return torch.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
                        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
                        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1).unflatten(-1, (3, 3))


def matrix_to_quat(m: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotation matrices -> (n, 4) w, x, y, z with w >= 0 (Shepperd's method)."""
    m = np.asarray(m, np.float64)
    out = np.empty((len(m), 4))
    tr = np.trace(m, axis1=1, axis2=2)
    cases = np.argmax(np.stack([tr, m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]], 1), 1)
    for i, (r, c) in enumerate(zip(m, cases)):
        if c == 0:
            s = 2 * np.sqrt(1 + tr[i])
            q = [s / 4, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
        else:
            a = c - 1
            b, d = (a + 1) % 3, (a + 2) % 3
            s = 2 * np.sqrt(1 + r[a, a] - r[b, b] - r[d, d])
            q = [0.0] * 4
            q[0] = (r[d, b] - r[b, d]) / s
            q[1 + a] = s / 4
            q[1 + b] = (r[b, a] + r[a, b]) / s
            q[1 + d] = (r[d, a] + r[a, d]) / s
        out[i] = q if q[0] >= 0 else -np.asarray(q)
    return out


def texel_spacing(anchors) -> np.ndarray:
    """Per anchor, the mean distance to its covered neighbours in the texel grid: how far apart
    the Gaussians sit on the surface, which sets their initial size."""
    size, texels, points = anchors.size, np.asarray(anchors.texels), np.asarray(anchors.points, np.float64)
    index = np.full(size * size, -1)
    index[texels] = np.arange(len(texels))
    i, j = texels // size, texels % size
    total, count = np.zeros(len(texels)), np.zeros(len(texels))
    for di, dj in ((0, 1), (1, 0), (0, -1), (-1, 0)):
        ni, nj = i + di, j + dj
        inside = (ni >= 0) & (ni < size) & (nj >= 0) & (nj < size)
        other = np.where(inside, index[np.clip(ni, 0, size - 1) * size + np.clip(nj, 0, size - 1)], -1)
        ok = other >= 0
        total[ok] += np.linalg.norm(points[ok] - points[other[ok]], axis=1)
        count[ok] += 1
    spacing = np.where(count > 0, total / np.maximum(count, 1), np.nan)
    return np.where(np.isnan(spacing), np.nanmedian(spacing), spacing)


class GaussianAvatar(nn.Module):
    """Canonical UV Gaussians + encoder + decoder. `forward` gives posed Gaussians for a batch of
    frames: means (B, N, 3), rotations (B, N, 4), scales (B, N, 3), opacities (B, N), sh (B, N, K, 3)."""

    def __init__(self, config: DecoderConfig, anchors, rest_positions: np.ndarray):
        super().__init__()
        if anchors.size != config.uv_size:
            raise ValueError(f"anchors of a {anchors.size} map for a decoder of uv_size {config.uv_size}")
        self.config = config
        n = len(anchors.texels)
        as_t = lambda a, dtype=torch.float32: torch.as_tensor(np.asarray(a), dtype=dtype)
        self.register_buffer("texels", as_t(anchors.texels, torch.long))
        self.register_buffer("points", as_t(anchors.points))
        self.register_buffer("frame_rotations", as_t(matrix_to_quat(anchors.frames)))
        self.register_buffer("joints", as_t(anchors.joints, torch.long))
        self.register_buffer("weights", as_t(anchors.weights))
        self.register_buffer("rest_positions", as_t(rest_positions))
        spacing = texel_spacing(anchors)
        log_scales = np.log(np.stack([0.6 * spacing, 0.6 * spacing, 0.2 * spacing], 1))
        self.offsets = nn.Parameter(torch.zeros(n, 3))
        self.rotations = nn.Parameter(torch.tensor([[1.0, 0.0, 0.0, 0.0]]).repeat(n, 1))
        self.log_scales = nn.Parameter(as_t(log_scales))
        self.opacity_logits = nn.Parameter(torch.full((n,), float(np.log(INITIAL_OPACITY / (1 - INITIAL_OPACITY)))))
        self.colours = nn.Parameter(torch.zeros(n, 3))
        self.encoder = PoseEncoder(config)
        self.decoder = AvatarDecoder(config)

    def correctives(self, pose_input, z):
        """(B, N, head_channels): the decoder's maps read at each Gaussian's texel."""
        maps = self.decoder(self.encoder(pose_input), z)
        return maps.flatten(2)[:, :, self.texels].transpose(1, 2)

    def canonical(self, pose_input, z):
        """The Gaussians at the rest pose with the correctives applied."""
        c = self.correctives(pose_input, z)
        frames = quat_to_matrix(self.frame_rotations)
        means = self.points + ((frames @ (self.offsets + c[..., 0:3])[..., None]).squeeze(-1))
        local = quat_mul(quat_exp(c[..., 3:6]), self.rotations / self.rotations.norm(dim=-1, keepdim=True))
        rotations = quat_mul(self.frame_rotations.expand_as(local), local)
        opacities = torch.sigmoid(self.opacity_logits + c[..., 6])
        scales = torch.exp(self.log_scales + c[..., 7:10])
        higher = c[..., 10:].unflatten(-1, (-1, 3))
        sh = torch.cat([self.colours.expand(c.shape[0], -1, -1)[:, :, None, :], higher], 2)
        return means, rotations, scales, opacities, sh

    def skin(self, means, rotations, joint_rotations, joint_positions):
        """Linear blend skinning of (B, N, ...) Gaussians by (B, J, 4) joint rotations and (B, J, 3)
        positions (core's posed_joints): the means blend the joints' transforms, the rotations
        their quaternions."""
        j, w = self.joints, self.weights
        R = quat_to_matrix(joint_rotations)[:, j]                      # (B, N, 4, 3, 3)
        local = means[:, :, None, :] - self.rest_positions[j]         # (B, N, 4, 3)
        moved = (R @ local[..., None]).squeeze(-1) + joint_positions[:, j]
        posed = (w[..., None] * moved).sum(2)
        q = joint_rotations[:, j]                                      # (B, N, 4, 4)
        heaviest = torch.gather(q, 2, w.argmax(1)[None, :, None, None].expand(q.shape[0], -1, 1, 4))
        sign = torch.where((q * heaviest).sum(-1, keepdim=True) < 0, -1.0, 1.0)
        blend = (w[..., None] * sign * q).sum(2)
        blend = blend / blend.norm(dim=-1, keepdim=True)
        return posed, quat_mul(blend, rotations), blend

    def forward(self, pose_input, z, joint_rotations, joint_positions):
        means, rotations, scales, opacities, sh = self.canonical(pose_input, z)
        means, rotations, blend = self.skin(means, rotations, joint_rotations, joint_positions)
        return means, rotations, scales, opacities, turn_sh(sh, blend, self.config.sh_degree)


def turn_sh(sh, rotations, degree: int):
    """SH degrees 1.. of (B, N, K, 3) turned with each Gaussian's (B, N, 4) skinning rotation, as
    the core's skin_gaussians does (the rotation matrices are the core's; the rotations come from
    the pose, which is data, so no gradient flows into them)."""
    if degree == 0:
        return sh
    b, n = rotations.shape[:2]
    d = _core.sh_rotations(degree, rotations.detach().reshape(-1, 4).double().numpy())
    d = torch.from_numpy(d).to(sh.dtype).reshape(b, n, *d.shape[1:])
    return torch.cat([sh[:, :, :1], d @ sh[:, :, 1:]], 2)


def core_model(avatar: GaussianAvatar, trained: bool, template_mesh: int = 0,
               bfloat16: bool = True) -> _core.GaussianAvatarModel:
    """The avatar's learned tensors as the core reads them (validated there). With `bfloat16`
    every learned tensor (networks and canonical maps) is rounded to bfloat16 values, which the
    avatar file stores at half the size (docs/asset-format.md); docs/avatar-model.md says what
    the rounding costs."""
    import json

    state = folded_state(avatar)
    if bfloat16:
        state = {name: torch.from_numpy(value).to(torch.bfloat16).float().numpy() for name, value in state.items()}
    return _core.GaussianAvatarModel(json.dumps(avatar.config.to_dict()), avatar.texels.numpy().astype(np.int32),
                                     state, template_mesh, trained)
