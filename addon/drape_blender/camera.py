"""The scene camera as the core's pinhole camera (OpenCV axes, rig space), following Blender's
own view plane: focal length over the fitted sensor side, the render size after its percentage,
pixel aspect, lens shift, clipping. Only perspective cameras; others are refused by name."""
import numpy as np

from .core import DrapeError
from .core import render_avatar
from .axes import TO_BLENDER

# Blender's camera looks down its -Z with +Y up; OpenCV's looks down +Z with +Y down.
_OPENCV_FROM_BLENDER_CAMERA = np.diag([1.0, -1.0, -1.0, 1.0])


def render_size(scene):
    """The size Blender renders at: the resolution scaled by its percentage (integer maths, as
    Blender rounds it)."""
    r = scene.render
    return r.resolution_x * r.resolution_percentage // 100, r.resolution_y * r.resolution_percentage // 100


def intrinsics(camera_data, width: int, height: int, pixel_aspect=(1.0, 1.0)) -> np.ndarray:
    """K (3, 3) in pixels for a perspective camera's data at the render size."""
    aspect_x, aspect_y = pixel_aspect
    fit = camera_data.sensor_fit
    if fit == "AUTO":
        horizontal, sensor = aspect_x * width >= aspect_y * height, camera_data.sensor_width
    elif fit == "HORIZONTAL":
        horizontal, sensor = True, camera_data.sensor_width
    else:
        horizontal, sensor = False, camera_data.sensor_height
    y_per_x = aspect_y / aspect_x  # a pixel's height in units of its width
    across = width if horizontal else y_per_x * height  # the fitted side, in pixel widths
    fx = camera_data.lens * across / sensor
    return np.array([[fx, 0.0, width / 2 - camera_data.shift_x * across],
                     [0.0, fx / y_per_x, height / 2 + camera_data.shift_y * across / y_per_x],
                     [0.0, 0.0, 1.0]])


def world_to_camera(matrix_world) -> np.ndarray:
    """The OpenCV world_to_camera (4, 4) in rig space (Y up) of a camera object's world matrix
    (its scale ignored, as Blender's projection ignores it)."""
    m = np.array(matrix_world, dtype=np.float64)
    m[:3, :3] /= np.linalg.norm(m[:3, :3], axis=0)
    rig_to_blender = np.eye(4)
    rig_to_blender[:3, :3] = TO_BLENDER
    return np.linalg.inv(m @ _OPENCV_FROM_BLENDER_CAMERA) @ rig_to_blender


def scene_view(scene, camera_obj=None):
    """(View, near, far) of the scene camera (or `camera_obj`, evaluated where it comes from a
    depsgraph) at the scene's render size."""
    camera_obj = camera_obj or scene.camera
    if camera_obj is None:
        raise DrapeError(f"scene '{scene.name}' has no camera to render the avatar from")
    if camera_obj.type != "CAMERA":
        raise DrapeError(f"'{camera_obj.name}' is not a camera")
    data = camera_obj.data
    if data.type != "PERSP":
        raise DrapeError(f"camera '{camera_obj.name}' is {data.type.lower()}: Drape renders avatars through "
                         "perspective cameras only")
    if scene.render.use_border and scene.render.use_crop_to_border:
        raise DrapeError("the render region is cropped: Drape's avatar layer covers the whole frame; turn off "
                         "Crop to Render Region")
    width, height = render_size(scene)
    K = intrinsics(data, width, height, (scene.render.pixel_aspect_x, scene.render.pixel_aspect_y))
    view = render_avatar.View(K, world_to_camera(camera_obj.matrix_world), width, height)
    return view, float(data.clip_start), float(data.clip_end)
