"""The residual latent (paper §3.2): an extractor's features of each capture frame (the frontal
view's by default), then PCA over the training frames, the components scaled by one common
factor so that a latent's mean square is 1 per dimension. z_ref is the first training frame's
latent; the training latents form the latent bank.

The components keep their relative spread (the first few, the skirt's swing, several units; the
last, mostly the checker's aliasing, a fraction of one) so that a latent error weighs what it
changes in the features. Whitened latents, each component scaled to unit spread, gave every
component the same weight in a latent MSE (training loss and evaluation alike): in the trained
example's space before this change, the last 64 components held 9 % of the features' variance
and half of that weight.

SAPIENS is not available here. Feature extractors are pluggable (`EXTRACTORS`); the default,
`masked_crop`, takes a window around the pelvis in the frontal view, sized in metres so it does
not change with distance, and samples the masked grey image and the mask on a small grid. The
garment's silhouette and shading dominate it, which is what the latent must capture; but the
fixed camera also sees where the character faces, which the pose features leave out, so a
turning character's latents change with its heading as much as with its garment.
`garment_shape` reads what Drape's studio knows and a real capture would not: the simulated
garment, in the frame of the character's root heading.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from . import _core

Extractor = Callable[..., np.ndarray]
EXTRACTORS: dict[str, Extractor] = {}
DEFAULT_SETTINGS = {"masked_crop": {"crop": 32.0, "window_m": 1.4, "centre_height_m": -0.15}}


def extractor(name: str):
    def register(fn: Extractor) -> Extractor:
        EXTRACTORS[name] = fn
        return fn
    return register


def _bilinear(image: np.ndarray, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """Samples (H, W) `image` at pixel coordinates (pixel centres at +0.5), zero outside."""
    h, w = image.shape
    x, y = xs - 0.5, ys - 0.5
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = x - x0, y - y0
    out = np.zeros(xs.shape, dtype=np.float64)
    for dx, dy, wgt in ((0, 0, (1 - fx) * (1 - fy)), (1, 0, fx * (1 - fy)), (0, 1, (1 - fx) * fy), (1, 1, fx * fy)):
        xi, yi = x0 + dx, y0 + dy
        ok = (xi >= 0) & (xi < w) & (yi >= 0) & (yi < h)
        out[ok] += wgt[ok] * image[yi[ok], xi[ok]]
    return out


@extractor("masked_crop")
def masked_crop(capture, frames, crop: float = 32.0, window_m: float = 1.4, centre_height_m: float = -0.15,
                pelvis: str | None = None) -> np.ndarray:
    """(len(frames), 2 * crop^2) features: the masked grey image and the mask, sampled on a
    crop x crop grid over a window_m-wide square centred centre_height_m above the pelvis."""
    n = int(crop)
    cam = capture.frontal
    names = capture.joint_names
    root = names.index(pelvis) if pelvis else _pelvis_index(capture)
    grid = (np.arange(n) + 0.5) / n - 0.5
    out = np.empty((len(frames), 2 * n * n), dtype=np.float32)
    for k, frame in enumerate(frames):
        centre = capture.joint_positions[frame, root] + np.array([0.0, centre_height_m, 0.0])
        (u, v), depth = (a[0] for a in cam.project(centre[None]))
        half = cam.K[0, 0] * window_m / depth
        xs, ys = np.meshgrid(u + grid * half, v + grid * half)
        mask = capture.mask(cam, frame).astype(np.float64)
        grey = capture.image(cam, frame).mean(axis=-1) / 255.0 * mask
        out[k, : n * n] = _bilinear(grey, xs, ys).ravel()
        out[k, n * n:] = _bilinear(mask, xs, ys).ravel()
    return out


@extractor("garment_shape")
def garment_shape(capture, frames) -> np.ndarray:
    """(len(frames), 3 V) features: the simulated garment's V vertices in the root's heading
    frame (the root joint at the origin, its twist about +Y undone). Only a capture from Drape's
    studio has them; the frame takes out where the character stands and faces, which the pose
    features leave out too, so what remains is the garment's own state."""
    motion = capture.motion
    root = int(np.flatnonzero(np.asarray(motion.parents) < 0)[0])
    q = np.asarray(motion.rotations)[frames, root].astype(np.float64)
    yaw = 2.0 * np.arctan2(q[:, 2], q[:, 0])  # the twist about +Y of a w, x, y, z quaternion
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    v = capture.garment_vertices[frames].astype(np.float64) - capture.joint_positions[frames, root][:, None, :]
    x, z = c * v[..., 0] - s * v[..., 2], s * v[..., 0] + c * v[..., 2]
    return np.stack([x, v[..., 1], z], axis=-1).reshape(len(frames), -1).astype(np.float32)


def _pelvis_index(capture) -> int:
    from .motion import joint_groups
    g = joint_groups(capture.joint_names)
    core = g.joints_in(_core.GROUP_NAMES.index("core"))
    depth = [0] * len(capture.joint_names)
    parents = capture.motion.parents
    for j, p in enumerate(parents):
        depth[j] = 0 if p < 0 else depth[p] + 1
    return min(core, key=lambda j: depth[j])


def features(capture, frames=None, extractor_name: str = "masked_crop", settings: dict | None = None) -> np.ndarray:
    if extractor_name not in EXTRACTORS:
        raise _core.DrapeError(f"unknown feature extractor '{extractor_name}'; known: {', '.join(EXTRACTORS)}")
    frames = range(capture.frames) if frames is None else frames
    chosen = {**DEFAULT_SETTINGS.get(extractor_name, {}), **(settings or {})}
    return EXTRACTORS[extractor_name](capture, list(frames), **chosen)


def fit(train_features: np.ndarray, latent_dim: int = 128, extractor_name: str = "masked_crop",
        settings: dict | None = None, epsilon: float = 1e-6) -> _core.LatentSpace:
    """PCA over the training frames' features, keeping up to latent_dim components (fewer when
    the frames span fewer), centred, and one scale for all of them: the root mean square of the
    projected features' per-dimension spreads."""
    f = np.asarray(train_features, dtype=np.float64)
    if f.ndim != 2 or len(f) < 2:
        raise _core.DrapeError("fitting the latent space needs at least two training frames")
    mean = f.mean(axis=0)
    _, s, vt = np.linalg.svd(f - mean, full_matrices=False)
    rank = int((s > s[0] * 1e-6).sum()) if s.size and s[0] > 0 else 0
    d = min(latent_dim, rank)
    if d < 1:
        raise _core.DrapeError("the training frames' features do not vary: no latent space to fit")
    projection = vt[:d]
    projected = (f - mean) @ projection.T
    chosen = {**DEFAULT_SETTINGS.get(extractor_name, {}), **(settings or {})}
    return _core.LatentSpace(extractor_name, {k: float(v) for k, v in chosen.items()}, mean.astype(np.float32),
                             projection.astype(np.float32), projected.mean(0).astype(np.float32),
                             np.full(d, np.sqrt(projected.var(0).mean()), np.float32), epsilon)


def encode(space: _core.LatentSpace, feats: np.ndarray) -> np.ndarray:
    """(n, D) features -> (n, d_z) latents."""
    z = (np.asarray(feats, dtype=np.float64) - space.feature_mean) @ space.projection.T.astype(np.float64)
    return ((z - space.latent_mean) / (space.latent_std + space.epsilon)).astype(np.float32)
