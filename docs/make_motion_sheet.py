"""The retargeting picture for the docs (`make screenshots`): shared CMU clips on the example
avatar and on the Quaternius witch, five rendered frames each, through the add-on.

    .venv/bin/python docs/make_motion_sheet.py -- '{"zip": ..., "example": ..., "mocap": ..., "rigs": ..., "out": ...}'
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
ROWS = [("example", "cmu_16_27_walk_turn.bvh"), ("example", "cmu_131_03_hop.bvh"),
        ("example", "cmu_60_10_salsa_m.bvh"), ("example", "cmu_93_03_charleston.bvh"),
        ("quaternius_witch.glb", "cmu_05_16_jete_turn.bvh"), ("mannequiny-0.3.0.glb", "cmu_01_01_jumps_turn.bvh")]


rows = []
for character, clip in ROWS:
    scene = session.clear_scene()
    if character == "example":
        bpy.ops.drape.import_avatar(filepath=a["example"])
    else:
        bpy.ops.drape.import_rig(filepath=os.path.join(a["rigs"], character))
    bpy.ops.drape.import_motion(filepath=os.path.join(a["mocap"], clip))
    arm = next(o for o in scene.objects if o.type == "ARMATURE")
    camera = add_stage(scene, 200, 280, world_colour=(0.35, 0.38, 0.42), floor=False)
    frames = np.linspace(scene.frame_start, scene.frame_end, 5).round().astype(int)
    rows.append((f"{'example avatar' if character == 'example' else character}: {clip}",
                 render_strip(scene, camera, arm, frames)))

save_strips(os.path.join(a["out"], "motion-retargeting.png"), rows,
            "CMU clips retargeted by the add-on's motion import (five frames across each clip)")
print(json.dumps({"rows": [t for t, _ in rows]}))
