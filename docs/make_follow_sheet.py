"""The following picture for the docs (`make screenshots`): the Quaternius witch walking a CMU
clip with her own materials (top), and the shipped Gaussian avatar following her armature
through the add-on's Follow, baked and rendered with the avatar layer, the witch hidden
(bottom), at the same frames.

    .venv/bin/python docs/make_follow_sheet.py -- '{"zip": ..., "avatar": ..., "rig": ..., "clip": ..., "out": ...}'
"""
import json
import math
import os
import sys
import tempfile

import bpy
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [os.path.join(HERE, "..", "tests", "blender"), os.path.join(HERE, "..", "examples")]
import session  # noqa: E402
from stage import add_stage  # noqa: E402

a = session.args()
bpy.ops.wm.read_factory_settings(use_empty=True)
session.enable_addon(a["zip"])
scene = session.clear_scene()
bpy.ops.drape.import_rig(filepath=a["rig"])
witch = bpy.context.view_layer.objects.active
bpy.ops.drape.import_motion(filepath=a["clip"])
camera = add_stage(scene, 220, 300, world_colour=(0.35, 0.38, 0.42))
scene.view_settings.view_transform, scene.view_settings.look = "Standard", "None"
frames = np.linspace(scene.frame_start + 10, scene.frame_end - 10, 5).round().astype(int)


def render_row():
    images = []
    for f in frames:
        scene.frame_set(int(f))
        hips = witch.matrix_world @ next(pb for pb in witch.pose.bones if pb.name.lower() in ("hips", "pelvis")).head
        camera.location = (hips.x, hips.y - 4.2, 1.0)
        camera.rotation_euler = (math.radians(88), 0, 0)
        scene.render.filepath = os.path.join(tempfile.mkdtemp(), "frame.png")
        bpy.ops.render.render(write_still=True)
        image = bpy.data.images.load(scene.render.filepath)
        px = np.array(image.pixels[:], dtype=np.float32).reshape(image.size[1], image.size[0], 4)[::-1, :, :3]
        images.append(px)
        bpy.data.images.remove(image)
    return np.concatenate(images, 1)


witch_row = render_row()
bpy.ops.drape.import_avatar(filepath=a["avatar"])
avatar = bpy.context.view_layer.objects.active
bpy.ops.drape.follow_armature(avatar=avatar.name, source=witch.name)
avatar.drape.frame_start, avatar.drape.frame_end = scene.frame_start, scene.frame_end
bpy.ops.drape.bake(avatar=avatar.name)
bpy.ops.drape.setup_render()
for obj in scene.objects:  # the witch's own body steps aside; the avatar's shadow proxy stays
    if obj.type == "MESH" and any(m.type == "ARMATURE" and m.object == witch for m in obj.modifiers):
        obj.hide_render = True
avatar_row = render_row()

import matplotlib  # noqa: E402
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
trained = "" if avatar.drape.trained else " (UNTRAINED)"
fig, axes = plt.subplots(2, 1, figsize=(10, 6.4))
for ax, (title, strip) in zip(axes, [(f"the Quaternius witch, {os.path.basename(a['clip'])}", witch_row),
                                     (f"the shipped Gaussian avatar following her armature{trained}", avatar_row)]):
    ax.imshow(np.clip(strip, 0, 1))
    ax.set_title(title, fontsize=9)
    ax.axis("off")
fig.tight_layout()
fig.savefig(os.path.join(a["out"], "follow-witch.png"), dpi=90)
print(json.dumps({"frames": frames.tolist()}))
