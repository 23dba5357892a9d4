"""Rendering 3D Gaussians with the core's splat renderer (core/include/drape/render/splat.hpp):
numpy in and out, the GIL released while it runs. `models/splatting.py` wraps it for PyTorch.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _core


@dataclass
class RenderedImage:
    rgb: np.ndarray           # (height, width, 3) float32
    alpha: np.ndarray         # (height, width): 1 - final transmittance
    depth: np.ndarray         # (height, width): expected depth (camera z) where alpha > 0, else 0
    median_depth: np.ndarray  # (height, width): where transmittance falls past 0.5, else inf
    visible: int              # Gaussians that reached the image
    intersections: int        # (Gaussian, tile) pairs rasterized
    memory_bytes: int         # working memory used
    stage_ms: dict            # wall time of each stage: project, sort, bin (tile lists), blend
    state: object = None      # with keep_state: what render_gaussians_backward of the same inputs reuses


def _camera_args(camera) -> dict:
    """Any object with K (3, 3), world_to_camera (4, 4), width and height: dataset.Camera, say."""
    return {"K": np.asarray(camera.K, np.float64), "world_to_camera": np.asarray(camera.world_to_camera, np.float64),
            "width": int(camera.width), "height": int(camera.height)}


def _sh(sh) -> np.ndarray:
    sh = np.asarray(sh, np.float32)
    return sh[:, None, :] if sh.ndim == 2 else sh  # (n, 3) colours-as-DC are degree 0


def render_gaussians(means, rotations, scales, opacities, sh, camera, *, background=(0.0, 0.0, 0.0),
                     antialiased: bool = False, occluder_depth=None, near: float = 0.01, threads: int = 0,
                     memory_limit: int = 8 << 30, keep_state: bool = False) -> RenderedImage:
    """Renders N Gaussians: means (N, 3), rotations (N, 4) w-x-y-z, scales (N, 3) standard
    deviations, opacities (N,), sh (N, 1|4|9|16, 3) real SH coefficients; `camera` in OpenCV
    convention (docs/ARCHITECTURE.md, "Splat renderer"). `occluder_depth` (height, width) is the
    camera z of scene meshes (inf where none): Gaussians behind it are hidden. With `keep_state`
    the image carries the state a backward pass of the same inputs reuses."""
    out = _core.render_gaussians(
        np.asarray(means, np.float32), np.asarray(rotations, np.float32), np.asarray(scales, np.float32),
        np.asarray(opacities, np.float32).reshape(-1), _sh(sh), near=near, background=tuple(map(float, background)),
        antialiased=antialiased, occluder_depth=None if occluder_depth is None else np.asarray(occluder_depth, np.float32),
        threads=threads, memory_limit=memory_limit, keep_state=keep_state, **_camera_args(camera))
    return RenderedImage(**out)


def render_gaussians_backward(means, rotations, scales, opacities, sh, camera, *, grad_rgb=None, grad_alpha=None,
                              grad_depth=None, background=(0.0, 0.0, 0.0), antialiased: bool = False,
                              occluder_depth=None, near: float = 0.01, threads: int = 0,
                              memory_limit: int = 8 << 30, state=None) -> dict:
    """Gradients of a loss with respect to the Gaussians' parameters, from its gradients with
    respect to the rendered rgb, alpha and expected depth (None: zero). Same arguments as
    render_gaussians; returns means, rotations, scales, opacities and sh, shaped as given.
    `state` (a forward render's, with keep_state, of these same inputs) spares recomputing it."""
    f32 = lambda a: None if a is None else np.asarray(a, np.float32)
    given = {"means": means, "rotations": rotations, "scales": scales, "opacities": opacities, "sh": sh}
    grads = _core.render_gaussians_backward(
        f32(means), f32(rotations), f32(scales), f32(opacities).reshape(-1), _sh(sh), near=near,
        background=tuple(map(float, background)), antialiased=antialiased, occluder_depth=f32(occluder_depth),
        threads=threads, memory_limit=memory_limit, grad_rgb=f32(grad_rgb), grad_alpha=f32(grad_alpha),
        grad_depth=f32(grad_depth), state=state, **_camera_args(camera))
    for name, array in given.items():  # (n, 1) opacities and (n, 3) colours were reshaped on the way in
        grads[name] = grads[name].reshape(np.shape(array))
    return grads


def write_image(path, image: RenderedImage, depth: bool = True) -> None:
    """Writes a render through OpenImageIO: .exr holds RGBA as rendered (colour premultiplied
    by alpha) and, with `depth`, the layers depth.Z and median_depth.Z (32-bit float); .png
    RGBA at 8 bits with the colour divided by alpha (straight alpha), clamped to [0, 1]. Both
    read the colour as premultiplied, which holds for renders over the default black
    background; over another one, write rgb - (1 - alpha) * background instead."""
    from . import _image  # OpenImageIO: loaded on the first image written, not with the package

    exr = str(path).lower().endswith(".exr")
    _image.write_image(str(path), image.rgb, image.alpha, image.depth if depth and exr else None,
                       image.median_depth if depth and exr else None)
