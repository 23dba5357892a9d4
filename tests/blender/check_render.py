"""Avatars in final renders: the scene camera against Blender's own projection, a cube in front
of the avatar's legs and a wall behind it, the composite against the core's layer over the
scene's own render, an edited z key, an unbaked frame, an animation render against the one-frame
call, shadows on a floor; writes what `drape render` needs for the same frame."""
import json
import os

import bpy
import numpy as np
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Vector

import session

a = session.args()
out = a["out"]
bpy.ops.wm.read_factory_settings(use_empty=True)
addon = session.enable_addon(a["zip"])
axes, layer_code = addon.axes, addon.avatar_layer
scene = session.clear_scene(fps=30)
bpy.ops.drape.import_avatar(filepath=a["avatar"])
avatar = bpy.context.view_layer.objects.active
bpy.ops.drape.import_motion(filepath=a["motion"])
avatar.drape.frame_start, avatar.drape.frame_end = scene.frame_start, scene.frame_end
bpy.ops.drape.bake(avatar=avatar.name)
FRAME = 10
result = {}


def emissive(obj, rgb):
    material = bpy.data.materials.new(obj.name)
    material.use_nodes = True
    nodes = material.node_tree.nodes
    nodes.clear()
    light = nodes.new("ShaderNodeEmission")
    light.inputs[0].default_value = (*rgb, 1.0)
    material.node_tree.links.new(light.outputs[0], nodes.new("ShaderNodeOutputMaterial").inputs[0])
    obj.data.materials.append(material)
    return obj


def added(op, **kw):
    op(**kw)
    return bpy.context.active_object


camera = added(bpy.ops.object.camera_add, location=(0.4, -4.0, 1.0), rotation=(np.radians(88), 0, np.radians(5)))
scene.camera = camera
cube = emissive(added(bpy.ops.mesh.primitive_cube_add, size=0.45, location=(0.0, -0.8, 0.3)), (0.0, 0.0, 1.0))
wall = emissive(added(bpy.ops.mesh.primitive_plane_add, size=8, location=(0, 1.2, 2), rotation=(np.radians(90), 0, 0)),
                (0.0, 0.5, 0.0))
scene.render.engine = "CYCLES"
scene.cycles.samples, scene.cycles.use_denoising = 8, False
scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 240, 180, 100
scene.view_settings.view_transform, scene.view_settings.look = "Standard", "None"
scene.render.image_settings.file_format, scene.render.image_settings.color_mode = "PNG", "RGBA"

# 1. The camera against Blender's projection of known points, for each fit, shift and aspect.
points = [Vector(p) for p in np.random.default_rng(0).uniform([-1, -1, 0], [1, 1, 2], (40, 3))]
errors = {}
for name, settings in {
        "auto-landscape": {}, "auto-portrait": {"resolution_x": 120, "resolution_y": 200},
        "horizontal-shift": {"sensor_fit": "HORIZONTAL", "shift_x": 0.12, "shift_y": -0.07},
        "vertical-portrait-shift": {"sensor_fit": "VERTICAL", "resolution_x": 150, "resolution_y": 220, "shift_y": 0.1},
        "pixel-aspect-50%": {"pixel_aspect_x": 2.0, "resolution_percentage": 50, "shift_x": -0.05, "lens": 35.0},
        "vertical-aspect": {"sensor_fit": "VERTICAL", "pixel_aspect_y": 1.5, "sensor_height": 18.0}}.items():
    saved = {k: getattr(scene.render if hasattr(scene.render, k) else camera.data, k) for k in settings}
    for k, v in settings.items():
        setattr(scene.render if hasattr(scene.render, k) else camera.data, k, v)
    view, near, far = addon.camera.scene_view(scene)
    worst = 0.0
    for p in points:
        ndc = world_to_camera_view(scene, camera, p)
        expected = np.array([ndc.x * view.width, (1 - ndc.y) * view.height])
        c = view.world_to_camera @ np.append(axes.points_from_blender(np.array(p)), 1.0)
        got = (view.K @ (c[:3] / c[2]))[:2]
        assert abs(c[2] - ndc.z) < 1e-6 * max(1, ndc.z), (name, c[2], ndc.z)
        worst = max(worst, float(np.abs(got - expected).max()))
    errors[name] = worst
    for k, v in saved.items():
        setattr(scene.render if hasattr(scene.render, k) else camera.data, k, v)
result["camera_pixel_error"] = errors
camera.data.type = "ORTHO"
try:
    addon.camera.scene_view(scene)
    raise AssertionError("an orthographic camera was taken")
except addon.drape.DrapeError as e:
    result["ortho"] = str(e)
camera.data.type = "PERSP"


def render_to(name, frame=FRAME):
    path = os.path.join(out, name)
    assert "FINISHED" in bpy.ops.drape.render_frame(frame=frame, filepath=path)
    image = bpy.data.images.load(path)
    pixels = np.array(image.pixels[:], dtype=np.float32).reshape(image.size[1], image.size[0], 4)[::-1]
    bpy.data.images.remove(image)
    return pixels


def layer_now(frame=FRAME, linear=True):
    scene.frame_set(frame)
    return layer_code.render(scene, bpy.context.evaluated_depsgraph_get(), linear=linear)


# 2. The composite: the avatar before the wall, behind the cube, and the core's layer over the scene.
bpy.ops.drape.setup_render()
composite = render_to("composite.png")
avatar.hide_render = True
backdrop = render_to("backdrop.png")  # the scene alone
avatar.hide_render = False
layer = layer_now()
scene.drape_render.use_occluders = False
unoccluded = layer_now()
scene.drape_render.use_occluders = True
srgb = lambda c: np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(np.maximum(c, 0), 1 / 2.4) - 0.055)
alpha = layer.alpha[..., None]  # the layer is scene-linear, premultiplied
expected = srgb(layer.rgb + (1 - alpha) * addon.drape.scene_layer.srgb_to_linear(backdrop[..., :3]))
difference = np.abs(composite[..., :3] - expected) * 255
result["composite_vs_core"] = {"max": float(difference.max()), "mean": float(difference.mean())}
blue = (backdrop[..., 2] > 0.9) & (backdrop[..., :2].max(axis=2) < 0.1)
legs_behind_cube = blue & (unoccluded.alpha > 0.5)
green = (backdrop[..., 1] > 0.6) & (backdrop[..., 0] < 0.1)
avatar_over_wall = green & (layer.alpha > 0.99)
result["cube_hides_legs"] = {"pixels": int(legs_behind_cube.sum()), "layer_alpha_max": float(layer.alpha[legs_behind_cube].max()),
                             "composite_still_blue": float(np.mean(composite[legs_behind_cube][:, 2] > 0.9))}
result["avatar_hides_wall"] = {"pixels": int(avatar_over_wall.sum()),
                               "composite_green": float(np.mean((composite[avatar_over_wall][:, 1] > 0.6) &
                                                                (composite[avatar_over_wall][:, 0] < 0.1)))}

# 3. The same frame from an animation render, in this process (the `-a` path of the handler).
scene.render.filepath = os.path.join(out, "anim_")
scene.frame_start = scene.frame_end = FRAME
bpy.ops.render.render(animation=True)
image = bpy.data.images.load(os.path.join(out, f"anim_{FRAME:04d}.png"))
anim = np.array(image.pixels[:], dtype=np.float32).reshape(image.size[1], image.size[0], 4)[::-1]
result["animation_vs_frame"] = float(np.abs(anim - composite).max() * 255)
scene.frame_start, scene.frame_end = int(avatar.drape.baked_start), int(avatar.drape.baked_end)

# 4. An edited z key changes the render; an unbaked frame is refused.
curves = [addon.animation.find_fcurve(avatar, '["drape_z"]', i) for i in range(16)]
keys = [next(k for k in c.keyframe_points if abs(k.co[0] - FRAME) < 1e-3) for c in curves]
kept = [k.co[1] for k in keys]
for k in keys:
    k.co[1] += 2.0
edited = layer_now()
for k, value in zip(keys, kept):  # exactly as they were (adding and taking 2 back would round)
    k.co[1] = value
result["edited_key_pixels"] = int((np.abs(edited.rgb - layer.rgb).max(axis=2) > 0.02).sum())
result["unbaked"] = session.operator_error(lambda: bpy.ops.drape.render_frame(frame=5000, filepath=os.path.join(out, "x.png")))
result["unbaked_left_no_file"] = not os.path.exists(os.path.join(out, "x.png"))

# 5. What `drape render` needs for the same frame: the camera (rig space), the baked z, the layer.
view, near, far = addon.camera.scene_view(scene)
with open(os.path.join(out, "camera.json"), "w") as f:
    json.dump({"K": view.K.tolist(), "world_to_camera": view.world_to_camera.tolist(), "width": view.width,
               "height": view.height}, f)
frames = np.arange(avatar.drape.baked_start, avatar.drape.baked_end + 0.5)
z = np.array([[addon.animation.find_fcurve(avatar, '["drape_z"]', i).evaluate(f) for i in range(128)] for f in frames])
np.savez(os.path.join(out, "latents.npz"), z=z.astype(np.float32))
scene.drape_render.use_occluders = False
addon.drape.rendering.write_image(os.path.join(out, "layer.png"), layer_now(linear=False))
scene.drape_render.use_occluders = True
result["layer_motion_frame"] = FRAME - int(frames[0])
# A shot for `blender -b shot.blend -a`, rendering this frame as render_frame did.
scene.frame_start = scene.frame_end = FRAME
scene.render.filepath = "//cli_"
bpy.ops.wm.save_as_mainfile(filepath=os.path.join(out, "shot.blend"))
scene.frame_start = scene.frame_end = int(frames[-1]) + 6  # and a shot past the bake's end
bpy.ops.wm.save_as_mainfile(filepath=os.path.join(out, "unbaked.blend"))
scene.frame_start, scene.frame_end = int(frames[0]), int(frames[-1])

# 6. Shadows: a lit floor, the proxy casting the avatar's shadow and unseen by the camera.
for obj in (cube, wall):
    obj.hide_render = True
floor = added(bpy.ops.mesh.primitive_plane_add, size=10, location=(0, 0, 0))
sun = added(bpy.ops.object.light_add, type="SUN", rotation=(np.radians(35), 0, np.radians(30)))
sun.data.energy = 3.0
bpy.ops.drape.setup_render()
lit = render_to("shadow.png")
proxy = avatar.drape.mesh
proxy.visible_shadow = False
unshadowed = render_to("no-shadow.png")
floor_pixels = layer.alpha < 1e-3  # where the avatar does not cover the floor
darker = (unshadowed[..., :3].mean(axis=2) - lit[..., :3].mean(axis=2))[floor_pixels]
result["shadow"] = {"pixels_darker": int((darker > 0.1).sum()), "proxy_seen_by_camera": bool(proxy.visible_camera)}
session.report(result)
