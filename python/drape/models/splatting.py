"""The splat renderer for PyTorch: `render` runs the core's forward and backward passes as a
torch.autograd.Function (what the avatar trainer uses), and `render_reference` is the same
method written in plain PyTorch ops (differentiated by autograd): the peer of the core in
`drape bench render`, and a second oracle for the tests.
"""
from __future__ import annotations

import math

import numpy as np
import torch

from .. import rendering

TILE = 16
MIN_ALPHA, MAX_ALPHA, MIN_T, DILATION = 1.0 / 255.0, 0.99, 1e-4, 0.3
C0, C1 = 0.28209479177387814, 0.4886025119029199
C2 = (1.0925484305920792, -1.0925484305920792, 0.31539156525252005, -1.0925484305920792, 0.5462742152960396)
C3 = (-0.5900435899266435, 2.890611442640554, -0.4570457994644658, 0.3731763325901154, -0.4570457994644658,
      1.445305721320277, -0.5900435899266435)


class RenderGaussians(torch.autograd.Function):
    """rgb, alpha, expected depth of the core's renderer, with its backward pass."""

    @staticmethod
    def forward(ctx, means, rotations, scales, opacities, sh, camera, settings):
        arrays = [t.detach().float().cpu().numpy() for t in (means, rotations, scales, opacities, sh)]
        # Kept for the backward pass only where one will run.
        out = rendering.render_gaussians(*arrays, camera, keep_state=any(ctx.needs_input_grad[:5]), **settings)
        ctx.save_for_backward(means, rotations, scales, opacities, sh)  # autograd notices in-place edits
        ctx.camera, ctx.settings, ctx.state = camera, settings, out.state  # the backward reuses the projection
        return tuple(torch.from_numpy(a).to(means.device) for a in (out.rgb, out.alpha, out.depth))

    @staticmethod
    def backward(ctx, grad_rgb, grad_alpha, grad_depth):
        inputs = ctx.saved_tensors
        np_or_none = lambda g: None if g is None else g.detach().float().cpu().numpy()
        grads = rendering.render_gaussians_backward(*(np_or_none(t) for t in inputs), ctx.camera,
                                                    grad_rgb=np_or_none(grad_rgb), grad_alpha=np_or_none(grad_alpha),
                                                    grad_depth=np_or_none(grad_depth), state=ctx.state,
                                                    **ctx.settings)
        ctx.state = None
        names = ("means", "rotations", "scales", "opacities", "sh")
        return (*(torch.from_numpy(grads[k]).to(t.device, t.dtype) for k, t in zip(names, inputs)), None, None)


def render(means, rotations, scales, opacities, sh, camera, **settings):
    """(rgb, alpha, depth) tensors; settings as rendering.render_gaussians (background, ...)."""
    return RenderGaussians.apply(means, rotations, scales, opacities, sh, camera, settings)


def _sh_colour(sh, d):
    x, y, z = d.unbind(-1)
    basis = [torch.full_like(x, C0)]
    k = sh.shape[1]
    if k > 1:
        basis += [-C1 * y, C1 * z, -C1 * x]
    if k > 4:
        xx, yy, zz = x * x, y * y, z * z
        basis += [C2[0] * x * y, C2[1] * y * z, C2[2] * (2 * zz - xx - yy), C2[3] * x * z, C2[4] * (xx - yy)]
    if k > 9:
        basis += [C3[0] * y * (3 * xx - yy), C3[1] * x * y * z, C3[2] * y * (4 * zz - xx - yy),
                  C3[3] * z * (2 * zz - 3 * xx - 3 * yy), C3[4] * x * (4 * zz - xx - yy), C3[5] * z * (xx - yy),
                  C3[6] * x * (xx - 3 * yy)]
    return (torch.stack(basis, 1)[..., None] * sh).sum(1) + 0.5


def _project(means, rotations, scales, opacities, sh, camera, antialiased, near):
    K = torch.as_tensor(np.asarray(camera.K), dtype=means.dtype)
    w2c = torch.as_tensor(np.asarray(camera.world_to_camera), dtype=means.dtype)
    W, T = w2c[:3, :3], w2c[:3, 3]
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    width, height = camera.width, camera.height
    t = means @ W.T + T
    q = rotations / rotations.norm(dim=1, keepdim=True)
    w, x, y, z = q.unbind(1)
    R = torch.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
                     2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
                     2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], 1).reshape(-1, 3, 3)
    A = W @ R * scales[:, None, :]
    tz = t[:, 2].clamp(min=near)
    u = (t[:, 0] / tz).clamp(-(cx + 0.3 * width) / fx, (width - cx + 0.3 * width) / fx)
    v = (t[:, 1] / tz).clamp(-(cy + 0.3 * height) / fy, (height - cy + 0.3 * height) / fy)
    J0 = fx / tz[:, None] * (A[:, 0] - u[:, None] * A[:, 2])
    J1 = fy / tz[:, None] * (A[:, 1] - v[:, None] * A[:, 2])
    a, b, c = (J0 * J0).sum(1), (J0 * J1).sum(1), (J1 * J1).sum(1)
    det_raw = a * c - b * b
    a, c = a + DILATION, c + DILATION
    det = a * c - b * b
    opacity = opacities * torch.sqrt(det_raw.clamp(min=0) / det) if antialiased else opacities
    centre = -(W.T @ T)
    d = means - centre
    rgb = _sh_colour(sh, d / d.norm(dim=1, keepdim=True)).clamp(min=0)
    mid = 0.5 * (a + c)
    lam = mid + torch.sqrt((mid * mid - det).clamp(min=0.1))
    extent = torch.sqrt(2 * torch.log((opacity / MIN_ALPHA).clamp(min=1.0)) * lam)
    radius = torch.ceil(extent.clamp(max=math.hypot(width, height))).detach()
    px, py = fx * t[:, 0] / tz + cx, fy * t[:, 1] / tz + cy
    keep = ((t[:, 2] >= near) & (det > 0) & (opacity >= MIN_ALPHA) & (radius > 0) & (px + radius >= 0) &
            (px - radius <= width) & (py + radius >= 0) & (py - radius <= height)).detach()
    return {"x": px, "y": py, "z": t[:, 2], "ca": c / det, "cb": -b / det, "cc": a / det, "opacity": opacity,
            "rgb": rgb, "radius": radius, "keep": keep}


def render_reference(means, rotations, scales, opacities, sh, camera, *, background=(0.0, 0.0, 0.0),
                     antialiased: bool = False, occluder_depth=None, near: float = 0.01):
    """(rgb, alpha, depth, median_depth) in plain PyTorch: projection for all Gaussians at once,
    tiles by a sort of (tile, depth) keys, then each tile blended as (fragments x 256) tensors."""
    p = _project(means, rotations, scales, opacities, sh, camera, antialiased, near)
    width, height = camera.width, camera.height
    tx, ty = -(-width // TILE), -(-height // TILE)
    ids = torch.nonzero(p["keep"]).squeeze(1)
    x, y, r = p["x"][ids].detach(), p["y"][ids].detach(), p["radius"][ids]
    x0 = torch.floor((x - r - 0.5) / TILE).clamp(0, tx).long()
    x1 = (torch.floor((x + r - 0.5) / TILE) + 1).clamp(0, tx).long()
    y0 = torch.floor((y - r - 0.5) / TILE).clamp(0, ty).long()
    y1 = (torch.floor((y + r - 0.5) / TILE) + 1).clamp(0, ty).long()
    rank = torch.empty_like(ids)
    order = torch.argsort(p["z"][ids].detach(), stable=True)
    rank[order] = torch.arange(len(ids))
    # The (Gaussian, tile) pairs: each Gaussian's rectangle of tiles, enumerated row by row.
    wk, hk = x1 - x0, y1 - y0
    counts = wk * hk
    gauss_of = torch.repeat_interleave(torch.arange(len(ids)), counts)
    local = torch.arange(int(counts.sum())) - torch.repeat_interleave(torch.cumsum(counts, 0) - counts, counts)
    tiles_of = (y0[gauss_of] + local // wk[gauss_of]) * tx + x0[gauss_of] + local % wk[gauss_of]
    keys = tiles_of * (len(ids) + 1) + rank[gauss_of]
    sort = torch.argsort(keys)
    tiles_of, gauss_of = tiles_of[sort], gauss_of[sort]
    bounds = torch.searchsorted(tiles_of, torch.arange(tx * ty + 1))
    bg = torch.as_tensor(background, dtype=means.dtype)
    occ = None if occluder_depth is None else torch.as_tensor(np.asarray(occluder_depth), dtype=means.dtype)
    rows = []
    for tile in range(tx * ty):
        sx, sy = (tile % tx) * TILE, (tile // tx) * TILE
        w, h = min(TILE, width - sx), min(TILE, height - sy)
        gy, gx = torch.meshgrid(torch.arange(sy, sy + h, dtype=means.dtype) + 0.5,
                                torch.arange(sx, sx + w, dtype=means.dtype) + 0.5, indexing="ij")
        g = ids[gauss_of[bounds[tile]:bounds[tile + 1]]]
        if len(g) == 0:
            rows.append((sx, sy, w, h, bg.expand(h * w, 3), torch.zeros(h * w, dtype=means.dtype),
                         torch.zeros(h * w, dtype=means.dtype), torch.full((h * w,), math.inf, dtype=means.dtype)))
            continue
        dx = gx.reshape(1, -1) - p["x"][g][:, None]
        dy = gy.reshape(1, -1) - p["y"][g][:, None]
        power = -0.5 * (p["ca"][g][:, None] * dx * dx + p["cc"][g][:, None] * dy * dy) - p["cb"][g][:, None] * dx * dy
        a = torch.minimum(p["opacity"][g][:, None] * torch.exp(power.clamp(max=0)), torch.tensor(MAX_ALPHA))
        valid = (power <= 0) & (a >= MIN_ALPHA)
        if occ is not None:
            valid &= p["z"][g][:, None] <= occ[sy:sy + h, sx:sx + w].reshape(1, -1)
        a = torch.where(valid, a, torch.zeros_like(a))
        after = torch.cumprod(1 - a, 0)  # transmittance after each fragment
        before = torch.cat([torch.ones_like(after[:1]), after[:-1]], 0)
        stopped = torch.cumsum((after < MIN_T).to(torch.int32), 0) > 0  # the stopping fragment and all after it
        wgt = torch.where(stopped, torch.zeros_like(a), a * before)
        T_end = torch.where(stopped.any(0), before.gather(0, stopped.int().argmax(0, keepdim=True))[0], after[-1])
        colour = wgt.T @ p["rgb"][g] + T_end[:, None] * bg
        acc = 1 - T_end
        dep = torch.where(acc > 0, (wgt * p["z"][g][:, None]).sum(0) / acc.clamp(min=1e-12), torch.zeros_like(acc))
        cross = (before > 0.5) & (after <= 0.5) & ~stopped & valid
        med = torch.where(cross.any(0), p["z"][g].detach()[cross.int().argmax(0)], torch.full_like(acc, math.inf))
        rows.append((sx, sy, w, h, colour, acc, dep, med))
    # One scatter of every tile's pixels into the images.
    pixel = torch.cat([(torch.arange(sy, sy + h)[:, None] * width + torch.arange(sx, sx + w)[None, :]).reshape(-1)
                       for sx, sy, w, h, *_ in rows])
    images = []
    for k, channels in ((4, 3), (5, 1), (6, 1), (7, 1)):
        values = torch.cat([row[k].reshape(-1, channels) for row in rows])
        images.append(torch.zeros(height * width, channels, dtype=values.dtype).index_copy(0, pixel, values))
    rgb, alpha, depth, median = images
    return (rgb.reshape(height, width, 3), alpha.reshape(height, width), depth.reshape(height, width),
            median.reshape(height, width).detach())
