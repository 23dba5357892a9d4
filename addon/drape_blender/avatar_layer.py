"""The avatar layer of a final render. While Blender renders a frame (F12, `-a`, a script's
render call), the handler below decodes every avatar in the render's depsgraph at that frame,
hides it behind the scene's meshes (ray-cast by the core) and renders it from the scene camera
into the scene's layer image; the compositor lays that image over the render (compositing.py),
so F12, the image editor and `-a` output show the same thing.

The image holds scene-linear colour premultiplied by alpha: the avatar's colours were learned
from display (sRGB) images, so each sample is decoded from sRGB before the samples of a pixel
are averaged, and a scene with the Standard view transform shows them as `drape render` does."""
import os
import sys
import time

import bpy
import numpy as np
from bpy.app.handlers import persistent

from . import avatar_file, avatar_gaussians, camera, scene_meshes
from .core import DrapeError, scene_layer

_GAUSSIAN_KEYS = ("means", "rotations", "scales", "opacities", "sh")
# The failures of the current render job (GUI renders cannot raise), for the panel and for
# drape.render_frame; cleared when the next render starts.
failures = []
_rendering = {}  # scene name -> the (frame, subframe) its render is at, set as each frame starts


def avatars_in(depsgraph):
    """The avatars (original objects) a depsgraph renders, by name."""
    found = {obj.original for obj in depsgraph.objects if obj.drape.is_avatar}
    return sorted(found, key=lambda o: o.name)


def _merged(clouds):
    """One set of Gaussians from several avatars (SH padded to the highest degree)."""
    if len(clouds) == 1:
        return clouds[0]
    k = max(c["sh"].shape[1] for c in clouds)
    out = {key: np.concatenate([c[key] for c in clouds]) for key in _GAUSSIAN_KEYS if key != "sh"}
    out["sh"] = np.concatenate([np.pad(c["sh"], ((0, 0), (0, k - c["sh"].shape[1]), (0, 0))) for c in clouds])
    return out


def render(scene, depsgraph, linear: bool = True):
    """The avatars of the depsgraph's frame as the scene camera sees them (a RenderedImage,
    scene-linear or with `linear` False display colour), or None when it holds no avatar with
    Gaussians."""
    settings = scene.drape_render
    frame = scene.frame_current + scene.frame_subframe
    clouds, exclude = [], set()
    for avatar in avatars_in(depsgraph):
        exclude |= avatar_gaussians.own_meshes(avatar)
        if avatar_file.model_of(avatar).gaussians is None:
            print(f"Drape: avatar '{avatar.name}' has no Gaussian avatar in its file; not rendered")
            continue
        clouds.append(avatar_gaussians.posed(avatar, depsgraph, frame))
    if not clouds:
        return None
    cam = scene.camera.evaluated_get(depsgraph) if scene.camera is not None else None
    view, near, far = camera.scene_view(scene, cam)
    occluders = scene_meshes.occluders(depsgraph, exclude) if settings.use_occluders else None
    return scene_layer.render_layer(_merged(clouds), view, occluders, samples=settings.samples, near=near, far=far,
                                    linear=linear)


def blender_pixels(image) -> np.ndarray:
    """Flat RGBA for Image.pixels (rows bottom to top) of a scene-linear layer."""
    rgba = np.concatenate([image.rgb, image.alpha[..., None]], axis=2)
    return np.ascontiguousarray(rgba[::-1], dtype=np.float32).reshape(-1)


def layer_image(scene, create: bool = False):
    """The scene's layer image, sized to the render (made when `create`)."""
    block = scene.drape_render.layer_image
    width, height = camera.render_size(scene)
    if block is None:
        if not create:
            return None
        block = bpy.data.images.new(f"Drape avatars ({scene.name})", width, height, alpha=True, float_buffer=True)
        scene.drape_render.layer_image = block
    if tuple(block.size) != (width, height):
        block.scale(width, height)
    return block


def fill(scene, depsgraph) -> None:
    """Renders the frame's layer into the scene's layer image (transparent without avatars)."""
    if not scene.render.use_compositing:
        raise DrapeError("compositing is off (Output > Post Processing), so the avatar layer would not reach the "
                         "render; turn it on")
    block = layer_image(scene)
    started = time.perf_counter()
    image = render(scene, depsgraph)
    block.pixels.foreach_set(np.zeros(len(block.pixels), dtype=np.float32) if image is None else blender_pixels(image))
    if image is not None:
        print(f"Drape: avatar layer of frame {scene.frame_current}: {image.visible} Gaussians in view, "
              f"{1000 * (time.perf_counter() - started):.0f} ms", flush=True)


def _failed(scene, error: Exception) -> None:
    """A frame whose avatar cannot be rendered: in batch mode the whole command fails (exit 1)
    rather than writing frames without the avatar; in the UI the layer is cleared and the
    failure kept for the panel and for drape.render_frame."""
    message = f"frame {scene.frame_current}: {error}"
    failures.append(message)
    print(f"drape: error: {message}", file=sys.stderr, flush=True)
    if bpy.app.background:
        os._exit(1)
    block = scene.drape_render.layer_image
    if block is not None:
        block.pixels.foreach_set(np.zeros(len(block.pixels), dtype=np.float32))


@persistent
def on_render_init(_scene, _depsgraph=None):
    failures.clear()


@persistent
def on_render_pre(scene, _depsgraph=None):
    _rendering[scene.name] = (scene.frame_current, scene.frame_subframe)


@persistent
def on_frame_change(scene, depsgraph=None):
    # A render evaluates its own depsgraph for each frame it renders; viewports do not come here.
    # Motion blur evaluates steps around the frame as well: only the frame itself is drawn.
    if depsgraph is None or depsgraph.mode != "RENDER" or scene.drape_render.layer_image is None:
        return
    if _rendering.get(scene.name) != (scene.frame_current, scene.frame_subframe):
        return
    try:
        fill(scene, depsgraph)
    except Exception as e:  # noqa: BLE001 (any failure, a bug included, must not pass as a frame without the avatar)
        _failed(scene, e if isinstance(e, DrapeError) else RuntimeError(f"{type(e).__name__}: {e}"))


_HANDLERS = ((bpy.app.handlers.render_init, on_render_init), (bpy.app.handlers.render_pre, on_render_pre),
             (bpy.app.handlers.frame_change_post, on_frame_change))


def register():
    for handlers, handler in _HANDLERS:
        handlers.append(handler)


def unregister():
    for handlers, handler in _HANDLERS:
        if handler in handlers:
            handlers.remove(handler)
