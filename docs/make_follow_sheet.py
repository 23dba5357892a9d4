"""The following picture for the docs (`make screenshots`): the Quaternius witch walking a CMU
clip with her own materials (top), and the shipped Gaussian avatar following her armature
through the add-on's Follow, baked and rendered with the avatar layer, the witch hidden
(bottom), at the same frames.

    .venv/bin/python docs/make_follow_sheet.py -- '{"zip": ..., "avatar": ..., "rig": ..., "clip": ..., "out": ...}'
"""
import json
import os
import sys

import bpy
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [os.path.join(HERE, "..", "tests", "blender"), os.path.join(HERE, "..", "examples")]
import session  # noqa: E402
from stage import add_stage, render_strip, save_strips  # noqa: E402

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


witch_row = render_strip(scene, camera, witch, frames)
bpy.ops.drape.import_avatar(filepath=a["avatar"])
avatar = bpy.context.view_layer.objects.active
bpy.ops.drape.follow_armature(avatar=avatar.name, source=witch.name)
avatar.drape.frame_start, avatar.drape.frame_end = scene.frame_start, scene.frame_end
bpy.ops.drape.bake(avatar=avatar.name)
bpy.ops.drape.setup_render()
for obj in scene.objects:  # the witch's own body steps aside; the avatar's shadow proxy stays
    if obj.type == "MESH" and any(m.type == "ARMATURE" and m.object == witch for m in obj.modifiers):
        obj.hide_render = True
avatar_row = render_strip(scene, camera, witch, frames)

trained = "" if avatar.drape.trained else " (UNTRAINED)"
save_strips(os.path.join(a["out"], "follow-witch.png"),
            [(f"the Quaternius witch, {os.path.basename(a['clip'])}", witch_row),
             (f"the shipped Gaussian avatar following her armature{trained}", avatar_row)], row_height=3.2)
print(json.dumps({"frames": frames.tolist()}))
