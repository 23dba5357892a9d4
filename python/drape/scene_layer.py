"""The avatar layer of a shot: posed Gaussians rendered by the core from a camera, hidden where
the scene's meshes stand in front of them (their depth ray-cast by the core's Embree scene),
at `samples` x `samples` rays per pixel and filtered down, so the meshes' edges cut the avatar
softly. Shared by the Blender add-on (which composites it over the scene's render) and
`drape render` (no meshes), so both give the same pixels for the same camera and latents."""
from __future__ import annotations

import dataclasses

import numpy as np

from . import _core
from .rendering import RenderedImage, render_gaussians

MAX_SAMPLES = 4  # rays per pixel side; 16 per pixel is already far past what edges need


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    """sRGB-encoded values in [0, 1] to linear ones (the standard piecewise curve)."""
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def supersampled(view, samples: int):
    """The view (a render_avatar.View) at `samples` times its resolution: the same picture in
    finer pixels (fx, fy, cx, cy scale, since image coordinates start at the top-left corner)."""
    K = np.array(view.K, float)
    K[:2] *= samples
    return dataclasses.replace(view, K=K, width=view.width * samples, height=view.height * samples)


def box_down(image: np.ndarray, samples: int, reduce=np.mean) -> np.ndarray:
    """`reduce` over samples x samples blocks of an (H s, W s, ...) image."""
    if samples == 1:
        return image
    h, w = image.shape[0] // samples, image.shape[1] // samples
    return reduce(image.reshape(h, samples, w, samples, *image.shape[2:]), axis=(1, 3))


def render_layer(gaussians: dict, view, occluders: _core.OccluderScene | None = None, *, samples: int = 1,
                 near: float = 0.01, far: float = float("inf"), linear: bool = False,
                 threads: int = 0) -> RenderedImage:
    """gaussians: one frame's arrays (means, rotations, scales, opacities, sh) in the view's
    world. Returns the image as render_gaussians does (colour premultiplied by alpha over
    black; depth the alpha-weighted camera z where alpha > 0, else 0; median depth the nearest
    of the samples', inf where none). The colour is the avatar's own (display, sRGB) or, with
    `linear`, decoded to linear for each sample before a pixel's samples are averaged (what a
    compositor blends)."""
    if not (isinstance(samples, int) and 1 <= samples <= MAX_SAMPLES):
        raise _core.DrapeError(f"samples per pixel side must be 1 to {MAX_SAMPLES}, not {samples!r}")
    fine = supersampled(view, samples)
    occluder_depth = None
    if occluders is not None and occluders.triangles:
        occluder_depth = occluders.depth(fine.K, fine.world_to_camera, fine.width, fine.height, near=near, far=far,
                                         threads=threads)
    g = {k: np.asarray(gaussians[k]) for k in ("means", "rotations", "scales", "opacities", "sh")}
    if np.isfinite(far) and len(g["means"]):  # beyond the clip end nothing is drawn, Gaussians included
        R, t = fine.world_to_camera[:3, :3], fine.world_to_camera[:3, 3]
        keep = g["means"] @ R[2] + t[2] <= far
        g = {k: v[keep] for k, v in g.items()}
    image = render_gaussians(g["means"], g["rotations"], g["scales"], g["opacities"], g["sh"], fine,
                             occluder_depth=occluder_depth, near=near, threads=threads)
    if linear:
        a = image.alpha[..., None]
        image.rgb = (srgb_to_linear(np.clip(image.rgb / np.maximum(a, 1e-8), 0.0, 1.0)) * a).astype(np.float32)
    if samples == 1:
        return image
    alpha = box_down(image.alpha, samples)
    weighted = box_down(image.depth * image.alpha, samples)
    return RenderedImage(
        rgb=box_down(image.rgb, samples).astype(np.float32), alpha=alpha.astype(np.float32),
        depth=np.where(alpha > 0, weighted / np.maximum(alpha, 1e-12), 0.0).astype(np.float32),
        median_depth=box_down(image.median_depth, samples, np.min).astype(np.float32), visible=image.visible,
        intersections=image.intersections, memory_bytes=image.memory_bytes, stage_ms=image.stage_ms)
